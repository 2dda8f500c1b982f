#pragma once
// Scenarios and their injected faults from JSON, for orchestrators (rig accept's
// suite files): the fault form of docs/lcm-contract.md, "Injected faults",
//   {"kind": "sensor_gain", "signal": "currents", "value": 0.5, "at_s": 0.0,
//    "when": {"speed_above_rad_s": 100} | {"current_above_a": 12}}
// ("signal" only where the kind takes one, "value" optional where it takes
// none, "at_s" default 0, "when" optional). Anything else is refused with a
// scenario_json_error naming the field by its path, the value and what was
// expected; what is accepted also passes the contract's check
// (bus::scenario_faults_refusal), so the plant refuses nothing of it for the
// fault's own sake (only for a plant that cannot have it, e.g. a sensor fault
// on the single-channel plant). Not real-time.
#include <stdexcept>
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "relayrig/scenario_fault_t.hpp"
#include "relayrig/scenario_t.hpp"

namespace relayrig::bus {

struct scenario_json_error : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// One fault; `path` names it in errors, e.g. "cases[2].faults[0]".
scenario_fault_t fault_from_json(const nlohmann::json& fault, const std::string& path = "faults[0]");

// Replaces s.num_faults and s.faults with a JSON array of at most 16 faults;
// `path` names the array in errors ("faults", "cases[2].faults").
void set_faults_from_json(scenario_t& s, const nlohmann::json& faults, const std::string& path = "faults");

// A whole scenario: {"reset", "load_connected", "rotor_locked" (booleans),
// "load_resistance_ohm", "load_torque_nm", "mode": "lockstep" | "realtime",
// "lockstep_timeout_us", "watchdog_timeouts", "seed", "faults": [...]}, every
// key optional; the defaults are a campaign's rest: reset, load off, 10 ohm,
// no torque, rotor free, lockstep, 20000 us, 25 timeouts, seed 1, no faults.
// utime and request_id are the sender's (left 0).
scenario_t scenario_from_json(const nlohmann::json& scenario, const std::string& path = "scenario");

// The JSON form of a fault (fault_from_json's inverse), for records and reports.
nlohmann::json fault_to_json(const scenario_fault_t& f);

}  // namespace relayrig::bus
