#pragma once
// `rig bridge`: relays one rig's real-time messages, commands, acknowledgements, test records and
// heartbeats between the LCM bus and a board on a serial line (firmware/link/bridge.h), and
// publishes its own heartbeat (role "bridge").
#include <atomic>
#include <string>

#include <nlohmann/json.hpp>

namespace relayrig::fwlink {

struct bridge_options {
  std::string rig_id;
  std::string lcm_url;
  std::string serial_device;
  int baud = 921600;
  double idle_exit_s = 0.0;  // stop after this long without frames from the board once they began (0 = never) [s]
};

// Runs until `stop`, the idle timeout or a hang-up of the serial line; returns the summary `rig bridge`
// prints. Throws std::invalid_argument (a bad option, naming it) or std::runtime_error (a device).
nlohmann::json run_bridge(const bridge_options& options, const std::atomic<bool>& stop);

}  // namespace relayrig::fwlink
