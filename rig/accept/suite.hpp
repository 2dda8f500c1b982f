#pragma once
// An acceptance suite (docs/accept.md, with its JSON Schema): named cases, each
// a reference step on one loop of the controller under test, with the gains to
// run it with (given, or those a tuning campaign chooses), the bench it runs on
// (scenario fields, load-torque steps, injected faults), the controller's limits
// and what the step must show: overshoot, settling time, steady error, and
// which trip, if any, within how long. Parsed and validated whole before
// anything moves: an unknown or mistyped field is refused with
// "<json path>: expected <what>, got <value>" (bus::scenario_json_error, an
// std::invalid_argument; rig accept exits 2). Not real-time.
#include <nlohmann/json.hpp>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "relayrig/scenario_t.hpp"
#include "rig/campaign.hpp"

namespace relayrig::rig::accept {

// The trips a case may expect (plant_status_t.fault_flags, docs/lcm-contract.md).
enum class trip_kind { none, over_current, over_speed, over_voltage, under_voltage, watchdog };
const char* trip_name(trip_kind trip);
// The one trip of fault bits, by the contract's precedence of a first trip: none
// for 0, else the first of over_current, over_speed, over_voltage,
// under_voltage, watchdog that is set (a bad command counts as none of them).
std::optional<trip_kind> trip_of_fault_flags(std::int32_t fault_flags);

struct pi_gains_spec {
  double kp = 0.0;  // [V/A] current loops, [A/(rad/s)] speed loop, plant-input per output unit (scalar)
  double ki = 0.0;  // [V/(A s)], [A/rad], ...
};

struct step_spec {
  double amplitude = 0.0;     // reference step in the loop's unit: [A] current loops, [rad/s] speed, y (scalar)
  double duration_s = 0.0;    // record of the step [s] (plant time)
  double speed_rad_s = 0.0;   // speed loop: the step runs about this speed, held first (0: from standstill)
  double hold_s = 0.3;        // speed loop with speed_rad_s: how long w_0 is held before the step [s]
};

struct expectation {
  std::optional<double> overshoot_pct_max;
  std::optional<double> rise_time_s_max;
  std::optional<double> settling_time_s_max;
  std::optional<double> steady_error_max;   // [loop unit] mean |r - y| over the step's last 10 %
  trip_kind trip = trip_kind::none;
  std::optional<double> trip_within_s;      // [s] from the step's start (a trip expected)
};

struct suite_case {
  std::string name;
  std::string loop;                      // current_d | current_q | speed | scalar
  std::optional<pi_gains_spec> gains;    // the tested loop's
  std::optional<pi_gains_spec> current_gains;  // speed loop: the current loop's (closed beneath it)
  std::optional<campaign_request> tune;  // instead of gains: a campaign whose chosen gains are used (rig_id filled in)
  nlohmann::json tune_json;              // the campaign request as written (rig_id set per rig)
  step_spec step;
  scenario_t scenario{};                 // reset, the case's bench and faults (utime, request_id 0)
  nlohmann::json faults = nlohmann::json::array();  // as written, for reports
  double current_limit_a = 20.0;         // [A] the command's limits
  double voltage_limit_v = 200.0;        // [V]
  expectation expect;
};

struct suite {
  std::string name;
  std::string preset;        // plantsim preset the suite is written for (--spawn-local starts it)
  std::string description;
  std::vector<suite_case> cases;
};

// Parses and validates a suite; `j` as read from the file. Throws
// bus::scenario_json_error naming the field by its path ("cases[2].expect.trip").
suite parse_suite(const nlohmann::json& j);
// Reads and parses a file; a file that cannot be read or is not JSON is refused
// naming the file (std::invalid_argument).
suite load_suite(const std::string& path);

// The fields each object of a suite accepts, by the object's name in
// docs/accept.md's schema ("suite", "case", "gains", "step", "limits", "expect",
// "load_torque_step"); a test holds the schema to it.
std::map<std::string, std::vector<std::string>> known_fields();

// The cases a shard runs: the indices i with i % count == index - 1 (1-based index).
std::vector<std::size_t> shard_cases(std::size_t case_count, int index, int count);

}  // namespace relayrig::rig::accept
