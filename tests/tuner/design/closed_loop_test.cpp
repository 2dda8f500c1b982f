// Closed-loop evaluation against closed forms and limits.
#include "tuner/closed_loop.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "tuner/delay_roots.hpp"

namespace relayrig::tuner {
namespace {

const first_order_plant kSeed2 = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);

// Step response of T(s) = (b1 s + b0)/(s^2 + a1 s + a0), b0 = a0 (PI on k/(s+p),
// no dead time: b1 = k K_p, a1 = p + k K_p, a0 = k K_i), underdamped:
//   y = 1 + e^{-sigma t} (-cos wd t + B sin wd t),  B = (b1 - sigma)/wd.
struct second_order_step {
  double sigma, wd, b;
  double y(double t) const { return 1.0 + std::exp(-sigma * t) * (-std::cos(wd * t) + b * std::sin(wd * t)); }
  // y' = e^{-sigma t} (c1 cos + c2 sin): the first peak is the first zero of y'.
  double peak_time() const {
    const double c1 = sigma + wd * b, c2 = -sigma * b + wd;
    double t = std::atan2(-c1, c2);
    while (t <= 0.0) t += std::numbers::pi;
    return t / wd;
  }
  double first_time_at(double level) const {
    double lo = 0.0, hi = peak_time();
    for (int i = 0; i < 200; ++i) (y(0.5 * (lo + hi)) < level ? lo : hi) = 0.5 * (lo + hi);
    return 0.5 * (lo + hi);
  }
};

TEST(Evaluate, NoDeadTimeMatchesTheAnalyticSecondOrderStepResponse) {
  const first_order_plant plant{2.0, 1.0, 0.0};
  const double kp = 0.5, ki = 2.0;
  const double b1 = plant.k * kp, a1 = plant.p + plant.k * kp, a0 = plant.k * ki;
  const double sigma = a1 / 2.0, wd = std::sqrt(a0 - sigma * sigma);
  const second_order_step exact{sigma, wd, (b1 - sigma) / wd};
  evaluation_options opt;
  opt.horizon_s = 20.0;
  const auto ev = evaluate_pi_loop(plant, kp, ki, opt);
  ASSERT_TRUE(ev.stable);
  // Without dead time the simulation is the exact ZOH discretisation of the LTI
  // loop; what remains is the sampling of the metrics: the parabolic peak is
  // O(dt^3)-accurate, interpolated crossings O(dt^2) with dt = tau/200.
  EXPECT_NEAR(*ev.overshoot_pct, (exact.y(exact.peak_time()) - 1.0) * 100.0, 1e-4);
  EXPECT_NEAR(*ev.rise_time_s, exact.first_time_at(0.9) - exact.first_time_at(0.1), 1e-5);
  // ISE in closed form: e = 1 - y = e^{-sigma t} (cos wd t - B sin wd t), and
  // int e^{-2 sigma t} {cos^2, sin^2, sin 2wd t} dt = {1/(4 sigma) +- sigma/(4 r), wd/(2 r)}, r = sigma^2 + wd^2.
  const double r = sigma * sigma + wd * wd, bb = exact.b;
  const double ise_exact = (1.0 / (4.0 * sigma) + sigma / (4.0 * r)) + bb * bb * (1.0 / (4.0 * sigma) - sigma / (4.0 * r)) -
                           bb * wd / (2.0 * r);
  EXPECT_NEAR(*ev.ise, ise_exact, 1e-6 * ise_exact);  // trapezoid on e^2 (exact for linear pieces): O(dt^2)
}

TEST(Evaluate, SmithPredictorIsTheDelayFreeResponseDelayed) {
  // With a perfect model y(t) = y0(t - h): rise and overshoot equal the delay-free
  // loop's, settling and IAE grow by h, ISE by h (e = 1 during the delay).
  const double kp = 1.04, ki = 0.36;  // seed 2 eq. 14 for (0.85, 0.3)
  evaluation_options smith;
  smith.smith_predictor = true;
  const auto with_delay = evaluate_pi_loop(kSeed2, kp, ki, smith);
  first_order_plant free = kSeed2;
  free.dead_time_s = 0.0;
  evaluation_options shorter;
  shorter.horizon_s = 30.0 - kSeed2.dead_time_s;
  const auto delay_free = evaluate_pi_loop(free, kp, ki, shorter);
  ASSERT_TRUE(with_delay.stable && delay_free.stable);
  // Both on grids of ~5 ms (not the same one): crossings agree to O(dt^2), the
  // trapezoid integrals to dt^2/12 int |e''| ~ 2e-6.
  EXPECT_NEAR(*with_delay.rise_time_s, *delay_free.rise_time_s, 1e-5);
  EXPECT_NEAR(*with_delay.overshoot_pct, *delay_free.overshoot_pct, 1e-5);
  EXPECT_NEAR(*with_delay.settling_time_s, *delay_free.settling_time_s + 1.0, 1e-4);
  EXPECT_NEAR(*with_delay.iae, *delay_free.iae + 1.0, 1e-5);
  EXPECT_NEAR(*with_delay.ise, *delay_free.ise + 1.0, 1e-5);
  EXPECT_FALSE(with_delay.margins.phase_margin_deg);  // margins are not defined for the predictor loop
}

TEST(Evaluate, PoleZeroCancellingPiGivesTheFirstOrderClosedForm) {
  // K_i/K_p = p: L = k K_p e^{-hs}/s. With h = 0: y = 1 - e^{-a t}, a = k K_p:
  // rise ln 9 / a, settling ln 50 / a, IAE 1/a, ISE 1/(2a), no overshoot.
  const first_order_plant plant{500.0, 250.0, 0.0};  // seed 1's current loop
  const double kp = 2.0, ki = kp * plant.p, a = plant.k * kp;
  evaluation_options opt;
  opt.horizon_s = 0.1;
  const auto ev = evaluate_pi_loop(plant, kp, ki, opt);
  // The samples are exact; with a dt = 1/200 the trapezoid rule errs by
  // (a dt)^2/12 = 2.1e-6 relative, the interpolated crossings by about half that.
  const double tol = 3e-6;
  EXPECT_NEAR(*ev.rise_time_s, std::log(9.0) / a, tol * std::log(9.0) / a);
  EXPECT_NEAR(*ev.settling_time_s, std::log(50.0) / a, tol * std::log(50.0) / a);
  EXPECT_NEAR(*ev.iae, 1.0 / a, tol / a);
  // e^2 decays twice as fast: (2 a dt)^2/12 = 8e-6 bounds its quadrature error.
  EXPECT_NEAR(*ev.ise, 0.5 / a, 1e-5 * 0.5 / a);
  EXPECT_EQ(*ev.overshoot_pct, 0.0);
  EXPECT_NEAR(*ev.bandwidth_rad_s, a, 1e-6 * a);  // T = a/(s + a)
  EXPECT_NEAR(*ev.margins.phase_margin_deg, 90.0, 1e-6);
  EXPECT_FALSE(ev.margins.gain_margin_db);
}

TEST(Evaluate, SampledLoopApproachesTheContinuousOneAsTheSampleTimeShrinks) {
  const double kp = 0.86903, ki = 0.27410;
  const auto cont = evaluate_pi_loop(kSeed2, kp, ki);
  auto rel = [&](double ts) {
    evaluation_options opt;
    opt.sample_time_s = ts;
    const auto ev = evaluate_pi_loop(kSeed2, kp, ki, opt);
    return std::abs(*ev.iae / *cont.iae - 1.0);
  };
  const double e_coarse = rel(0.05), e_mid = rel(0.01), e_fine = rel(0.002);
  // ZOH + Tustin errs by O(T_s): the error shrinks about in proportion.
  EXPECT_LT(e_mid, e_coarse / 3.0);
  EXPECT_LT(e_fine, e_mid / 3.0);
  EXPECT_LT(e_fine, 2e-4);
}

TEST(Evaluate, SchurCohnAgreesWithTheDiscretePolesOfTheCurrentLoop) {
  // 500/(s + 250) at T_s = 80 us with 1.5 samples of dead time: increasing K_p
  // crosses from stable to unstable; the Schur-Cohn verdict must match the
  // moduli of the companion matrix's eigenvalues of the same polynomial.
  const first_order_plant plant{500.0, 250.0, 120e-6};
  const double ts = 80e-6;
  for (double kp : {0.5, 1.0, 2.0, 3.0, 4.0, 6.0}) {
    const double ki = 1388.0 * kp;
    evaluation_options opt;
    opt.sample_time_s = ts;
    opt.horizon_s = 0.05;
    const auto ev = evaluate_pi_loop(plant, kp, ki, opt);
    // Characteristic polynomial (z - 1)(z - a) z^{d+1} + (c0 z + c1)(g0 z + g1), d = 1, f = 0.5.
    const double a = std::exp(-plant.p * ts);
    auto phi = [&](double t) { return -std::expm1(-plant.p * t) / plant.p; };
    const double g0 = plant.k * phi(0.5 * ts), g1 = plant.k * (phi(ts) - phi(0.5 * ts));
    const double c0 = kp + 0.5 * ki * ts, c1 = -kp + 0.5 * ki * ts;
    Eigen::VectorXd poly = Eigen::VectorXd::Zero(5);  // z^0..z^4
    poly(2) += a;
    poly(3) += -(1.0 + a);
    poly(4) += 1.0;
    poly(0) += c1 * g1;
    poly(1) += c0 * g1 + c1 * g0;
    poly(2) += c0 * g0;
    Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(4, 4);
    for (int i = 0; i < 4; ++i) companion(0, i) = -poly(3 - i) / poly(4);
    for (int i = 1; i < 4; ++i) companion(i, i - 1) = 1.0;
    const double radius = companion.eigenvalues().cwiseAbs().maxCoeff();
    EXPECT_EQ(ev.stable, radius < 1.0) << "kp = " << kp << " radius = " << radius;
  }
}

TEST(Evaluate, SchurCohnOnKnownPolynomials) {
  EXPECT_TRUE(schur_stable({0.25, 0.0, 1.0}));    // z^2 + 0.25: |z| = 0.5
  EXPECT_FALSE(schur_stable({4.0, 0.0, 1.0}));    // |z| = 2
  EXPECT_FALSE(schur_stable({-1.0, 0.0, 1.0}));   // z = +-1 on the circle
  EXPECT_TRUE(schur_stable({0.06, -0.5, 1.0}));   // (z - 0.2)(z - 0.3)
  EXPECT_FALSE(schur_stable({-1.2, -0.1, 1.0}));  // (z - 1.2)(z + 1)... roots 1.15, -1.05
}

TEST(Evaluate, StabilityVerdictAgreesWithArgumentPrincipleOnAGainGrid) {
  // Across and around seed 2's stabilising set (K_p in (-1, 6.93), K_i up to ~3.2):
  // stable iff no root lies right of Re s = 0 by an independent count.
  for (double kp = -1.5; kp <= 8.0; kp += 0.7)
    for (double ki = -0.3; ki <= 4.0; ki += 0.45) {
      const auto ev = evaluate_pi_loop(kSeed2, kp, ki);
      const int unstable_roots = count_roots_right_of(pi_characteristic_equation::of(kSeed2, kp, ki), 0.0);
      ASSERT_GE(unstable_roots, 0);
      EXPECT_EQ(ev.stable, unstable_roots == 0) << "kp = " << kp << " ki = " << ki;
    }
}

TEST(Evaluate, UnstableLoopHasMarginsAndNullStepMetrics) {
  const auto ev = evaluate_pi_loop(kSeed2, 8.0, 1.0);  // far outside the stabilising set (kp_max 6.93)
  EXPECT_FALSE(ev.stable);
  EXPECT_TRUE(ev.margins.phase_margin_deg);
  EXPECT_LT(*ev.margins.phase_margin_deg, 0.0);
  EXPECT_LT(*ev.margins.gain_margin_db, 0.0);
  EXPECT_FALSE(ev.overshoot_pct || ev.rise_time_s || ev.settling_time_s || ev.iae || ev.ise || ev.bandwidth_rad_s);
}

TEST(Evaluate, ZeroGainsAreNotAsymptoticallyStable) {
  // K_p = K_i = 0 leaves the controller's integrator pole at s = 0.
  const auto ev = evaluate_pi_loop(kSeed2, 0.0, 0.0);
  EXPECT_FALSE(ev.stable);
  EXPECT_FALSE(ev.iae);
}

TEST(Evaluate, SmithPredictorOnAnIntegratorIsNotInternallyStable) {
  evaluation_options opt;
  opt.smith_predictor = true;
  EXPECT_FALSE(evaluate_pi_loop(first_order_plant{1.0, 0.0, 1.0}, 1.0, 0.1, opt).stable);
}

TEST(Evaluate, StoppingAtRestDoesNotChangeTheIntegrals) {
  // The current loop settles in milliseconds; a 30 s horizon ends the simulation
  // at rest (|1 - y| < 1e-13), and must give the integrals of a 50 ms horizon.
  const first_order_plant plant{500.0, 250.0, 0.0};
  evaluation_options long_run, short_run;
  long_run.sample_time_s = short_run.sample_time_s = 80e-6;
  short_run.horizon_s = 0.05;
  const auto a = evaluate_pi_loop(plant, 3.157, 3.157 * 1388.0, long_run);
  const auto b = evaluate_pi_loop(plant, 3.157, 3.157 * 1388.0, short_run);
  EXPECT_TRUE(a.stopped_at_rest);
  EXPECT_NEAR(*a.iae, *b.iae, 1e-12);
  EXPECT_NEAR(*a.ise, *b.ise, 1e-12);
  EXPECT_EQ(*a.settling_time_s, *b.settling_time_s);
}

TEST(Evaluate, IntegrationStepFollowsThePlantTimeScale) {
  evaluation_options opt;
  opt.horizon_s = 0.05;
  const auto fast = evaluate_pi_loop(first_order_plant{500.0, 250.0, 0.0}, 3.157, 3.157 * 1388.0, opt);
  const auto slow = evaluate_pi_loop(kSeed2, 0.86903, 0.27410);
  EXPECT_LT(fast.integration_step_s, 1e-5);  // microseconds for the current loop
  EXPECT_GT(slow.integration_step_s, 1e-3);  // milliseconds for seed 2's plant
}

TEST(Evaluate, DisturbanceAtThePlantInputIsRejectedByTheIntegrator) {
  evaluation_options opt;
  opt.curves = true;
  opt.horizon_s = 30.0;
  const auto ev = evaluate_pi_loop(kSeed2, 0.86903, 0.27410, opt);
  ASSERT_FALSE(ev.disturbance.y.empty());
  // Before 30 s + h the disturbance has not reached the output; 30 s later the
  // integral action has brought y back to 1; in between y exceeds 1 by O(10 K_m).
  double peak = 0.0;
  for (std::size_t i = 0; i < ev.disturbance.t_s.size(); ++i) {
    const double t = ev.disturbance.t_s[i], y = ev.disturbance.y[i];
    if (t > 31.0) peak = std::max(peak, y);
    if (t > 25.0 && t < 31.0) {
      EXPECT_NEAR(y, ev.step.y.back(), 5e-3);
    }
  }
  EXPECT_GT(peak, 2.0);
  EXPECT_NEAR(ev.disturbance.y.back(), 1.0, 0.02);
  EXPECT_FALSE(ev.frequency.empty());
}

}  // namespace
}  // namespace relayrig::tuner
