#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"
namespace relayrig::tuner::cli {
nlohmann::json reproduce_seed1(const std::string& table) { throw bad_input("table", "not yet available: " + table); }
}  // namespace relayrig::tuner::cli
