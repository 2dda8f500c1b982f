// Model fit, baselines, grid campaign and the delay search (seed 1 step 5).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tuner/baselines.hpp"
#include "tuner/campaign.hpp"
#include "tuner/model_fit.hpp"

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;

std::vector<nyquist_point> points_of(const first_order_plant& p, std::initializer_list<double> omegas) {
  std::vector<nyquist_point> out;
  for (double w : omegas) out.push_back(to_nyquist_point(w, p.response(w)));
  return out;
}

// Exact FOPDT data: the fit recovers the parameters to the LM stopping
// tolerance (1e-14 relative cost change), measured ~1e-9.
TEST(ModelFit, RecoversAnExactFirstOrderPlantWithDeadTime) {
  const first_order_plant truth{500.0, 250.0, 1.7e-4};
  const auto fit = fit_first_order_model(points_of(truth, {900.0, 1700.0, 2500.0, 4000.0}));
  EXPECT_NEAR(fit.model.k / truth.k, 1.0, 1e-6);
  EXPECT_NEAR(fit.model.p / truth.p, 1.0, 1e-6);
  EXPECT_NEAR(fit.model.dead_time_s / truth.dead_time_s, 1.0, 1e-6);
  EXPECT_LT(fit.rms_rel_error, 1e-8);
}

TEST(ModelFit, HoldsThePoleAtZeroForAnIntegrator) {
  const first_order_plant truth{30.0, 0.0, 0.01};
  const auto fit = fit_first_order_model(points_of(truth, {2.0, 5.0, 9.0}));
  EXPECT_GE(fit.model.p, 0.0);
  EXPECT_LT(fit.model.p, 1e-6);
  EXPECT_NEAR(fit.model.k / truth.k, 1.0, 1e-6);
  // A slightly unstable-looking data set is held at the bound p = 0.
  const auto unstable = fit_first_order_model(points_of({30.0, -0.5, 0.01}, {2.0, 5.0, 9.0}));
  EXPECT_TRUE(unstable.pole_at_bound);
  EXPECT_GT(unstable.rms_rel_error, 1e-4);
}

TEST(ModelFit, ImpliesTheCurrentLoopsResistanceAndInductance) {
  const double l_h = 2e-3, r_ohm = 0.5;  // plant 1/(L s + R)
  const first_order_plant truth{1.0 / l_h, r_ohm / l_h, 1e-4};
  const auto fit = fit_first_order_model(points_of(truth, {500.0, 1500.0, 3000.0}));
  const auto rl = current_loop_from_model(fit.model);
  EXPECT_NEAR(rl.inductance_h / l_h, 1.0, 1e-6);
  EXPECT_NEAR(rl.resistance_ohm / r_ohm, 1.0, 1e-6);
}

// Sampled data: the fit to the Fourier points of relay tests on 500/(s+250)
// finds the ZOH's half sample as dead time. The discrete response is not
// exactly FOPDT (O((w T_s)^2) ~ 1 % at 16 samples per period), hence 3 %.
TEST(ModelFit, RelayFourierPointsGiveTheZohHalfSampleAsDeadTime) {
  const first_order_plant seed{500.0, 250.0, 0.0};
  relay_experiment_config cfg;
  cfg.sample_time_s = 80e-6;
  cfg.filter_tc_s = 80e-6 / 0.3;
  const auto table = run_campaign(seed, cfg, {3, 5, 7, 9, 12}, {}, nyquist_estimator::fourier);
  ASSERT_TRUE(table.model.has_value());
  EXPECT_NEAR(table.model->model.k / 500.0, 1.0, 0.03);
  EXPECT_NEAR(table.model->model.p / 250.0, 1.0, 0.03);
  EXPECT_NEAR(table.model->model.dead_time_s / 40e-6, 1.0, 0.03);
  EXPECT_LT(table.model->rms_rel_error, 0.01);
}

TEST(ModelFit, RejectsFewerThanTwoFrequencies) {
  EXPECT_THROW(fit_first_order_model(points_of({1.0, 1.0, 0.0}, {1.0})), std::invalid_argument);
  EXPECT_THROW(fit_first_order_model(points_of({1.0, 1.0, 0.0}, {1.0, 1.0})), std::invalid_argument);
}

TEST(Baselines, ZieglerNicholsFromTheCriticalPoint) {
  const auto g = ziegler_nichols_pi({100.0, 0.25, -pi});
  EXPECT_DOUBLE_EQ(g.kp, 0.45 * 4.0);
  EXPECT_DOUBLE_EQ(g.ti_s, 2 * pi / 100.0 / 1.2);
  EXPECT_DOUBLE_EQ(g.ki, g.kp / g.ti_s);
}

TEST(Baselines, SimcForLagAndIntegratorPlants) {
  const auto lag = simc_pi({2.0, 0.5, 0.1});  // K = 4, tau_1 = 2, theta = 0.1, tau_c = theta
  EXPECT_DOUBLE_EQ(lag.kp, 1.0 / (2.0 * 0.2));
  EXPECT_DOUBLE_EQ(lag.ti_s, std::min(2.0, 0.8));
  const auto integ = simc_pi({2.0, 0.0, 0.1}, 0.3);
  EXPECT_DOUBLE_EQ(integ.kp, 1.0 / (2.0 * 0.4));
  EXPECT_DOUBLE_EQ(integ.ti_s, 1.6);
  EXPECT_THROW(simc_pi({2.0, 1.0, 0.0}), std::invalid_argument);
}

// The bisection finds the same delay as trying every delay, with fewer experiments.
TEST(TargetSearch, FindsTheLongestDelayMeetingTheBandwidth) {
  const first_order_plant seed{500.0, 250.0, 0.0};
  relay_experiment_config cfg;
  cfg.sample_time_s = 80e-6;
  cfg.filter_tc_s = 80e-6 / 0.3;
  std::vector<int> delays;
  for (int m = 1; m <= 20; ++m) delays.push_back(m);
  const auto table = run_campaign(seed, cfg, delays, {45.0}, nyquist_estimator::fourier);
  for (double target : {1500.0, 2500.0, 4000.0}) {
    int expected = -1;
    for (const auto& pt : table.points)
      if (pt.designs[0].achieved_bandwidth_rad_s && *pt.designs[0].achieved_bandwidth_rad_s >= target)
        expected = pt.loop_delay_samples;
    const auto r = search_delay_for_bandwidth(seed, cfg, 45.0, nyquist_estimator::fourier, target, 1, 20);
    ASSERT_TRUE(r.found) << r.failure_reason;
    EXPECT_EQ(r.loop_delay_samples, expected) << "target " << target;
    EXPECT_GE(*r.design.achieved_bandwidth_rad_s, target);
    EXPECT_LE(r.probes.size(), 7u);
    EXPECT_TRUE(r.monotone);
  }
  const auto too_fast = search_delay_for_bandwidth(seed, cfg, 45.0, nyquist_estimator::fourier, 1e6, 1, 20);
  EXPECT_FALSE(too_fast.found);
  EXPECT_NE(too_fast.failure_reason.find("bandwidth"), std::string::npos);
}

}  // namespace
}  // namespace relayrig::tuner
