#pragma once
// Smith predictor PI (seed 2, section III and eq. 14): with a perfect model the
// dead time leaves the loop, so the PI places the delay-free closed loop's poles
// at lambda = -zeta omega_n +- j omega_n sqrt(1 - zeta^2).
#include <optional>
#include <string>

#include "tuner/plant.hpp"

namespace relayrig::tuner {

struct smith_pi_design {
  pi_gains gains;              // K_ps, K_is [1/s]
  std::optional<std::string> warning;  // set when K_p < 0 (2 zeta omega_n T_m < 1)
};

// seed 2 eq. 14: K_p = (2 zeta omega_n T_m - 1)/K_m, K_i = omega_n^2 T_m / K_m,
// written for P(s) = k/(s + p) (K_m = k/p, T_m = 1/p) as K_p = (2 zeta omega_n - p)/k,
// K_i = omega_n^2 / k, which also covers the integrator p = 0.
// Requires zeta > 0, omega_n > 0, k != 0 (the caller validates).
smith_pi_design design_smith_pi(const first_order_plant& plant, double zeta, double omega_n_rad_s);

}  // namespace relayrig::tuner
