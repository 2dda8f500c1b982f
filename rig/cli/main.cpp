// rig: the orchestrator's command line (README, "rig").
//   rig ctrl   the emulated controller under test on the bus
//   rig tune   a relay tuning campaign on a rig
//   rig serve  the dashboard for the rigs on the bus
//   rig demo   plant simulator + controller + tuning campaigns + dashboard
//   rig runs   the runs kept in a store, with their status
//   rig bridge a board on a serial line relayed to the bus
// Signal handling belongs to the executable, not to the libraries: SIGINT and
// SIGTERM only raise the stop flag that every command polls.
#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>
#include <cstdio>

#include "rig/cli/commands.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  using namespace relayrig::rig;
  CLI::App app{"RelayRig orchestrator: the emulated controller under test, tuning campaigns and the demo"};
  app.require_subcommand(1);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  cli::add_ctrl_command(app, g_stop);
  cli::add_tune_command(app, g_stop);
  cli::add_dashboard_commands(app, g_stop);
  cli::add_runs_command(app);
  cli::add_bridge_command(app, g_stop);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::RuntimeError& e) {
    return e.get_exit_code();  // the command printed its outcome (rig tune stopped: 130)
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
