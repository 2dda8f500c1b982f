#pragma once
// A point of a plant's Nyquist curve at one frequency: what a relay test
// identifies (seed 1 eq. 13, or a first-harmonic estimate) and what a PI design
// moves (seed 1 eqs. 14-17). A value type; real-time safe.
#include <complex>

namespace relayrig::control {

struct nyquist_point {
  double omega_rad_s = 0.0;  // [rad/s]
  double magnitude = 0.0;    // |P(j omega)| [output unit / input unit]
  double phase_rad = 0.0;    // arg P(j omega) [rad], in (-2 pi, 0]
  std::complex<double> value() const { return std::polar(magnitude, phase_rad); }
};

}  // namespace relayrig::control
