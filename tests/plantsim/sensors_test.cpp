// Sensors as the DSP sees them, and the project's noise generator.
#include <gtest/gtest.h>

#include <cmath>

#include "plantsim/plant.hpp"
#include "plantsim/rng.hpp"
#include "plantsim/sensors.hpp"
#include "plantsim_test_configs.hpp"

namespace relayrig::plantsim {
namespace {

TEST(NoiseGenerator, SameSeedGivesBitIdenticalStream) {
  noise_rng a(123), b(123), c(124);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const double x = a.gaussian();
    ASSERT_EQ(x, b.gaussian());
    differs |= x != c.gaussian();
  }
  EXPECT_TRUE(differs);
}

// Mean and variance of 200,000 samples: standard errors 1/sqrt(n) = 0.0022 and
// sqrt(2/n) = 0.0032; 5 sigma bounds.
TEST(NoiseGenerator, BoxMullerSamplesHaveZeroMeanAndUnitVariance) {
  noise_rng r(7);
  const int n = 200000;
  double s = 0, s2 = 0, s4 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = r.gaussian();
    s += x;
    s2 += x * x;
    s4 += x * x * x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 0.011);
  EXPECT_NEAR(s2 / n, 1.0, 0.016);
  EXPECT_NEAR(s4 / n, 3.0, 0.1);  // Gaussian kurtosis
}

TEST(NoiseGenerator, ExperimentSeedsDependOnRunSeedAndIndex) {
  EXPECT_EQ(experiment_seed(1, 0), experiment_seed(1, 0));
  EXPECT_NE(experiment_seed(1, 0), experiment_seed(1, 1));
  EXPECT_NE(experiment_seed(1, 0), experiment_seed(2, 0));
  EXPECT_NE(experiment_seed(0, 1), experiment_seed(1, 0));
}

TEST(AdcQuantiser, TwelveBitsOverFiftyAmpsHasA24MilliampLsbAndSaturates) {
  const double lsb = 100.0 / 4096;
  EXPECT_EQ(adc_quantise(0.0, 50, 12), 0.0);
  EXPECT_NEAR(adc_quantise(1.0, 50, 12), std::round(1.0 / lsb) * lsb, 1e-15);
  EXPECT_LE(std::abs(adc_quantise(3.3, 50, 12) - 3.3), lsb / 2);
  EXPECT_EQ(adc_quantise(80.0, 50, 12), 50.0 - lsb);
  EXPECT_EQ(adc_quantise(-80.0, 50, 12), -50.0);
}

TEST(PhaseCurrentSensors, GainErrorAndOffsetAppearAsConfigured) {
  auto j = test::pmsm_json();
  j["current_gain_error"] = {0.02, 0.0, -0.01};
  j["current_offset_a"] = {0.1, -0.2, 0.0};
  j["adc_bits"] = 24;  // quantisation below 1e-5 A
  drive_plant p(test::config(j));
  drive_state x = p.state();
  x[sx::id_a] = 10;  // theta = 0: i_a = 10, i_b = i_c = -5
  p.set_state(x);
  drive_sensors s(p.config().sensors, 1);
  const auto m = s.sample(p);
  EXPECT_NEAR(m.phase_current_a[0], 1.02 * 10 + 0.1, 1e-5);
  EXPECT_NEAR(m.phase_current_a[1], -5 - 0.2, 1e-5);
  EXPECT_NEAR(m.phase_current_a[2], 0.99 * -5, 1e-5);
  EXPECT_NEAR(m.dc_link_v, 270, 1e-12);
}

TEST(ResolverSensor, AngleIsElectricalQuantisedAndWrapped) {
  auto j = test::pmsm_json();
  j["resolver_bits"] = 10;
  drive_plant p(test::config(j));
  drive_state x = p.state();
  x[sx::theta_m_rad] = 0.7;  // theta_e = 7 rad -> 7 - 2 pi
  p.set_state(x);
  drive_sensors s(p.config().sensors, 1);
  const double lsb = 2 * M_PI / 1024;
  const double th = s.sample(p).rotor_angle_rad;
  EXPECT_GE(th, 0.0);
  EXPECT_LT(th, 2 * M_PI);
  EXPECT_LE(7.0 - 2 * M_PI - th, lsb);
  EXPECT_GE(7.0 - 2 * M_PI - th, 0.0);
  EXPECT_NEAR(std::fmod(th / lsb, 1.0), 0.0, 1e-9);
}

TEST(PhaseCurrentSensors, NoiseHasTheConfiguredStandardDeviation) {
  auto j = test::pmsm_json();
  j["current_noise_a"] = 0.5;
  j["adc_bits"] = 20;
  drive_plant p(test::config(j));
  drive_sensors s(p.config().sensors, 99);
  double s2 = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double v = s.sample(p).phase_current_a[1];
    s2 += v * v;
  }
  EXPECT_NEAR(std::sqrt(s2 / n), 0.5, 0.5 * 5 / std::sqrt(2.0 * n));
}

}  // namespace
}  // namespace relayrig::plantsim
