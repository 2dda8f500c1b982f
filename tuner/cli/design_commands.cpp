#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"
namespace relayrig::tuner::cli {
void add_design_commands(CLI::App&) {}
nlohmann::json reproduce_seed2(const std::string& table) { throw bad_input("table", "not yet available: " + table); }
}  // namespace relayrig::tuner::cli
