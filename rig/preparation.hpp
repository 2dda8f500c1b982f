#pragma once
// Preparing a drive before its loops are tuned, as a drive engineer does at a
// motor's first power-up (docs/cascade.md, "Preparation"):
//   current offsets     the inverter off, no current flows: the controller takes
//                       the mean reading of each phase-current sensor as its
//                       offset (ctrl_command_t.MODE_CALIBRATE_CURRENTS);
//   resolver alignment  a current vector at a forced electrical angle pulls the
//                       rotor's d axis onto it; the resolver's reading there is
//                       its mounting offset (MODE_ALIGN_ANGLE). It runs the
//                       current loop, so it comes after the current stages,
//                       with the chosen current gains, before the speed stage.
// The controller calibrates itself (a DSP does); the rig commands it, checks its
// acknowledged calibration against the record, and scores it against the
// plant's ground truth (never used to calibrate). Each step is a test with the
// same fail-safe exits as a campaign's, and a run in the store.
#include <nlohmann/json.hpp>

#include <array>
#include <atomic>
#include <optional>
#include <string>

#include "rig/campaign.hpp"
#include "store/run_store.hpp"
#include "tuner/plant.hpp"

namespace relayrig::rig {

struct preparation_request {
  // Current-sensor offsets: samples averaged (control periods) with the inverter off; none: not calibrated.
  std::optional<int> current_offset_samples;
  // Resolver alignment: the alignment current [A] and how long it is applied [s]; none: not aligned.
  struct alignment {
    double current_a = 0.0;
    double duration_s = 0.6;
  };
  std::optional<alignment> resolver_alignment;

  bool empty() const { return !current_offset_samples && !resolver_alignment; }
  // {"current_offsets": true | {"samples": N}, "resolver_alignment": {"current_a", "duration_s"?}};
  // throws std::invalid_argument naming "<field>.<key>".
  static preparation_request from_json(const nlohmann::json& j, const std::string& field);
  nlohmann::json to_json() const;
};

struct current_offset_result {
  int samples = 0;
  std::array<double, 3> offset_a{};       // what the controller subtracts now (its acknowledgement)
  std::array<double, 3> record_mean_a{};  // the record's means, computed here: the same numbers
  std::optional<std::array<double, 3>> truth_a;  // the plant's sensor offsets (ground truth)
};

struct alignment_result {
  double current_a = 0.0;
  double duration_s = 0.0;
  double offset_rad = 0.0;                 // what the controller subtracts now (its acknowledgement)
  double record_estimate_rad = 0.0;        // the record's circular mean over its last quarter, computed here
  double settled_spread_rad = 0.0;         // peak-to-peak of (reading - forced angle) over that quarter
  std::optional<double> truth_rad;         // the resolver's mounting offset (ground truth)
  std::optional<double> error_rad;         // offset - truth, wrapped to (-pi, pi]
};

struct preparation_outcome {
  std::string status = "finished";  // "finished", "failed", "stopped", "refused"
  std::string error;
  std::optional<current_offset_result> current_offsets;
  std::optional<alignment_result> resolver_alignment;
  nlohmann::json de_energised = nlohmann::json::object();
};

// The current-offset calibration on `rig_id` (rotor locked, inverter off).
preparation_outcome calibrate_current_offsets(const std::string& rig_id, int samples, double current_limit_a,
                                              double voltage_limit_v, const rig_endpoint& at,
                                              store::run_store* store, const campaign_observer& observer,
                                              const std::atomic<bool>& stop, const std::string& campaign_id);

// The resolver alignment on `rig_id` (rotor free, load out), with the current gains given.
preparation_outcome align_resolver(const std::string& rig_id, const preparation_request::alignment& spec,
                                   const tuner::pi_gains& current_gains, double current_limit_a,
                                   double voltage_limit_v, const rig_endpoint& at, store::run_store* store,
                                   const campaign_observer& observer, const std::atomic<bool>& stop,
                                   const std::string& campaign_id);

// The electrical angle x wrapped to (-pi, pi].
double wrap_angle_rad(double x);

}  // namespace relayrig::rig
