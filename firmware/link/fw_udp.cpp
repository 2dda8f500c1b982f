// fw-udp: the project's emulated DSP firmware (firmware/controller.hpp) run through the C link a real
// board would use (firmware/link/, docs/real-dsp.md): over a plain UDP multicast socket on the bus,
// or with --serial over a serial line to `rig bridge`. It answers plantsim in lockstep, takes
// commands and streams test records like `rig ctrl`; at the end it prints a JSON summary of its
// steps and of every bad input it met. Exit codes and the error line are the shared entry's
// (cli/entry.hpp).
#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>
#include <stdexcept>

#include <fmt/core.h>

#include "bus/contract.hpp"
#include "cli/entry.hpp"
#include "firmware/link/board_runner.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  relayrig::fwlink::board_options opt;
  opt.lcm_url = relayrig::bus::kDefaultLcmUrl;
  CLI::App app{"The emulated DSP firmware through the firmware link (firmware/link/): UDP or a serial line", "fw-udp"};
  app.add_option("--rig-id", opt.rig_id, "rig id (channels RIG.<id>.*)")->required();
  app.add_option("--lcm-url", opt.lcm_url, "udpm://<group>:<port>?ttl=<n>")->capture_default_str();
  app.add_option("--serial", opt.serial_device, "a serial line to `rig bridge` instead of the bus");
  app.add_option("--baud", opt.baud, "serial line rate [baud]")->capture_default_str();
  app.add_option("--pole-pairs", opt.firmware.pole_pairs, "pole pairs the firmware is built for")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  app.add_option("--ts", opt.firmware.current_sample_time_s, "current-loop sample time [s]")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  app.add_option("--speed-divider", opt.firmware.speed_loop_divider, "current periods per speed period")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app.add_option("--max-steps", opt.max_steps, "stop after this many steps (0 = run until stopped)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--idle-exit", opt.idle_exit_s, "stop after this long without sensors once stepping [s]")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--realtime", opt.realtime_plant,
               "the plant is paced by the wall clock: answer the newest sensors, skip lost steps");
  app.callback([&opt] {
    try {
      fmt::print("{}\n", relayrig::fwlink::run_board(opt, g_stop).dump());
    } catch (const std::invalid_argument& e) {  // an option the link refuses: "<flag>: <expected>", exit 2
      throw CLI::ValidationError(e.what());
    }
  });
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  return relayrig::cli::run(app, argc, argv);
}
