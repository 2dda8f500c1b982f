#pragma once
// Who the emulated firmware is: its default firmware id (heartbeat_t.firmware_id,
// contract 4) and the deliberately broken variants `rig ctrl --defect` builds
// in, so that an acceptance suite can be shown to fail (docs/accept.md).
#include <string>
#include <string_view>
#include <vector>

namespace relayrig::firmware {

// "relayrig-<project version>+<git commit, 12 hex digits>" as configured
// ("relayrig-0.1.0+unknown" outside a git checkout). A real DSP reports its own.
std::string default_firmware_id();

// A defect the firmware can be built with on purpose (controller_config::defect).
enum class firmware_defect {
  none,
  // Phase b's current sensor read with the wrong sign (a swapped sensor lead):
  // the Clarke transform then sees a current vector that is not the machine's.
  current_sensor_sign,
  // The current loops' PI integrates through the voltage limit (no conditional
  // integration, control/pi_controller.hpp): a saturated step overshoots.
  no_anti_windup,
};

// Names as `rig ctrl --defect` takes them: "none", "current-sensor-sign", "no-anti-windup".
std::vector<std::string> firmware_defect_names();
// The defect of a name; throws std::invalid_argument "expected one of ..., got '<name>'".
firmware_defect firmware_defect_of(std::string_view name);
std::string firmware_defect_name(firmware_defect defect);

}  // namespace relayrig::firmware
