// PI stabilising set by D-partition (Silva, Datta, Bhattacharyya 2001), checked
// with the independent root finder.
#include "tuner/stability_region.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tuner/delay_roots.hpp"

namespace relayrig::tuner {
namespace {

const first_order_plant kSeed2 = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);

double rightmost_real(const first_order_plant& plant, double kp, double ki) {
  return rightmost_roots(pi_characteristic_equation::of(plant, kp, ki), 1).front().real();
}

TEST(StabilityRegion, Seed2PlantKpRange) {
  const auto r = *pi_stabilising_set(kSeed2);
  EXPECT_DOUBLE_EQ(r.kp_min, -1.0);  // -1/K_m
  EXPECT_NEAR(r.kp_max, 6.9345, 1e-4);
  ASSERT_GE(r.boundary.size(), 3u);
  for (std::size_t i = 1; i < r.boundary.size(); ++i) EXPECT_GT(r.boundary[i].first, r.boundary[i - 1].first);
}

TEST(StabilityRegion, IntegratorKpMaxIsPiOverTwoKh) {
  const first_order_plant integrator{2.0, 0.0, 0.5};
  const auto r = *pi_stabilising_set(integrator);
  EXPECT_DOUBLE_EQ(r.kp_min, 0.0);
  EXPECT_NEAR(r.kp_max, std::numbers::pi / (2.0 * 2.0 * 0.5), 1e-12);
}

TEST(StabilityRegion, BoundaryPointsAreMarginallyStable) {
  // On the boundary a root sits on the imaginary axis; just inside every root is
  // in the left half plane, just outside one is in the right half plane.
  for (const auto& plant : {kSeed2, first_order_plant{2.0, 0.0, 0.5}, first_order_plant{500.0, 250.0, 1e-3}}) {
    const auto r = *pi_stabilising_set(plant, 21);
    for (std::size_t i = 1; i + 1 < r.boundary.size(); ++i) {
      const auto [kp, ki] = r.boundary[i];
      const double scale = std::abs(rightmost_roots(pi_characteristic_equation::of(plant, kp, ki), 1).front());
      // The crossing is found by bisection to 1e-15 in z; Newton-polished roots: |Re s| ~ 1e-13 |s|.
      EXPECT_LT(std::abs(rightmost_real(plant, kp, ki)), 1e-9 * scale) << "kp = " << kp;
      EXPECT_LT(rightmost_real(plant, kp, 0.98 * ki), 0.0) << "kp = " << kp;
      EXPECT_GT(rightmost_real(plant, kp, 1.02 * ki), 0.0) << "kp = " << kp;
    }
  }
}

TEST(StabilityRegion, OutsideTheKpRangeNoIntegralGainStabilises) {
  EXPECT_FALSE(ki_upper_bound(kSeed2, -1.1));
  EXPECT_FALSE(ki_upper_bound(kSeed2, 7.0));
  for (double ki : {0.01, 0.1, 0.5}) EXPECT_GT(rightmost_real(kSeed2, 7.1, ki), 0.0);
}

TEST(StabilityRegion, Seed2DesignsLieInside) {
  // Seed 2 section IV: every design of Tables I-II is in the set (its Fig. 6 of [6]).
  const double designs[][2] = {{1.8808, 0.7775}, {1.6964, 0.7046}, {1.4437, 0.5913}, {1.1175, 0.4498},
                               {1.1361, 0.7738}, {1.2729, 0.7069}, {1.3736, 0.6463}};
  for (const auto& d : designs) {
    const auto ki_max = ki_upper_bound(kSeed2, d[0]);
    ASSERT_TRUE(ki_max);
    EXPECT_LT(d[1], *ki_max);
  }
}

TEST(StabilityRegion, StabilisesIsTheSignOfTheRightmostRoot) {
  // On a grid over and beyond the set: inside exactly where every closed-loop root is in the
  // left half plane (cells 4 % or more from the boundary, where the root finder's sign is certain).
  const auto r = *pi_stabilising_set(kSeed2, 21);
  int inside = 0, outside = 0;
  for (double kp = -1.5; kp <= 7.5; kp += 0.75) {
    for (double ki = -0.2; ki <= 3.0; ki += 0.4) {
      const auto bound = ki_upper_bound(kSeed2, kp);
      if (bound && (std::abs(ki - *bound) < 0.04 * *bound || std::abs(ki) < 0.05)) continue;
      if (std::abs(kp - r.kp_min) < 0.05 || std::abs(kp - r.kp_max) < 0.05) continue;
      const bool stable = rightmost_real(kSeed2, kp, ki) < 0.0;
      EXPECT_EQ(stabilises(kSeed2, kp, ki), stable) << "kp = " << kp << ", ki = " << ki;
      (stable ? inside : outside) += 1;
    }
  }
  EXPECT_GT(inside, 5);
  EXPECT_GT(outside, 20);
}

TEST(StabilityRegion, UndefinedWithoutDeadTimeOrWithNegativeGain) {
  EXPECT_FALSE(pi_stabilising_set(first_order_plant{1.0, 1.0, 0.0}));
  EXPECT_FALSE(pi_stabilising_set(first_order_plant{-1.0, 1.0, 1.0}));
}

}  // namespace
}  // namespace relayrig::tuner
