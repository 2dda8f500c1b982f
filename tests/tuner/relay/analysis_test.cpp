// Analysis of recorded relay tests: agreement with the simulator, bias, noise,
// chatter, and the degenerate records (no oscillation, too few cycles, not
// settled, NaN).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "tuner/campaign.hpp"
#include "tuner/relay_analysis.hpp"
#include "tuner/relay_seed1_tables.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::tuner {
namespace {

constexpr double ts = seed1::sample_time_s;
const first_order_plant seed_plant = seed1::plant;
relay_experiment_config seed_config(int m) { return seed1::relay_config(m); }

relay_analysis_options options_for(const relay_experiment_config& c) {
  relay_analysis_options o;
  o.sample_time_s = c.sample_time_s;
  o.loop_delay_s = c.loop_delay_s();
  o.filter_tc_s = c.filter_tc_s;
  return o;
}

// The analyzer on the simulator's own record finds what the simulator found.
// The simulator stops once the relay-input peak changes by < 1e-9 per period;
// with a per-period contraction rho of the transient, its remaining distance to
// the limit cycle is < 1e-9 rho/(1 - rho) (measured 1.4e-9), while the 6000-sample
// record has converged to rounding. Hence 1e-8 for the peak; the Fourier
// estimates of both are within 1e-9 of the exact response.
TEST(RelayAnalysis, RecordedSimulationGivesTheSimulatorsEstimates) {
  for (int m : {1, 5, 9}) {
    const auto cfg = seed_config(m);
    const auto id = identify_by_relay(seed_plant, cfg);
    const auto a = analyze_relay_record(record_relay_experiment(seed_plant, cfg, 6000), options_for(cfg));
    ASSERT_TRUE(a.ok()) << a.failure_reason;
    EXPECT_DOUBLE_EQ(a.period_samples, id.experiment.period_samples);
    EXPECT_DOUBLE_EQ(a.half_period_high_samples, id.experiment.half_period_samples);
    EXPECT_NEAR(a.amplitude / id.experiment.amplitude, 1.0, 1e-8);
    EXPECT_NEAR(std::abs(a.fourier->value() / id.truth.value() - 1.0), 0.0, 1e-9);
    EXPECT_NEAR(a.describing_function->phase_rad, id.describing_function.phase_rad, 1e-12);
    EXPECT_NEAR(a.describing_function->magnitude / id.describing_function.magnitude, 1.0, 1e-8);
    EXPECT_LT(a.quality.fourier_spread_rel, 1e-9);
    EXPECT_GT(a.quality.output_first_harmonic_share, 0.8);
    EXPECT_LT(a.quality.output_first_harmonic_share, 1.0);
  }
}

// A static load d at the plant input (a torque on a speed loop) makes the half
// periods unequal; the period is both halves, the amplitude (max - min)/2, and
// the Fourier estimate over whole periods ignores the DC: still the exact response.
TEST(RelayAnalysis, BiasGivesUnequalHalvesButTheExactResponse) {
  const auto d = discretize_zoh(seed_plant, ts);
  const double u_amp = 5.0, load = 1.5;
  relay_record rec;
  double y = 0.0, u = u_amp;
  std::vector<double> y_hist(4, 0.0);
  for (int n = 0; n < 8000; ++n) {
    const double e = -y_hist[(n + 1) % 4];  // e[n] = -y[n-3]
    if (e > 0) u = u_amp;
    if (e < 0) u = -u_amp;
    rec.relay_output.push_back(u);
    rec.relay_input.push_back(e);
    rec.plant_input.push_back(u + load);
    rec.plant_output.push_back(y);
    y = d.a * y + d.b_current * (u + load);
    y_hist[(n + 1) % 4] = y;
  }
  relay_analysis_options o;
  o.sample_time_s = ts;
  o.loop_delay_s = 3 * ts;
  const auto a = analyze_relay_record(rec, o);
  ASSERT_TRUE(a.ok()) << a.failure_reason;
  EXPECT_GT(std::abs(a.half_period_high_samples - a.half_period_low_samples), 1.0);
  EXPECT_DOUBLE_EQ(a.period_samples, a.half_period_high_samples + a.half_period_low_samples);
  EXPECT_GT(std::abs(a.bias), 0.01 * a.amplitude);
  const double w = 2 * std::numbers::pi / (a.period_samples * ts);
  EXPECT_NEAR(std::abs(a.fourier->value() / zoh_response(d, w) - 1.0), 0.0, 1e-6);
}

// Measurement noise (1 % of the signal peak on the relay input and the plant
// output, relay output clean) moves the Fourier estimate by about
// sigma/(|Y1|/N sqrt(N K)) ~ 1e-3; bound 1 %.
TEST(RelayAnalysis, MeasurementNoiseLeavesTheEstimateWithinOnePercent) {
  const auto cfg = seed_config(5);
  auto rec = record_relay_experiment(seed_plant, cfg, 20000);
  const auto clean = analyze_relay_record(rec, options_for(cfg));
  std::mt19937 gen(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  double ef_peak = 0, y_peak = 0;
  for (std::size_t i = 0; i < rec.relay_input.size(); ++i) {
    ef_peak = std::max(ef_peak, std::abs(rec.relay_input[i]));
    y_peak = std::max(y_peak, std::abs(rec.plant_output[i]));
  }
  for (auto& x : rec.relay_input) x += 0.01 * ef_peak * noise(gen);
  for (auto& x : rec.plant_output) x += 0.01 * y_peak * noise(gen);
  auto opt = options_for(cfg);
  opt.settle_rel_tol = 0.05;
  const auto a = analyze_relay_record(rec, opt);
  ASSERT_TRUE(a.ok()) << a.failure_reason;
  EXPECT_DOUBLE_EQ(a.period_samples, clean.period_samples);
  EXPECT_NEAR(std::abs(a.fourier->value() / clean.fourier->value() - 1.0), 0.0, 0.01);
  EXPECT_GT(a.quality.fourier_spread_rel, 1e-6);  // the quality figure sees the noise
}

// One-sample flips of the relay output (chatter of a relay without hysteresis
// at a noisy zero crossing) are removed and counted.
TEST(RelayAnalysis, ChatterIsRemovedAndCounted) {
  const auto cfg = seed_config(5);
  auto rec = record_relay_experiment(seed_plant, cfg, 6000);
  const auto clean = analyze_relay_record(rec, options_for(cfg));
  for (std::size_t i : {5003u, 5207u, 5400u}) rec.relay_output[i] = -rec.relay_output[i];
  const auto a = analyze_relay_record(rec, options_for(cfg));
  ASSERT_TRUE(a.ok()) << a.failure_reason;
  EXPECT_EQ(a.quality.chatter_removed, 3);
  EXPECT_DOUBLE_EQ(a.period_samples, clean.period_samples);
}

// A bench oscillation not locked to the sampling: 31.5 samples per period shows
// as cycles of 31 and 32 samples (3 % apart, above the 2 % tolerance). One sample
// of change is quantisation: the record is settled, the period is the mean.
TEST(RelayAnalysis, PeriodsAlternatingByOneSampleCountAsSettled) {
  relay_record rec;
  const double period = 31.5;
  for (int n = 0; n < 1000; ++n) {
    const double phase = 2 * std::numbers::pi * n / period;
    rec.relay_output.push_back(std::sin(phase + 0.05) >= 0 ? 1.0 : -1.0);
    rec.relay_input.push_back(0.3 * std::sin(phase - 0.2));
    rec.plant_output.push_back(0.3 * std::sin(phase - 0.4));
  }
  relay_analysis_options o;
  o.sample_time_s = ts;
  const auto a = analyze_relay_record(rec, o);
  ASSERT_TRUE(a.ok()) << a.failure_reason;
  EXPECT_NEAR(a.period_samples, period, 0.05);  // whole cycles of 31 and 32 samples in the span
  EXPECT_GT(a.quality.period_spread_rel, 0.0);
}

TEST(RelayAnalysisDegenerate, ConstantRelayOutputIsNoOscillation) {
  relay_record rec;
  rec.relay_output.assign(1000, 5.0);
  rec.relay_input.assign(1000, -0.1);
  rec.plant_output.assign(1000, 2.0);
  relay_analysis_options o;
  o.sample_time_s = ts;
  const auto a = analyze_relay_record(rec, o);
  EXPECT_EQ(a.failure, relay_failure::no_oscillation);
  EXPECT_NE(a.failure_reason.find("relay_output"), std::string::npos);
}

TEST(RelayAnalysisDegenerate, TooFewCyclesAreRejected) {
  const auto cfg = seed_config(5);
  const auto rec = record_relay_experiment(seed_plant, cfg, 90);  // < 3 periods of 32 samples
  const auto a = analyze_relay_record(rec, options_for(cfg));
  EXPECT_EQ(a.failure, relay_failure::too_few_cycles);
  EXPECT_NE(a.failure_reason.find("at least 3"), std::string::npos) << a.failure_reason;
}

TEST(RelayAnalysisDegenerate, GrowingOscillationIsNotSettled) {
  relay_record rec;
  for (int n = 0; n < 400; ++n) {
    const double amp = std::pow(1.1, n / 20);  // +10 % per 20-sample cycle
    const double s = std::sin(2 * std::numbers::pi * n / 20.0 + 0.1);
    rec.relay_output.push_back(s >= 0 ? 1.0 : -1.0);
    rec.relay_input.push_back(amp * s);
    rec.plant_output.push_back(amp * s);
  }
  relay_analysis_options o;
  o.sample_time_s = ts;
  const auto a = analyze_relay_record(rec, o);
  EXPECT_EQ(a.failure, relay_failure::not_settled);
  EXPECT_NE(a.failure_reason.find("amplitude"), std::string::npos) << a.failure_reason;
}

TEST(RelayAnalysisDegenerate, NaNInTheRecordingNamesColumnAndSample) {
  const auto cfg = seed_config(5);
  auto rec = record_relay_experiment(seed_plant, cfg, 2000);
  rec.plant_output[1234] = std::numeric_limits<double>::quiet_NaN();
  const auto a = analyze_relay_record(rec, options_for(cfg));
  EXPECT_EQ(a.failure, relay_failure::bad_record);
  EXPECT_NE(a.failure_reason.find("plant_output[1234]"), std::string::npos) << a.failure_reason;
}

TEST(RelaySimulationDegenerate, SampleLimitGivesAReason) {
  relay_settle_rule rule;
  rule.max_samples = 100;  // the seed loop needs ~800 samples to settle to 1e-9
  const auto r = simulate_relay_experiment(seed_plant, seed_config(5), rule);
  EXPECT_FALSE(r.settled);
  EXPECT_NE(r.failure_reason.find("within 100 samples"), std::string::npos) << r.failure_reason;
}

}  // namespace
}  // namespace relayrig::tuner
