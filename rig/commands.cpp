#include "rig/commands.hpp"

namespace relayrig::rig {
void add_commands(CLI::App&, const std::atomic<bool>&) {}
}  // namespace relayrig::rig
