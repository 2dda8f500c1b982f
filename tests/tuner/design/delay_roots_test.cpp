// Roots of s^2 + p s + k (K_p s + K_i) e^{-hs} (seed 2 eq. 7 / T_m) by
// collocation + Newton, against independent counts and closed forms.
#include "tuner/delay_roots.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace relayrig::tuner {
namespace {

const pi_characteristic_equation kSeed2{0.25, 0.25, 1.0, 1.4437, 0.5913};  // K_m = 1, T_m = 4, h = 1

TEST(DelayRoots, EveryReportedRootSatisfiesTheQuasiPolynomial) {
  const auto roots = rightmost_roots(kSeed2, 6);
  ASSERT_EQ(roots.size(), 6u);
  for (const auto& r : roots) {
    // Newton stops at a relative step of 1e-14; the residual is then rounding.
    EXPECT_LT(std::abs(kSeed2.value(r)), 1e-12 * kSeed2.term_scale(r)) << r;
    EXPECT_GE(r.imag(), 0.0);
  }
  for (std::size_t i = 1; i < roots.size(); ++i) EXPECT_GE(roots[i - 1].real(), roots[i].real());
}

TEST(DelayRoots, CollocationOrderDoesNotChangeTheRightmostRoots) {
  const auto coarse = rightmost_roots(kSeed2, 4, 16);
  const auto fine = rightmost_roots(kSeed2, 4, 48);
  ASSERT_EQ(coarse.size(), fine.size());
  for (std::size_t i = 0; i < coarse.size(); ++i) EXPECT_LT(std::abs(coarse[i] - fine[i]), 1e-10) << i;
}

TEST(DelayRoots, ArgumentPrincipleCountMatchesCollocation) {
  // Counting roots right of vertical lines between the reported roots: each
  // line's count must equal the number of collocation roots (pairs counted twice) right of it.
  const pi_characteristic_equation cases[] = {kSeed2, {0.25, 0.25, 1.0, 3.0347, -4.4244}, {0.25, 0.25, 1.0, 8.0, 1.0},
                                              {500.0, 250.0, 1e-3, 3.157, 4382.0}, {2.0, 0.0, 0.5, 0.6, 0.3}};
  for (const auto& eq : cases) {
    const auto roots = rightmost_roots(eq, 5);
    ASSERT_GE(roots.size(), 3u);
    for (std::size_t i = 0; i + 1 < roots.size(); ++i) {
      const double sigma = 0.5 * (roots[i].real() + roots[i + 1].real());
      if (roots[i].real() - roots[i + 1].real() < 1e-6) continue;
      int expected = 0;
      for (std::size_t j = 0; j <= i; ++j) expected += roots[j].imag() > 0.0 ? 2 : 1;
      EXPECT_EQ(count_roots_right_of(eq, sigma), expected) << "kp = " << eq.kp << " sigma = " << sigma;
    }
  }
}

TEST(DelayRoots, WithoutDeadTimeTheRootsAreTheQuadratics) {
  // s^2 + (p + k K_p) s + k K_i with p = 1, k = 2, K_p = 1.5, K_i = 5: s = -2 +- j 2.449...
  const pi_characteristic_equation eq{2.0, 1.0, 0.0, 1.5, 5.0};
  const auto roots = rightmost_roots(eq, 4);
  ASSERT_EQ(roots.size(), 1u);  // one pair, listed once
  EXPECT_NEAR(roots[0].real(), -2.0, 1e-14);
  EXPECT_NEAR(roots[0].imag(), std::sqrt(6.0), 1e-14);
}

TEST(DelayRoots, DoubleRootIsCountedTwice) {
  // k K_p = k K_i = 0 on the integrator: f = s^2.
  const pi_characteristic_equation eq{1.0, 0.0, 1.0, 0.0, 0.0};
  const auto roots = rightmost_roots(eq, 2);
  ASSERT_FALSE(roots.empty());
  EXPECT_LT(std::abs(roots[0]), 1e-6);
  EXPECT_EQ(count_roots_right_of(eq, -0.5), 2);
}

}  // namespace
}  // namespace relayrig::tuner
