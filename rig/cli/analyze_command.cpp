// rig analyze: the relay analysis of a recorded campaign, offline
// (rig/log_analysis.hpp): the points, designs and validations the live run
// printed, from the LCM log it recorded (rig tune --record-log). Exit 2 for a
// log that cannot be analysed (missing, truncated, not an LCM log, no relay test).
#include <cstdio>
#include <memory>

#include "cli/bus_key_flag.hpp"
#include "cli/entry.hpp"
#include "rig/cli/commands.hpp"
#include "rig/log_analysis.hpp"

namespace relayrig::rig::cli {

void add_analyze_command(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  auto* cmd = app.add_subcommand("analyze", "Re-run the relay analysis of a recorded campaign (an LCM log of rig tune "
                                            "--record-log) and print its points as the live run did");
  cmd->add_option("LOG", *path, "LCM log (rig tune --record-log, lcm-logger)")->required();
  cmd->add_flag("--json", *as_json, "print the analysis as JSON (each campaign as rig tune prints it)");
  auto bus_key = std::make_shared<std::string>();
  relayrig::cli::add_bus_key_flag(cmd, *bus_key);  // a record of the rig's is taken only signed with its key
  cmd->callback([path, as_json, bus_key] {
    relayrig::cli::use_bus_key_flag(*bus_key);
    nlohmann::json analysis;
    try {
      analysis = analyze_recording(*path);
    } catch (const recording_error& e) {
      throw relayrig::cli::usage_error("LOG", e.what());
    }
    if (*as_json) std::printf("%s\n", analysis.dump(2).c_str());
    else std::printf("%s", analysis_text(analysis).c_str());
    std::fflush(stdout);
  });
}

}  // namespace relayrig::rig::cli
