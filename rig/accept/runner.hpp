#pragma once
// Runs an acceptance suite's cases over the bus on real rigs (plantsim and the
// controller under test, or a bench): each case on a freshly reset plant (its
// scenario, with its faults, re-sent), its gains given or chosen by a tuning
// campaign, one reference step armed as a campaign's validation step is
// (rig/rig_link.hpp), its record measured by rig/step_metrics.hpp and its trip
// read from plant_status_t; every case ends with the drive de-energised
// (MODE_DISABLED acknowledged, the inverter off), whatever the outcome. Several
// rigs run the cases in parallel, one thread each. Not real-time.
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rig/accept/suite.hpp"

namespace relayrig::rig {
class in_process_rigs;
}

namespace relayrig::rig::accept {

// What a case measured (the --json report's "measured"; kept in the store).
struct measurement {
  std::optional<double> overshoot_pct;
  std::optional<double> rise_time_s;
  std::optional<double> settling_time_s;
  std::optional<double> steady_error;       // [loop unit] mean |r - y| over the step's last 10 %
  trip_kind trip = trip_kind::none;
  std::string trip_cause;                   // plant_status_t.trip_cause, "" without a trip
  std::optional<double> trip_time_s;        // [s] from the step's start (the record's length before the trip)
  // A tuned case: the campaign's chosen design, scored on the plant's ground truth.
  std::optional<double> achieved_phase_margin_deg;
  std::optional<double> bandwidth_hz;
  nlohmann::json to_json() const;
  static measurement from_json(const nlohmann::json& j);
};

// Why a measurement fails its expectation, one reason per criterion, each
// naming the criterion, the measured value and the limit ("overshoot 63.2 % >
// 25 %"); empty when it passes. A case that expects a trip is judged on the
// trip alone (the step's figures after a trip describe the protection, not the
// loop).
std::vector<std::string> judge(const expectation& expect, const measurement& m);

struct case_result {
  std::size_t index = 0;      // in the suite
  std::string name;
  std::string loop;
  std::string rig_id;
  std::string firmware_id;    // the controller's (heartbeat_t.firmware_id) or --firmware-id
  std::string status;         // "passed", "failed" (a criterion not met), "error" (the case could not run)
  std::string reason;         // failed: the reasons joined by "; "; error: what went wrong
  measurement measured;
  nlohmann::json gains;       // {"kp", "ki"[, "current_kp", "current_ki"]} the step ran with
  std::string injected_faults;  // plant_status_t.injected_faults at the end of the step
  nlohmann::json de_energised;  // {"acknowledged", "inverter_off"}
  double duration_s = 0.0;    // wall clock
  std::string utc;            // when it ended, ISO 8601
};

struct run_options {
  std::string lcm_url;
  // Set: the rigs are these, simulated in this process (rig accept --in-process), not the bus's.
  std::shared_ptr<in_process_rigs> in_process;
  std::vector<std::string> rig_ids;   // one thread per rig; the cases are shared out as they finish
  std::vector<std::size_t> cases;     // indices to run (a shard); empty: all
  std::string firmware_id;            // overrides what the controllers announce ("" keeps theirs)
  std::string expected_preset;        // the suite's: a rig whose plant reports another is not run on ("" : any)
  // Called (under a lock, from the rig's thread) as each case ends.
  std::function<void(const case_result&)> on_result;
};

struct suite_run {
  std::string suite;
  std::vector<case_result> cases;     // in suite order
  bool stopped = false;               // the stop flag ended it early
  double duration_s = 0.0;
  int passed() const;
  int failed() const;
  int errors() const;
  // The firmware ids of the cases, joined by "," when rigs differ.
  std::string firmware_ids() const;
};

suite_run run_suite(const suite& s, const run_options& options, const std::atomic<bool>& stop);

// Now as ISO 8601 UTC ("2026-12-18T10:41:34Z"), as results and reports carry it.
std::string utc_now();

// The --json report: {"suite", "firmware_id", "counts", "cases": [{"name", "status", "measured", "reason", ...}]}.
nlohmann::json report_json(const suite_run& run);

}  // namespace relayrig::rig::accept
