#pragma once
// First-order plant with optional dead time, the model both seed papers tune:
//   P(s) = k / (s + p) * e^{-h s}
// seed 1 eq. 3 writes k/(s + p) (current loop: k = 1/L, p = R/L); seed 2 eq. 2
// writes K_m/(T_m s + 1) e^{-h s}, the same plant with k = K_m/T_m, p = 1/T_m.
// A value type (no state); response() is real-time safe.
#include <complex>

namespace relayrig::control {

struct first_order_plant {
  double k = 1.0;            // [output unit / (input unit * s)] numerator gain
  double p = 1.0;            // [1/s] pole at s = -p; p >= 0 (p = 0: integrator k/s)
  double dead_time_s = 0.0;  // [s] pure delay h >= 0

  // K_m/(T_m s + 1) e^{-h s}; requires tm_s > 0.
  static first_order_plant from_gain_and_time_constant(double km, double tm_s, double dead_time_s) {
    return {km / tm_s, 1.0 / tm_s, dead_time_s};
  }
  double static_gain() const { return k / p; }        // K_m (infinite for an integrator)
  double time_constant_s() const { return 1.0 / p; }  // T_m

  // P(j omega) of the continuous plant, dead time included exactly.
  std::complex<double> response(double omega_rad_s) const {
    const std::complex<double> s{0.0, omega_rad_s};
    return k / (s + p) * std::exp(-s * dead_time_s);
  }
};

}  // namespace relayrig::control
