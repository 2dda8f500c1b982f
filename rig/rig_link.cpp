#include "rig/rig_link.hpp"

namespace relayrig::rig {

std::int8_t loop_code(const std::string& loop) {
  if (loop == "scalar") return ctrl_command_t::LOOP_SCALAR;
  if (loop == "current_d") return ctrl_command_t::LOOP_CURRENT_D;
  if (loop == "current_q") return ctrl_command_t::LOOP_CURRENT_Q;
  return ctrl_command_t::LOOP_SPEED;
}

// Names of the fault bits (docs/lcm-contract.md, "Fault bits").
std::string fault_names(std::int32_t flags) {
  static const std::pair<std::int32_t, const char*> names[] = {
      {bus::kFaultOverCurrent, "over_current"}, {bus::kFaultOverSpeed, "over_speed"},
      {bus::kFaultOverVoltage, "over_voltage"}, {bus::kFaultWatchdog, "watchdog"},
      {bus::kFaultBadCommand, "bad_command"},   {bus::kFaultUnderVoltage, "under_voltage"}};
  std::string out;
  for (const auto& [bit, name] : names)
    if (flags & bit) out += (out.empty() ? "" : "+") + std::string(name);
  return out.empty() ? "fault" : out;
}

std::string plant_fault_reason(const plant_status_t& s) {
  char flags[16];
  std::snprintf(flags, sizeof flags, "0x%02x", static_cast<unsigned>(s.fault_flags));
  // plantsim's trip_cause reads "over-current: phase current 31.25 A > 30 A at step 5593 (t = 0.447 s)":
  // its first protection's name is replaced by the fault bits' names.
  std::string cause = s.trip_cause.empty() ? std::string("(no cause given)") : s.trip_cause;
  if (const auto colon = cause.find(": "); colon != std::string::npos && colon < 16) cause.erase(0, colon + 2);
  return fault_names(s.fault_flags) + ": " + cause + " (plant fault_flags " + flags + ")";
}

}  // namespace relayrig::rig
