#include "tuner/smith.hpp"

namespace relayrig::tuner {

smith_pi_design design_smith_pi(const first_order_plant& plant, double zeta, double omega_n) {
  smith_pi_design d;
  // Delay-free loop: s^2 + (p + k K_p) s + k K_i = s^2 + 2 zeta omega_n s + omega_n^2.
  d.gains = pi_gains::from_kp_ki((2.0 * zeta * omega_n - plant.p) / plant.k,  // seed 2 eq. 14
                                 omega_n * omega_n / plant.k);                 // seed 2 eq. 14
  if (2.0 * zeta * omega_n < plant.p)
    d.warning = "2 zeta omega_n T_m < 1: K_p is negative (the requested poles are slower than the plant's own)";
  return d;
}

}  // namespace relayrig::tuner
