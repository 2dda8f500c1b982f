#pragma once
// Classical PI rules for comparison rows beside the relay designs.
#include "tuner/nyquist_design.hpp"
#include "tuner/plant.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::tuner {

// Ziegler-Nichols PI from the critical point: K_p = 0.45 K_u, T_i = T_u / 1.2,
// with K_u = 1/|P(j w_u)| (= 4u/(pi a) by the describing function, seed 1 eq. 7)
// and T_u = 2 pi / w_u. The point should be the phase crossover (phase -pi), as a
// relay test without inserted delay and filter gives it.
pi_gains ziegler_nichols_pi(const nyquist_point& critical_point);

// SIMC PI (Skogestad 2003) for k e^{-theta s}/(s + p), i.e. K = k/p, tau_1 = 1/p:
//   K_c = 1/(k (tau_c + theta)),  T_i = min(1/p, 4 (tau_c + theta));
// for an integrator (p = 0) T_i = 4 (tau_c + theta). tau_c < 0 means tau_c = theta
// (SIMC's default for tight control). Requires tau_c + theta > 0.
pi_gains simc_pi(const first_order_plant& model, double tau_c_s = -1.0);

}  // namespace relayrig::tuner
