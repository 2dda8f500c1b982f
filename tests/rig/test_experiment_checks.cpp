// What must hold before (the request fits the plant) and after (the relay did
// not saturate) an experiment: rig/experiment_checks.hpp.
#include <gtest/gtest.h>

#include <algorithm>

#include "rig/experiment_checks.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::rig {
namespace {

campaign_request current_d(double relay_amplitude, double bias = 0.0) {
  campaign_request r;
  r.rig_id = "bench";
  r.loop = "current_d";
  r.relay_amplitude = relay_amplitude;
  r.relay_bias = bias;
  return r;
}

plant_facts pmsm_270v() { return {"bench", "ema-pmsm-10pp", "pmsm", "phase", 270.0}; }

TEST(RefusalOnPlant, RelayAboveTheInvertersLinearRangeNamesRelayAmplitudeAndTheLimit) {
  // V_dc/sqrt(3) = 155.88 V on the 270 V link.
  const std::string why = refusal_on_plant(current_d(200.0), pmsm_270v());
  EXPECT_EQ(why.rfind("relay_amplitude: expected relay_amplitude + |relay_bias| <= 155.9 V", 0), 0u) << why;
  EXPECT_NE(why.find("got 200"), std::string::npos) << why;
  EXPECT_EQ(refusal_on_plant(current_d(155.0), pmsm_270v()), "");
  EXPECT_NE(refusal_on_plant(current_d(150.0, 10.0), pmsm_270v()), "");  // the bias counts
  EXPECT_DOUBLE_EQ(relay_output_limit(current_d(1.0), pmsm_270v()), 270.0 / std::sqrt(3.0));
  // Unknown link (no ground truth): only the request's own limit, checked by from_json.
  plant_facts unknown{"bench", "", "", "phase", 0.0};
  EXPECT_EQ(refusal_on_plant(current_d(200.0), unknown), "");
}

TEST(RefusalOnPlant, LoopThatTheRigCannotRunNamesLoop) {
  campaign_request scalar;
  scalar.rig_id = "bench";
  EXPECT_EQ(refusal_on_plant(scalar, pmsm_270v()).rfind("loop: \"scalar\" needs a single-channel plant", 0), 0u);
  // Known from the controller's heartbeat alone, too (a real bench sends no ground truth).
  EXPECT_EQ(refusal_on_plant(scalar, {"bench", "", "", sensors_of_controller_state("stepping phase; relay (request 3)"), 0})
                .rfind("loop:", 0),
            0u);
  const plant_facts first_order{"bench", "seed1-first-order", "first-order", "scalar", 0.0};
  EXPECT_EQ(refusal_on_plant(current_d(5.0), first_order).rfind("loop: \"current_d\" needs a drive", 0), 0u);
  EXPECT_EQ(refusal_on_plant(scalar, first_order), "");
  EXPECT_EQ(sensors_of_controller_state("waiting for sensors; disabled"), "");
}

// Seed 1's plant 500/(s + 250) at 80 us, delay 5: a clean relay test of a linear plant.
struct relay_case {
  tuner::relay_record record;
  tuner::relay_analysis analysis;
};
relay_case analysed(tuner::relay_record rec) {
  tuner::relay_analysis_options o;
  o.sample_time_s = 80e-6;
  o.loop_delay_s = 5 * 80e-6;
  o.filter_tc_s = 80e-6 / 0.3;
  auto an = tuner::analyze_relay_record(rec, o);
  return {std::move(rec), an};
}
tuner::relay_record clean_record() {
  tuner::relay_experiment_config c;
  c.relay_amplitude = 5.0;
  c.loop_delay_samples = 5;
  c.filter_tc_s = 80e-6 / 0.3;
  return tuner::record_relay_experiment({500.0, 250.0, 0.0}, c, 3000);
}

TEST(RelaySaturation, CleanRelayTestOfALinearPlantPassesEveryCheck) {
  const auto c = analysed(clean_record());
  ASSERT_TRUE(c.analysis.ok()) << c.analysis.failure_reason;
  const auto s = check_relay_saturation(c.record, c.analysis, 0.0);
  EXPECT_FALSE(s.saturated()) << s.to_json();
  EXPECT_EQ(s.max_clamp_rel, 0.0);
  EXPECT_GT(s.output_first_harmonic_share, 0.95);  // near a triangle wave's 96/pi^4 = 0.986
  EXPECT_LT(s.half_period_asymmetry, 0.05);
}

TEST(RelaySaturation, AppliedInputBelowTheCommandedOneIsFlagged) {
  auto rec = clean_record();
  rec.plant_input = rec.relay_output;
  for (double& u : rec.plant_input) u = std::clamp(u, -3.9, 3.9);  // a clamp at 78 % of U (156 V of 200 V)
  const auto c = analysed(rec);
  ASSERT_TRUE(c.analysis.ok());
  const auto s = check_relay_saturation(c.record, c.analysis, 0.0);
  ASSERT_TRUE(s.saturated());
  EXPECT_NEAR(s.max_clamp_rel, 0.22, 1e-12);
  EXPECT_NE(s.findings[0].find("clamped"), std::string::npos);
}

TEST(RelaySaturation, ClippedOutputAndAnOffCentreOscillationAreFlagged) {
  auto rec = clean_record();
  const auto base = analysed(rec);
  const auto peak = *std::max_element(rec.plant_output.begin() + static_cast<std::ptrdiff_t>(base.analysis.first_sample),
                                      rec.plant_output.end());
  // A plant output clipped at a fifth of its peak is nearly a square wave (share 8/pi^2 = 0.81).
  auto clipped = rec;
  for (double& y : clipped.plant_output) y = std::clamp(y, -0.2 * peak, 0.2 * peak);
  const auto c = analysed(clipped);
  const auto s = check_relay_saturation(c.record, c.analysis, 0.0);
  EXPECT_LT(s.output_first_harmonic_share, kMinOutputFirstHarmonicShare);
  EXPECT_TRUE(s.saturated());
  // Shifted by half its amplitude: off centre without a bias.
  auto shifted = rec;
  for (double& y : shifted.plant_output) y += 0.5 * peak;
  const auto d = analysed(shifted);
  const auto t = check_relay_saturation(d.record, d.analysis, 0.0);
  EXPECT_NEAR(t.output_offset_rel, 0.5, 0.05);
  EXPECT_TRUE(t.saturated());
  // With a bias an off-centre oscillation is intended: not flagged for it.
  EXPECT_FALSE(check_relay_saturation(d.record, d.analysis, 1.0).saturated());
}

}  // namespace
}  // namespace relayrig::rig
