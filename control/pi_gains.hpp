#pragma once
// Gains of the PI controller C(s) = K_p + K_i/s = K_p (1 + 1/(T_i s)) with
// T_i = K_p/K_i (seed 1 eq. 2; seed 2 writes K_p + K_i/s). Both forms are kept:
// the firmware runs (K_p, K_i), seed 1's design (eq. 16) yields T_i and the
// tables print it. Build with from_kp_ki or from_kp_ti so that T_i = K_p/K_i holds.
// A value type; real-time safe.
#include <limits>

namespace relayrig::control {

struct pi_gains {
  double kp = 0.0;  // K_p [plant input unit / plant output unit]
  double ki = 0.0;  // K_i = K_p/T_i [plant input unit / (plant output unit s)]
  double ti_s = std::numeric_limits<double>::infinity();  // [s] T_i; infinite without integral action

  static pi_gains from_kp_ki(double kp, double ki) {
    return {kp, ki, ki != 0.0 ? kp / ki : std::numeric_limits<double>::infinity()};
  }
  static pi_gains from_kp_ti(double kp, double ti_s) { return {kp, kp / ti_s, ti_s}; }
};

}  // namespace relayrig::control
