// The two Nyquist-point estimators against the exact response of the sampled
// plant, and the exact ZOH discretisation itself, on plants of our own.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "tuner/campaign.hpp"
#include "tuner/discrete_plant.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;

// A step held by the ZOH is a step, so the discrete plant must equal the
// continuous step response k/p (1 - e^{-p (t - H)}) at every sample, fractional
// dead time included (modified z-transform). Only rounding separates them: 1e-12.
TEST(DiscretePlant, StepResponseEqualsContinuousAtSamplesWithFractionalDeadTime) {
  const double ts = 1e-3;
  for (const first_order_plant pl : {first_order_plant{40.0, 8.0, 0.0}, first_order_plant{40.0, 8.0, 2.37e-3},
                                     first_order_plant{3.0, 0.0, 0.61e-3}}) {
    const auto d = discretize_zoh(pl, ts);
    double y = 0.0;
    for (int n = 0; n < 200; ++n) {
      const double t = n * ts;
      const double tt = std::max(0.0, t - pl.dead_time_s);
      const double exact = pl.p > 0 ? pl.k / pl.p * (1.0 - std::exp(-pl.p * tt)) : pl.k * tt;
      EXPECT_NEAR(y, exact, 1e-12 * std::max(1.0, std::abs(exact))) << "n " << n;
      // u[n] = 1 for n >= 0, 0 before: the inputs u[n-d], u[n-d-1].
      const double u_d = n - d.delay_samples >= 0 ? 1.0 : 0.0;
      const double u_d1 = n - d.delay_samples - 1 >= 0 ? 1.0 : 0.0;
      y = d.a * y + d.b_current * u_d + d.b_previous * u_d1;
    }
  }
}

// For slow sampling the discrete response tends to P(j w) e^{-j w T_s/2}; at
// w T_s = 0.01 the difference is O((w T_s)^2) ~ 1e-4 relative.
TEST(DiscretePlant, ResponseApproachesContinuousWithHalfSampleDelay) {
  const first_order_plant pl{500.0, 250.0, 1.3e-4};
  const double ts = 1e-5, w = 1000.0;
  const auto g = zoh_response(discretize_zoh(pl, ts), w);
  const auto c = pl.response(w) * std::polar(1.0, -w * ts / 2);
  EXPECT_LT(std::abs(g / c - 1.0), 1e-4);
}

struct case_t {
  first_order_plant plant;
  double ts;
  int m;
  loop_filter filter;
};

std::vector<case_t> own_cases() {
  std::vector<case_t> out;
  const double ts = 1e-4;
  for (const first_order_plant pl : {first_order_plant{2000.0, 10.0, 0.0}, first_order_plant{1000.0, 0.0, 1.37 * ts},
                                     first_order_plant{50.0, 5.0, 3.6 * ts}, first_order_plant{500.0, 250.0, 0.5 * ts},
                                     first_order_plant{80.0, 400.0, 2.0 * ts}})
    for (int m : {0, 1, 3, 6})
      for (loop_filter f : {loop_filter::tustin, loop_filter::none}) out.push_back({pl, ts, m, f});
  return out;
}

relay_experiment_config config_of(const case_t& c) {
  relay_experiment_config cfg;
  cfg.sample_time_s = c.ts;
  cfg.relay_amplitude = 2.0;
  cfg.loop_delay_samples = c.m;
  cfg.filter_tc_s = c.ts / 0.3;
  cfg.filter = c.filter;
  return cfg;
}

// In periodic steady state the DFT over whole periods of y = P_d u is exactly
// P_d(e^{j w T_s}) U. What remains is the decaying transient: the settle rule
// (relay-input peak change < 1e-9 between periods) leaves a transient of that
// order, and rounding adds ~1e-13. Measured worst case below 1e-10.
TEST(FourierEstimate, EqualsExactDiscreteResponse) {
  double worst = 0.0;
  for (const auto& c : own_cases()) {
    const auto id = identify_by_relay(c.plant, config_of(c));
    ASSERT_TRUE(id.experiment.settled) << id.experiment.failure_reason;
    const double err = std::abs(id.fourier.value() / id.truth.value() - 1.0);
    EXPECT_LT(err, 1e-9) << "k " << c.plant.k << " p " << c.plant.p << " H " << c.plant.dead_time_s << " M " << c.m;
    worst = std::max(worst, err);
  }
  RecordProperty("worst_fourier_rel_error", std::to_string(worst));
  std::printf("Fourier estimate: worst relative error against the exact discrete response %.3g\n", worst);
}

// The describing function (seed 1 eq. 13) is an approximation: the relay input is
// not a sinusoid, and eq. 13 uses the continuous arctan(T_f w) and ignores the
// ZOH's half sample. Its error is measured and printed; the test pins that it is
// a real error (> 1e-3 somewhere), so that it cannot silently be replaced by the truth.
TEST(DescribingFunction, ErrorAgainstExactResponseIsReported) {
  double worst_mag = 0.0, worst_phase = 0.0;
  for (const auto& c : own_cases()) {
    const auto id = identify_by_relay(c.plant, config_of(c));
    ASSERT_TRUE(id.experiment.settled);
    const double mag = id.describing_function.magnitude / id.truth.magnitude - 1.0;
    const double ph = std::remainder(id.describing_function.phase_rad - id.truth.phase_rad, 2 * pi);
    worst_mag = std::max(worst_mag, std::abs(mag));
    worst_phase = std::max(worst_phase, std::abs(ph));
  }
  const first_order_plant seed{500.0, 250.0, 0.0};
  for (int m : {1, 3, 5, 7, 9}) {
    relay_experiment_config cfg = config_of({seed, 80e-6, m, loop_filter::tustin});
    cfg.sample_time_s = 80e-6;
    cfg.filter_tc_s = 80e-6 / 0.3;
    const auto id = identify_by_relay(seed, cfg);
    std::printf("seed 1 plant M=%d: N=%d  DF |P| %+.2f %%, phase %+.4f rad;  Fourier |P| %+.1e, phase %+.1e rad\n", m,
                id.experiment.period_samples, 100 * (id.describing_function.magnitude / id.truth.magnitude - 1),
                id.describing_function.phase_rad - id.truth.phase_rad, id.fourier.magnitude / id.truth.magnitude - 1,
                id.fourier.phase_rad - id.truth.phase_rad);
  }
  RecordProperty("worst_df_magnitude_rel_error", std::to_string(worst_mag));
  RecordProperty("worst_df_phase_error_rad", std::to_string(worst_phase));
  std::printf("describing function on own plants: worst |P| error %.3g relative, worst phase error %.3g rad\n",
              worst_mag, worst_phase);
  EXPECT_GT(std::max(worst_mag, worst_phase), 1e-3);
}

// seed 1 eq. 13 on numbers worked by hand: w = 1000, T_f = 1e-3 (arctan 1 = pi/4),
// tau = 0.5e-3: phi = -pi + 0.5 + pi/4; A = pi 2/(4 4) sqrt(2).
TEST(DescribingFunction, Eq13OnAHandWorkedPoint) {
  const auto p = describing_function_point(1000.0, 2.0, 4.0, 0.5e-3, 1e-3);
  EXPECT_NEAR(p.phase_rad, -pi + 0.5 + pi / 4, 1e-15);
  EXPECT_NEAR(p.magnitude, pi * 2.0 / 16.0 * std::sqrt(2.0), 1e-15);
}

}  // namespace
}  // namespace relayrig::tuner
