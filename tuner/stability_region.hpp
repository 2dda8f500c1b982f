#pragma once
// The set of PI gains (K_p, K_i) that stabilise P(s) = k/(s + p) e^{-hs}, k > 0,
// p >= 0, h > 0, by D-partition (Silva, Datta and Bhattacharyya, "PI
// stabilization of first-order systems with time delay", Automatica 37, 2001;
// seed 2 checks its designs against their Fig. 6). Roots cross the imaginary
// axis only at s = 0 (the line K_i = 0) or at s = j omega with
//   k K_p = omega sin(omega h) - p cos(omega h),
//   k K_i = omega^2 cos(omega h) + p omega sin(omega h),
// so for fixed K_p the loop is stable for 0 < K_i < min over those crossings with K_i > 0.
#include <optional>
#include <utility>
#include <vector>

#include "tuner/plant.hpp"

namespace relayrig::tuner {

struct pi_stabilising_region {
  double kp_min = 0.0;  // -p/k (the s = 0 crossing meets omega -> 0)
  double kp_max = 0.0;  // K_p where the first crossing curve meets K_i = 0: tan z = -z/(p h), z = omega h
  // (kp, ki_max) with kp increasing from kp_min to kp_max; ki_max = 0 at both ends.
  std::vector<std::pair<double, double>> boundary;
};

// Empty unless k > 0, p >= 0 and h > 0 (the caller validates and says which).
std::optional<pi_stabilising_region> pi_stabilising_set(const first_order_plant& plant, int boundary_points = 201);

// ki_max(K_p): the least positive K_i on a crossing curve for this K_p, empty
// outside (kp_min, kp_max). The crossings z = omega h are searched in (0, 6 pi].
std::optional<double> ki_upper_bound(const first_order_plant& plant, double kp);

// (kp, ki) strictly inside the set: kp_min < kp < kp_max and 0 < ki < ki_upper_bound(kp).
bool stabilises(const first_order_plant& plant, double kp, double ki);

}  // namespace relayrig::tuner
