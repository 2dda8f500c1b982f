// rig: the orchestrator's command line (README, "rig").
//   rig ctrl   the emulated controller under test on the bus
//   rig demo   plant simulator + controller + a tuning campaign (the README's demo)
#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>
#include <cstdio>

#include "bus/contract.hpp"
#include "rig/commands.hpp"
#include "rig/ctrl_service.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  using namespace relayrig;
  CLI::App app{"RelayRig orchestrator: the emulated controller under test, tuning campaigns and the demo"};
  app.require_subcommand(1);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  rig::ctrl_service_options ctrl;
  ctrl.lcm_url = bus::kDefaultLcmUrl;
  auto* ctrl_cmd = app.add_subcommand("ctrl", "Run the emulated DSP firmware (controller under test) on the bus");
  ctrl_cmd->add_option("--rig-id", ctrl.rig_id, "rig id (channels RIG.<id>.*)")->required();
  ctrl_cmd->add_option("--lcm-url", ctrl.lcm_url, "LCM provider URL")->capture_default_str();
  ctrl_cmd->add_option("--pole-pairs", ctrl.firmware.pole_pairs, "pole pairs the firmware is built for")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  ctrl_cmd->add_option("--ts", ctrl.firmware.current_sample_time_s, "current-loop sample time [s]")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  ctrl_cmd->add_option("--speed-divider", ctrl.firmware.speed_loop_divider, "current periods per speed period")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  ctrl_cmd->add_option("--max-steps", ctrl.max_steps, "stop after this many steps (0 = run until stopped)")
      ->check(CLI::NonNegativeNumber);
  ctrl_cmd->add_option("--idle-exit", ctrl.idle_exit_s, "stop after this long without sensors once stepping [s]")
      ->check(CLI::NonNegativeNumber);
  ctrl_cmd->add_flag("--realtime", ctrl.realtime_plant,
                     "the plant is paced by the wall clock: answer the newest sensors, skip lost steps");
  ctrl_cmd->callback([&] {
    if (!bus::valid_rig_id(ctrl.rig_id))
      throw CLI::ValidationError("--rig-id", "expected 1-32 characters of [A-Za-z0-9_-], got '" + ctrl.rig_id + "'");
    const auto s = rig::run_ctrl_service(ctrl, g_stop);
    std::printf(
        "{\"steps\":%lld,\"resent\":%lld,\"ahead\":%lld,\"commands\":%lld,\"refused\":%lld,\"record_blocks\":%lld,"
        "\"rejected_messages\":%lld}\n",
        static_cast<long long>(s.steps), static_cast<long long>(s.resent), static_cast<long long>(s.ahead),
        static_cast<long long>(s.commands), static_cast<long long>(s.refused), static_cast<long long>(s.record_blocks),
        static_cast<long long>(s.rejected_messages));
  });

  rig::add_commands(app, g_stop);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
