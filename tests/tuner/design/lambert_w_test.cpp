// Lambert W on every branch (seed 2 eq. 1) and its 2x2 matrix form (eqs. 11-13).
#include "tuner/lambert_w.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <unsupported/Eigen/MatrixFunctions>

namespace relayrig::tuner {
namespace {

using complex_d = std::complex<double>;
constexpr double kInvE = 0.36787944117144232159552377016146;

// Halley's iteration stops at |step| <= 4e-16 (1 + |w|), so w e^w reproduces z
// to a few ulps of |w e^w| ~ |z|: 1e-13 relative leaves room for the
// conditioning of e^w (|w| up to ~40 on the branches tested).
double identity_error(complex_d z, complex_d w) { return std::abs(w * std::exp(w) - z) / std::max(std::abs(z), 1e-300); }

TEST(LambertW, SatisfiesDefiningEquationOnBranchesMinusFiveToFive) {
  const complex_d zs[] = {{1.0, 0.0},  {-0.2, 0.0}, {-1.0, 0.0}, {2.5, 3.0},   {-4.0, -1.0},
                          {0.01, 0.02}, {1e3, -2e3}, {-0.36, 0.01}, {-0.37, -0.001}, {1e-8, 0.0}};
  for (int k = -5; k <= 5; ++k)
    for (const auto z : zs) {
      const auto w = lambert_w(z, k);
      ASSERT_TRUE(w.has_value()) << "k = " << k << " z = " << z;
      EXPECT_LT(identity_error(z, *w), 1e-13) << "k = " << k << " z = " << z << " w = " << *w;
    }
}

TEST(LambertW, EachResultLiesOnTheRequestedBranch) {
  const complex_d zs[] = {{2.5, 3.0}, {-4.0, -1.0}, {0.5, -0.5}, {10.0, 0.1}, {-0.1, 0.3}};
  for (int k = -4; k <= 4; ++k)
    for (const auto z : zs) EXPECT_EQ(lambert_w_branch_of(*lambert_w(z, k)), k) << "k = " << k << " z = " << z;
}

TEST(LambertW, KnownRealValues) {
  EXPECT_NEAR(lambert_w(1.0, 0)->real(), 0.56714329040978387, 1e-15);  // omega constant
  EXPECT_NEAR(lambert_w(std::numbers::e, 0)->real(), 1.0, 1e-15);
  EXPECT_NEAR(lambert_w(-kInvE, 0)->real(), -1.0, 1e-7);  // branch point: sqrt of the rounding of -1/e
  // W_{-1}(-0.1) (Corless et al. 1996, Table; also by bisection of w e^w on w < -1)
  const auto wm1 = lambert_w(-0.1, -1);
  EXPECT_NEAR(wm1->real(), -3.5771520639572972, 1e-13);
  EXPECT_EQ(wm1->imag(), 0.0);
  EXPECT_NEAR(lambert_w(-0.1, 0)->real(), -0.11183255915896297, 1e-15);
}

TEST(LambertW, KnownComplexBranchValues) {
  // W_1(1) and W_{-1}(1) = conj (Corless et al. 1996; also mpmath.lambertw(1, 1)).
  const auto w1 = *lambert_w(1.0, 1);
  EXPECT_NEAR(w1.real(), -1.5339133197935745, 1e-13);
  EXPECT_NEAR(w1.imag(), 4.3751851530618984, 1e-13);
  EXPECT_LT(std::abs(*lambert_w(1.0, -1) - std::conj(w1)), 1e-13);
}

TEST(LambertW, AccurateNextToTheBranchPoint) {
  // z = -1/e + eps: W_0 = -1 + q - q^2/3, W_{-1} = -1 - q - q^2/3 with q = sqrt(2 e eps).
  const double eps = 1e-10;
  const double q = std::sqrt(2.0 * std::numbers::e * eps);
  EXPECT_NEAR(lambert_w(-kInvE + eps, 0)->real(), -1.0 + q - q * q / 3.0, 1e-9);
  EXPECT_NEAR(lambert_w(-kInvE + eps, -1)->real(), -1.0 - q - q * q / 3.0, 1e-9);
}

TEST(LambertW, ZeroHasOnlyThePrincipalValue) {
  EXPECT_EQ(*lambert_w(0.0, 0), complex_d(0.0));
  EXPECT_FALSE(lambert_w(0.0, 1).has_value());
  EXPECT_FALSE(lambert_w(0.0, -1).has_value());
}

TEST(LambertW, BranchesAreContinuousAwayFromTheirCuts) {
  // W_k is analytic off its cuts: along |z| = 2 from arg -pi + 0.01 to pi - 0.01
  // (never crossing the negative real axis), consecutive values 0.0063 apart in z
  // move by at most |W'| |dz| <= |dz|/|z| * |W/(1+W)| < 0.01.
  for (int k = -3; k <= 3; ++k) {
    complex_d prev = *lambert_w(std::polar(2.0, -std::numbers::pi + 0.01), k);
    for (int i = 1; i <= 1000; ++i) {
      const double arg = -std::numbers::pi + 0.01 + (2.0 * std::numbers::pi - 0.02) * i / 1000.0;
      const complex_d w = *lambert_w(std::polar(2.0, arg), k);
      ASSERT_LT(std::abs(w - prev), 0.01) << "k = " << k << " arg = " << arg;
      prev = w;
    }
  }
}

TEST(LambertW, PrincipalBranchJumpsToTheConjugateAcrossItsCut) {
  // z = -1 +- i 1e-12: W_0 above and below the cut (-inf, -1/e] are conjugate.
  const complex_d above = *lambert_w({-1.0, 1e-12}, 0), below = *lambert_w({-1.0, -1e-12}, 0);
  EXPECT_NEAR(above.imag(), 1.3372357014306895, 1e-12);  // W_0(-1) = -0.31813 + 1.33724 i
  EXPECT_NEAR(std::abs(above - std::conj(below)), 0.0, 1e-10);
  // The value on the cut is the limit from above (counter-clockwise continuity).
  EXPECT_NEAR(std::abs(*lambert_w(-1.0, 0) - above), 0.0, 1e-10);
}

TEST(MatrixLambertW, SolvesWExpWEqualsM) {
  matrix2c m;
  m << complex_d(0.3, 0.1), complex_d(-0.2, 0.0), complex_d(0.5, 0.0), complex_d(-0.1, 0.4);
  for (int k : {0, 1, -1}) {
    const auto w = matrix_lambert_w(m, k);
    ASSERT_TRUE(w.has_value());
    const matrix2c we = *w * w->exp();  // Eigen's Pade-based exponential, independent of Sylvester's formula
    EXPECT_LT((we - m).norm(), 1e-12) << "k = " << k;
  }
}

TEST(MatrixLambertW, ZeroEigenvalueAdmitsOnlyBranchZero) {
  // Seed 2: A_d has a zero first row, so A_d h Q is singular.
  matrix2c m;
  m << 0.0, 0.0, -0.25, -0.45;
  EXPECT_TRUE(matrix_lambert_w(m, {0, 0}).has_value());
  EXPECT_TRUE(matrix_lambert_w(m, {-1, 0}).has_value());  // branch -1 on the non-zero eigenvalue only
  EXPECT_FALSE(matrix_lambert_w(m, {0, -1}).has_value());
  EXPECT_FALSE(matrix_lambert_w(m, 1).has_value());
}

TEST(MatrixLambertW, DefectiveMatrixUsesTheConfluentForm) {
  matrix2c m;  // Jordan block, eigenvalue 0.2 twice
  m << 0.2, 1.0, 0.0, 0.2;
  const auto w = matrix_lambert_w(m, 0);
  ASSERT_TRUE(w.has_value());
  // The confluent form is exact here ((M - mu I)^2 = 0): only rounding remains.
  EXPECT_LT((*w * w->exp() - m).norm(), 1e-13);
}

TEST(MatrixExp, MatchesEigenMatrixExponential) {
  matrix2c m;
  m << complex_d(-1.0, 0.5), complex_d(2.0, 0.0), complex_d(0.1, -0.3), complex_d(0.4, 0.0);
  EXPECT_LT((matrix_exp_2x2(m) - m.exp()).norm(), 1e-13 * m.exp().norm());
}

}  // namespace
}  // namespace relayrig::tuner
