// rig: the orchestrator's command line (README, "rig").
//   rig ctrl   the emulated controller under test on the bus
//   rig tune   a relay tuning campaign on a rig
//   rig serve  the dashboard for the rigs on the bus
//   rig demo   plant simulator + controller + tuning campaigns + dashboard
//   rig runs   the runs kept in a store, with their status
//   rig show   a stored run as the dashboard shows it (--json, --csv)
//   rig export-gains one design of a stored run in firmware form (C header, JSON)
//   rig bridge a board on a serial line relayed to the bus
//   rig token  the dashboard's access tokens (add, list, revoke)
//   rig accept an acceptance suite on rigs, for a firmware team's CI (JUnit, exit 0/1/2)
//   rig history a suite's results per firmware id
//   rig analyze the relay analysis of a recorded campaign (an LCM log), offline
// Signal handling belongs to the executable, not to the libraries: SIGINT and
// SIGTERM only raise the stop flag that every command polls. Parsing, exit codes
// and the error line are the shared entry's (cli/entry.hpp).
#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>

#include "cli/entry.hpp"
#include "rig/cli/commands.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  using namespace relayrig::rig;
  CLI::App app{"RelayRig orchestrator: the emulated controller under test, tuning campaigns and the demo", "rig"};
  app.require_subcommand(1);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  cli::add_ctrl_command(app, g_stop);
  cli::add_tune_command(app, g_stop);
  cli::add_dashboard_commands(app, g_stop);
  cli::add_runs_command(app);
  cli::add_show_commands(app);
  cli::add_bridge_command(app, g_stop);
  cli::add_token_command(app);
  cli::add_accept_commands(app, g_stop);
  cli::add_analyze_command(app);
  return relayrig::cli::run(app, argc, argv);
}
