// The firmware's sampled loop with the Smith predictor, predicted
// (tuner/smith_loop.hpp): a perfect model takes the dead time out of the loop
// exactly, the sampled loop converges on seed 2's continuous figures (Tables
// III-IV), and with a model error its stability and final value are the loop's.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "control/pi_controller.hpp"
#include "tuner/closed_loop.hpp"
#include "tuner/smith.hpp"
#include "tuner/smith_loop.hpp"

namespace relayrig::tuner {
namespace {

constexpr double kTs = 80e-6;  // [s] the firmware's current loop (seed 1 section 4.2)

// The delay-free loop, written out: the firmware's Tustin PI on the exact ZOH
// of k/(s + p), y0[n+1] = e^{-p T} y0[n] + (k/p)(1 - e^{-p T}) u0[n].
struct delay_free_loop {
  std::vector<double> y, u;
};
delay_free_loop run_delay_free(double k, double p, const pi_gains& g, double ts, int n) {
  control::pi_controller pi;
  pi.configure(g, ts);
  delay_free_loop out;
  double y = 0.0;
  const double a = std::exp(-p * ts), b = k / p * (1.0 - a);
  for (int i = 0; i <= n; ++i) {
    const double u = pi.step(1.0 - y);
    out.y.push_back(y);
    out.u.push_back(u);
    y = a * y + b * u;
  }
  return out;
}

// With a perfect model the controller sees the delay-free model's output, so
// u[n] is the delay-free loop's and y(t) = y0(t - H): at t = nT, with H = (d +
// theta) T, y[n] = y0((n - d - 1) T + (1 - theta) T), the delay-free plant
// advanced (1 - theta) T from sample n - d - 1 under u0[n - d - 1].
void expect_delayed_copy(double sampled_dead_time_samples) {
  const double k = 500.0, p = 250.0;  // seed 1's current loop 500/(s + 250)
  const double h_sampled = sampled_dead_time_samples * kTs;
  const first_order_plant fitted{k, p, h_sampled + 0.5 * kTs};  // the fit includes the hold's T_s/2
  const pi_gains g = design_smith_pi(fitted, 0.7, 3000.0).gains;
  const int n = 600;
  const auto loop = predict_smith_loop_on_model(fitted, g, kTs, n * kTs);
  ASSERT_TRUE(loop.stable);
  ASSERT_EQ(loop.response.y.size(), static_cast<std::size_t>(n + 1));
  const auto free = run_delay_free(k, p, g, kTs, n);
  const int d = static_cast<int>(std::floor(sampled_dead_time_samples + 1e-9));
  const double theta = sampled_dead_time_samples - d;
  const double tau = (1.0 - theta) * kTs;
  for (int i = 0; i <= n; ++i) {
    EXPECT_NEAR(loop.response.u[i], free.u[i], 1e-11 * (1.0 + std::abs(free.u[i]))) << "sample " << i;
    const int j = i - d - 1;
    const double expected =
        j < 0 ? 0.0 : std::exp(-p * tau) * free.y[j] + k * (1.0 - std::exp(-p * tau)) / p * free.u[j];
    EXPECT_NEAR(loop.response.y[i], expected, 1e-12) << "sample " << i;
  }
}

TEST(SmithLoop, APerfectModelGivesTheDelayFreeLoopDelayedByTheDeadTime) {
  expect_delayed_copy(1.0);   // the converter's one period: a machine's current loop
  expect_delayed_copy(2.37);  // a fraction: both input taps of the modified z-transform
  expect_delayed_copy(0.0);   // no delay beyond the hold: the predictor adds nothing
}

// Seed 2's plant K_m = 1, T_m = 4, h = 1 (k = 0.25, p = 0.25), sampled at
// T_s = 1 ms: the fitted model's h includes T_s/2, so the sampled loop's dead
// time is 0.9995 s, and the delay-free inner loop (Tustin PI, ZOH plant) lags
// by the other T_s/2 on average. That lag sits inside the inner loop, so the
// sampled loop's figures differ from the continuous loop's by O(omega_n T_s/2)
// relative (2e-4 here): checked against our continuous Smith loop within
// 2 omega_n T_s (the settling time, read where the response crosses the 2 %
// band slowly, moves most), and against the printed tables to a unit of their
// last digit (Table IV) and 0.05 % (Table III: the paper's own integration is
// 0.03 % off the exact response, docs/method-design.md).
TEST(SmithLoop, ConvergesOnSeed2TablesIIIAndIVForAFineSampleTime) {
  const first_order_plant plant = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);
  const double ts = 1e-3;
  first_order_plant fitted = plant;
  fitted.dead_time_s = plant.dead_time_s + 0.5 * ts;
  struct row {
    double zeta, omega_n, settling, rise, overshoot, iae, ise;  // Table IV (T_s, T_r, M_p), Table III (IAE, ISE)
  };
  for (const row r : {row{0.85, 0.3, 9.60, 5.97, 1.80, 4.0730, 2.6613}, row{0.7, 0.4, 14.1, 3.71, 7.82, 3.4568, 2.2417}}) {
    const pi_gains g = design_smith_pi(plant, r.zeta, r.omega_n).gains;
    const auto sampled = predict_smith_loop_on_model(fitted, g, ts, 30.0);
    ASSERT_TRUE(sampled.stable);
    evaluation_options o;
    o.smith_predictor = true;
    o.horizon_s = 30.0;
    const auto continuous = evaluate_pi_loop(plant, g.kp, g.ki, o);
    const double rel = 2.0 * r.omega_n * ts;
    EXPECT_NEAR(*sampled.step.overshoot_pct, *continuous.overshoot_pct, rel * 100.0) << r.zeta;
    EXPECT_NEAR(*sampled.step.rise_time_s, *continuous.rise_time_s, rel * *continuous.rise_time_s) << r.zeta;
    EXPECT_NEAR(*sampled.step.settling_time_s, *continuous.settling_time_s, rel * *continuous.settling_time_s) << r.zeta;
    EXPECT_NEAR(sampled.step.iae, *continuous.iae, rel * *continuous.iae) << r.zeta;
    EXPECT_NEAR(sampled.step.ise, *continuous.ise, rel * *continuous.ise) << r.zeta;
    const double last_digit = r.settling >= 10.0 ? 0.1 : 0.01;
    EXPECT_NEAR(*sampled.step.settling_time_s, r.settling, last_digit) << r.zeta;
    EXPECT_NEAR(*sampled.step.rise_time_s, r.rise, 0.01) << r.zeta;
    EXPECT_NEAR(*sampled.step.overshoot_pct, r.overshoot, 0.01) << r.zeta;
    EXPECT_NEAR(sampled.step.iae, r.iae, 5e-4 * r.iae) << r.zeta;
    EXPECT_NEAR(sampled.step.ise, r.ise, 5e-4 * r.ise) << r.zeta;
  }
}

// With a model error the loop is the polynomial's: a stable one ends at the
// reference (the PI's integral holds r = y + y_m0 - y_md, and y_m0 = y_md at
// rest), an unstable one grows. The polynomial and the simulation are
// independent computations of the same loop.
TEST(SmithLoop, WithAModelErrorTheCharacteristicPolynomialAgreesWithTheSimulation) {
  const first_order_plant fitted{500.0, 250.0, 1.5 * kTs};  // a current loop's fit: one sample of delay
  const pi_gains g = design_smith_pi(fitted, 0.7, 3000.0).gains;
  struct mismatch {
    double gain, pole, delay_samples;
    bool stable;
  };
  // The true plant's gain 20 % high, its pole 40 % low, a sample more or less of
  // delay: stable and ending at 1; a gain 4 times the model's with 3 samples more: unstable.
  for (const mismatch m : {mismatch{1.2, 1.0, 1.0, true}, mismatch{1.0, 0.6, 1.0, true}, mismatch{1.0, 1.0, 2.0, true},
                           mismatch{1.0, 1.0, 0.0, true}, mismatch{4.0, 1.0, 4.0, false}}) {
    const first_order_plant truth{500.0 * m.gain, 250.0 * m.pole, m.delay_samples * kTs};
    const auto loop = predict_smith_loop(fitted, truth, g, kTs, 4000 * kTs);
    EXPECT_EQ(loop.stable, m.stable) << m.gain << " " << m.pole << " " << m.delay_samples;
    const double tail = std::abs(loop.response.y.back() - 1.0);
    if (m.stable)
      EXPECT_LT(tail, 1e-9) << m.gain << " " << m.pole << " " << m.delay_samples;
    else
      EXPECT_GT(tail, 1e3) << m.gain << " " << m.pole << " " << m.delay_samples;
  }
}

TEST(SmithLoop, AModelTheFirmwareCannotRunIsRefusedNamingTheField) {
  const pi_gains g = pi_gains::from_kp_ki(1.0, 100.0);
  try {
    predict_smith_loop_on_model({500.0, 250.0, 0.2 * kTs}, g, kTs, 0.01);  // h < T_s/2
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("dead_time_s: expected T_s/2", 0), 0u) << e.what();
  }
  EXPECT_THROW(predict_smith_loop_on_model({500.0, 250.0, 2000.0 * kTs}, g, kTs, 0.01), std::invalid_argument);
}

}  // namespace
}  // namespace relayrig::tuner
