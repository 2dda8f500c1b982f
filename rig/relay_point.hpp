#pragma once
// What one relay test on a rig identified, and what one validation step
// measured, from their records and what the rig said while they ran (the
// plant's ground truth and status, the controller's acknowledgement). One
// definition for the live campaign (rig/campaign.cpp) and the offline analysis
// of its recording (rig/log_analysis.hpp, `rig analyze`): the same record gives
// the same point, number for number. Pure functions; not real-time.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "rig/campaign.hpp"
#include "rig/campaign_results.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::rig {

// The load resistor on the DC machine's armature in every campaign's scenario [ohm].
inline constexpr double kLoadResistanceOhm = 10.0;

// Seed 1 section 3.2, step 2 on the rig: the relay analysis of `record` (the
// tested loop sampled at p.sample_time_s, the inserted delay p.delay_samples,
// the relay filter p.filter_tc_s), the plant's true response at the identified
// frequency (ground truth, never used to tune) and the saturation check. The
// caller sets p's index, delay, filter, estimator, sample time and retries;
// `status` and `ack` (the settings the test was acknowledged with) matter to
// the speed loop's truth only.
void identify_relay_test(bus_relay_point& p, const campaign_request& request, const tuner::relay_record& record,
                         const std::optional<ground_truth_t>& truth, const plant_status_t* status,
                         const ctrl_ack_t& ack);

// A design's validation step: `record` of the step of `step_amplitude` [loop
// unit] (the speed loop's output already taken about w_0), measured by
// rig/step_metrics.hpp; the speed loop's peak current step beside the truth's
// prediction for the design `d`.
step_validation measure_validation(const campaign_request& request, const tuner::relay_record& record,
                                   double step_amplitude, double sample_time_s, const bus_design& d);

// The band of a campaign's usable points and the last one's true loop: where
// the Nyquist plot draws the truth (campaign_outcome::truth_nyquist).
struct identified_band {
  double omega_min_rad_s = 1e300;
  double omega_max_rad_s = 0.0;
  std::shared_ptr<const tuner::true_loop> last_truth;
  void add(const bus_relay_point& p);  // a usable point widens the band
  // truth_curve_json over the band; null before a usable point with a truth.
  nlohmann::json truth_curve() const;
};

// Every reachable design of a campaign's table, typed, with what a selection
// rule may use: the rig's measurements and the identified model's prediction
// (never the truth).
std::vector<campaign_design_summary> design_summaries(
    const tuner::campaign_table_of<bus_relay_point, step_validation>& table);

}  // namespace relayrig::rig
