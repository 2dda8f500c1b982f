// The ZOH first-order plant with dead time (control/zoh_plant.hpp) against the
// continuous solution: for a step held from t = 0, y(t) = (k/p)(1 - e^{-p (t - H)})
// for t > H, and k (t - H) for the integrator p = 0. Zero-order hold is exact for
// a piecewise-constant input, so the samples must equal the continuous response.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>

#include "control/zoh_plant.hpp"

namespace relayrig::control {
namespace {

constexpr double kTs = 80e-6;  // [s] seed 1 section 4.2

double continuous_step(const first_order_plant& pl, double t) {
  const double since = t - pl.dead_time_s;
  if (since <= 0.0) return 0.0;
  return pl.p == 0.0 ? pl.k * since : pl.k / pl.p * (1.0 - std::exp(-pl.p * since));
}

TEST(ZohPlant, StepResponseEqualsTheContinuousResponseAtTheSamples) {
  // Seed 1's 500/(s + 250), with no, a whole and a fractional dead time.
  for (const double h_samples : {0.0, 3.0, 2.37, 0.5}) {
    const first_order_plant pl{500.0, 250.0, h_samples * kTs};
    zoh_first_order plant(discretize_zoh(pl, kTs));
    for (int n = 1; n <= 400; ++n) {
      plant.step(1.0);
      // y ~ 2; each step rounds a few ulps and a = 0.98 forgets them: 1e-13 absolute is ~50 ulps of 2.
      ASSERT_NEAR(plant.output(), continuous_step(pl, n * kTs), 1e-13) << "H = " << h_samples << " T_s, n = " << n;
    }
  }
}

TEST(ZohPlant, IntegratorGivesTheRampDelayedByTheDeadTime) {
  // p = 0: k/s e^{-Hs}, whose step response is k (t - H) for t > H (no division by p).
  const first_order_plant pl{30.0, 0.0, 1.25 * kTs};
  const zoh_plant zp = discretize_zoh(pl, kTs);
  EXPECT_EQ(zp.a, 1.0);
  zoh_first_order plant(zp);
  for (int n = 1; n <= 1000; ++n) {
    plant.step(1.0);
    ASSERT_NEAR(plant.output(), continuous_step(pl, n * kTs), 1e-15 * n) << n;  // one rounding per step
  }
}

TEST(ZohPlant, DeadTimeWithinRoundingOfWholeSamplesIsThatWholeNumber) {
  // 3 * 80e-6 / 80e-6 evaluates to 2.9999999999999996: the rule makes it 3 samples, no fraction.
  const zoh_plant below = discretize_zoh({500.0, 250.0, 3 * kTs}, kTs);
  EXPECT_EQ(below.delay_samples, 3);
  EXPECT_EQ(below.delay_fraction, 0.0);
  EXPECT_EQ(below.b_previous, 0.0);
  const zoh_plant above = discretize_zoh({500.0, 250.0, 3 * kTs * (1 + 1e-13)}, kTs);
  EXPECT_EQ(above.delay_samples, 3);
  EXPECT_EQ(above.delay_fraction, 0.0);
  // A real fraction is kept: 2.37 samples = 2 + 0.37.
  const zoh_plant frac = discretize_zoh({500.0, 250.0, 2.37 * kTs}, kTs);
  EXPECT_EQ(frac.delay_samples, 2);
  EXPECT_NEAR(frac.delay_fraction, 0.37, 1e-12);
}

TEST(ZohPlant, FrequencyResponseIsTheTransformOfTheSteppedImpulseResponse) {
  // sum_n h[n] z^{-n} of the stepped plant's impulse response (input 1 at n = 0)
  // against zoh_response; |a| = 0.98, so 4000 samples leave a tail below 1e-30.
  const first_order_plant pl{500.0, 250.0, 1.3 * kTs};
  const zoh_plant zp = discretize_zoh(pl, kTs);
  for (const double omega : {100.0, 2454.4, 20000.0}) {
    zoh_first_order plant(zp);
    std::complex<double> sum{0.0, 0.0};
    for (int n = 0; n < 4000; ++n) {
      sum += plant.output() * std::polar(1.0, -omega * n * kTs);
      plant.step(n == 0 ? 1.0 : 0.0);
    }
    EXPECT_LT(std::abs(sum / zoh_response(zp, omega) - 1.0), 1e-12) << omega;
  }
}

TEST(ZohPlant, ResponseTendsToTheContinuousPlantAtLowFrequency) {
  // Sampling adds half a sample of delay: P_zoh(e^{jwT}) ~ P(jw) e^{-jwT/2} for w T << 1.
  // The rest is aliasing, O(k T w T) ~ 3e-5 here relative to |P| = 2, and O((wT)^2).
  const first_order_plant pl{500.0, 250.0, 2.37 * kTs};
  const double omega = 10.0;  // w T = 8e-4
  const auto ratio =
      zoh_response(discretize_zoh(pl, kTs), omega) / (pl.response(omega) * std::polar(1.0, -omega * kTs / 2));
  EXPECT_LT(std::abs(ratio - 1.0), 1e-4);
  // ... and at a higher frequency the half-sample approximation is visibly off (the test can fail).
  const double fast = 20000.0;
  const auto far = zoh_response(discretize_zoh(pl, kTs), fast) / (pl.response(fast) * std::polar(1.0, -fast * kTs / 2));
  EXPECT_GT(std::abs(far - 1.0), 1e-3);
}

TEST(ZohPlant, BadParametersAreRefusedNamingTheField) {
  auto message = [](const first_order_plant& pl, double ts) {
    try {
      discretize_zoh(pl, ts);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message({1.0, 1.0, 0.0}, 0.0).rfind("sample_time_s:", 0), 0u);
  EXPECT_EQ(message({1.0, 1.0, -1e-3}, kTs).rfind("dead_time_s:", 0), 0u);
  EXPECT_EQ(message({1.0, std::nan(""), 0.0}, kTs).rfind("p:", 0), 0u);
  EXPECT_EQ(message({1.0, 1.0, 0.0}, kTs), "");
  // A dead time longer than the delay line is refused by the stepped plant.
  EXPECT_THROW(zoh_first_order(discretize_zoh({1.0, 1.0, (kMaxDelaySamples + 1) * kTs}, kTs)),
               std::invalid_argument);
  EXPECT_NO_THROW(zoh_first_order(discretize_zoh({1.0, 1.0, (kMaxDelaySamples + 0.5) * kTs}, kTs)));
}

}  // namespace
}  // namespace relayrig::control
