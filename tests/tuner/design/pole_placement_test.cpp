// Seed 2 pole placement: the matrix Lambert W solve of eqs. 12-13, the direct
// solve of eq. 7, dominance from an independent root finder, spurious solves.
#include "tuner/pole_placement.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tuner/delay_roots.hpp"
#include "tuner/smith.hpp"

namespace relayrig::tuner {
namespace {

const first_order_plant kSeed2 = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);

TEST(PolePlacement, AssignedPolesAreRootsOfTheCharacteristicEquation) {
  for (double zeta : {0.3, 0.5, 0.7, 0.85, 1.0, 1.5})
    for (double wn : {0.2, 0.4, 0.7}) {
      const auto out = design_lambert_w_pi(kSeed2, zeta, wn);
      ASSERT_TRUE(out.design) << zeta << " " << wn << ": " << out.failure;
      const auto& d = *out.design;
      // Both solves are closed-form linear algebra: residuals are rounding (1e-16 .. 1e-14).
      EXPECT_LT(pole_assignment_residual(kSeed2, d.gains.kp, d.gains.ki, d.assigned.first), 1e-12);
      EXPECT_LT(pole_assignment_residual(kSeed2, d.gains.kp, d.gains.ki, d.assigned.second), 1e-12);
      EXPECT_LT(d.gains_agreement, 1e-12);
    }
}

TEST(PolePlacement, MatrixLambertWReproducesEquations12And13) {
  const auto lw = solve_lambert_w_equations(kSeed2, 0.7, 0.5);
  ASSERT_TRUE(lw.converged);
  EXPECT_EQ(lw.branch, 0);  // 2 Re(lambda) + 1/T_m = -0.45 > -1/h: principal branch
  EXPECT_LT(lw.eq12_residual, 1e-14);
  EXPECT_LT(lw.eigen_residual, 1e-14);
  // Independently: S = W_0(A_d h Q)/h + A has the desired eigenvalues.
  matrix2c a, ad;
  a << 0.0, 1.0, 0.0, -kSeed2.p;
  ad << 0.0, 0.0, -kSeed2.k * lw.gains.ki, -kSeed2.k * lw.gains.kp;
  const auto w = matrix_lambert_w(ad * kSeed2.dead_time_s * lw.q, {0, 0});
  ASSERT_TRUE(w);
  const auto eig = eigenvalues_2x2(*w / kSeed2.dead_time_s + a);
  const auto want = poles_for(0.7, 0.5).first;
  EXPECT_LT(std::min(std::abs(eig[0] - want), std::abs(eig[1] - want)), 1e-12);
}

TEST(PolePlacement, FastPolesNeedBranchMinusOneOnTheNonZeroEigenvalue) {
  // 2 Re(lambda) + 1/T_m = -1.37 < -1/h: the eigenvalue mu e^mu of A_d h Q maps
  // back to mu only on W_{-1}; the design then is not dominant (checked below).
  const auto out = design_lambert_w_pi(kSeed2, 0.9, 0.9);
  ASSERT_TRUE(out.design);
  EXPECT_EQ(out.design->lambert_w.branch, -1);
  EXPECT_FALSE(out.design->dominant);
  EXPECT_GT(out.design->rightmost.front().real(), out.design->assigned.first.real());
}

TEST(PolePlacement, DominanceAgreesWithArgumentPrincipleCount) {
  struct request {
    double zeta, wn;
  };
  for (const auto r : {request{0.7, 0.5}, request{0.85, 0.3}, request{0.4, 0.5}, request{0.3, 2.0},
                       request{0.7, 3.0}, request{0.9, 0.9}, request{0.2, 0.2}}) {
    const auto d = *design_lambert_w_pi(kSeed2, r.zeta, r.wn).design;
    const auto eq = pi_characteristic_equation::of(kSeed2, d.gains.kp, d.gains.ki);
    // Right of a line just left of the assigned pair there are exactly its two
    // roots iff the pair is dominant (1e-3 is far from every other root here).
    const int count = count_roots_right_of(eq, d.assigned.first.real() - 1e-3);
    EXPECT_EQ(d.dominant, count == 2) << r.zeta << " " << r.wn << " count " << count;
  }
}

TEST(PolePlacement, ReportsAtLeastThreeRightmostRootsSortedWithNonNegativeImaginaryPart) {
  const auto d = *design_lambert_w_pi(kSeed2, 0.7, 0.5).design;
  ASSERT_GE(d.rightmost.size(), 3u);
  for (std::size_t i = 0; i < d.rightmost.size(); ++i) {
    EXPECT_GE(d.rightmost[i].imag(), 0.0);
    if (i > 0) {
      EXPECT_GE(d.rightmost[i - 1].real(), d.rightmost[i].real());
    }
  }
  EXPECT_TRUE(d.dominant);
}

TEST(PolePlacement, SpuriousSolveEnforcingOnlyTheRealPartIsRejected) {
  // A nonlinear solve that drives only Re f(lambda) to zero (one equation, two
  // unknowns) can stop anywhere on a line of gains; such a point must fail the
  // complex residual test that design_lambert_w_pi applies.
  const auto poles = poles_for(0.7, 0.5);
  const auto good = *direct_pole_placement(kSeed2, 0.7, 0.5);
  // Re f is linear in (K_p, K_i): move K_p, restore Re f = 0 with K_i.
  const std::complex<double> l = poles.first, e = std::exp(-kSeed2.dead_time_s * l);
  const double dkp = 0.3;
  const double dki = -(kSeed2.k * dkp * l * e).real() / (kSeed2.k * e).real();
  const double kp = good.kp + dkp, ki = good.ki + dki;
  const auto f = pi_characteristic_equation::of(kSeed2, kp, ki).value(l);
  EXPECT_LT(std::abs(f.real()), 1e-14);                                // the real part is satisfied
  EXPECT_GT(pole_assignment_residual(kSeed2, kp, ki, l), 1e-3);        // the complex residual is not
  EXPECT_LT(pole_assignment_residual(kSeed2, good.kp, good.ki, l), 1e-14);
}

TEST(PolePlacement, DoubleAndDistinctRealPoles) {
  const auto d1 = *design_lambert_w_pi(kSeed2, 1.0, 0.3).design;
  const auto eq = pi_characteristic_equation::of(kSeed2, d1.gains.kp, d1.gains.ki);
  EXPECT_LT(std::abs(eq.value(-0.3)), 1e-14);
  EXPECT_LT(std::abs(eq.derivative(-0.3)), 1e-14);  // double root
  EXPECT_TRUE(d1.dominant);
  const auto d2 = *design_lambert_w_pi(kSeed2, 1.5, 0.3).design;
  EXPECT_FALSE(d2.assigned.complex_pair);
  EXPECT_TRUE(d2.dominant);
}

// A double pole (zeta = 1) is reported by the root finder as two roots a few
// 1e-7 of its size apart; it is still the assigned, dominant pair. 400 current
// loops' models near the PMSM preset's (k ~ 500 A/(V s), p ~ 250 1/s, h ~ 120
// us, omega_n h = 0.3): with a 1e-7 tolerance 8 of them were called not
// dominant, each with its next root 5 times further left.
TEST(PolePlacement, ADoublePoleIsDominantThoughTheRootFinderSplitsIt) {
  for (int i = 0; i < 400; ++i) {
    first_order_plant p;
    p.k = 500 + i * 0.37;
    p.p = 250 + i * 0.11;
    p.dead_time_s = 1.2e-4 * (1 + i * 1e-4);
    const auto o = design_lambert_w_pi(p, 1.0, 0.3 / p.dead_time_s);
    ASSERT_TRUE(o.design) << i << ": " << o.failure;
    EXPECT_TRUE(o.design->dominant) << i;
    EXPECT_LT(o.design->rightmost[2].real(), 4.0 * o.design->assigned.first.real()) << i;  // a clear gap
  }
}

TEST(PolePlacement, OverflowingRequestIsRefusedNotReportedAsSuccess) {
  // omega_n = 1e4: e^{h lambda} underflows/overflows and the residual is NaN; a NaN must fail the check.
  const auto out = design_lambert_w_pi(kSeed2, 0.7, 1e4);
  EXPECT_FALSE(out.design);
  EXPECT_FALSE(out.failure.empty());
}

TEST(SmithPredictor, Equation14) {
  const auto a = design_smith_pi(kSeed2, 0.85, 0.3);  // seed 2 Table III: 1.040, 0.360
  EXPECT_NEAR(a.gains.kp, 1.04, 1e-12);
  EXPECT_NEAR(a.gains.ki, 0.36, 1e-12);
  EXPECT_FALSE(a.warning);
  const auto b = design_smith_pi(kSeed2, 0.7, 0.4);  // 1.240, 0.640
  EXPECT_NEAR(b.gains.kp, 1.24, 1e-12);
  EXPECT_NEAR(b.gains.ki, 0.64, 1e-12);
}

TEST(SmithPredictor, WarnsWhenProportionalGainIsNegative) {
  const auto d = design_smith_pi(kSeed2, 0.3, 0.3);  // 2 zeta omega_n T_m = 0.72 < 1
  EXPECT_LT(d.gains.kp, 0.0);
  EXPECT_TRUE(d.warning);
}

}  // namespace
}  // namespace relayrig::tuner
