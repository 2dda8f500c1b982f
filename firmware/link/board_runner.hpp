#pragma once
// fw-udp: the emulated firmware run as a board runs it — one thread, the C link (fw_link.h) between
// it and the rig — over a plain UDP multicast socket on the bus, or over a serial line to
// `rig bridge`. plantsim and `rig tune` cannot tell it from `rig ctrl`.
#include <atomic>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "firmware/config.hpp"
#include "firmware/link/contract.h"

namespace relayrig::fwlink {

struct board_options {
  std::string rig_id;
  std::string lcm_url;        // the bus, when serial_device is empty
  std::string serial_device;  // a serial line to `rig bridge` instead of the bus
  int baud = 921600;
  firmware::controller_config firmware{};
  std::int64_t max_steps = 0;  // stop after this many steps (0 = until stopped)
  double idle_exit_s = 0.0;    // stop after this long without sensors once stepping began (0 = never) [s]
  bool realtime_plant = false; // answer the newest sensors and skip lost steps (plantsim --mode realtime)
};

// Runs until `stop`, max_steps or the idle timeout; returns the summary fw-udp prints. Throws
// std::invalid_argument (a bad option, naming it) or std::runtime_error (a device that cannot be opened).
nlohmann::json run_board(const board_options& options, const std::atomic<bool>& stop);

// Every count of `c` by name, for summaries.
nlohmann::json to_json(const rrlink_counters& c);

}  // namespace relayrig::fwlink
