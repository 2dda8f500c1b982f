#pragma once
// Exact zero-order-hold discretisation of the first-order plant with dead time
//   P(s) = k/(s + p) e^{-H s},  H = (d + theta) T_s,  d integer, 0 <= theta < 1,
// by the modified z-transform: over one sample the held input u[n-d] acts for
// (1 - theta) T_s and u[n-d-1] for theta T_s, so
//   y[n+1] = a y[n] + b_current u[n-d] + b_previous u[n-d-1],  a = e^{-p T_s}.
// This is what a sampled relay test on a linear plant sees, and what the
// first-harmonic Fourier estimate of a settled relay test recovers exactly.
#include <complex>

#include "tuner/plant.hpp"

namespace relayrig::tuner {

struct zoh_plant {
  double sample_time_s = 0.0;  // [s] T_s
  double a = 1.0;              // pole e^{-p T_s}
  double b_current = 0.0;      // weight of u[n-d]     [output unit / input unit]
  double b_previous = 0.0;     // weight of u[n-d-1]   (fractional dead time)
  int delay_samples = 0;       // d = floor(H / T_s)
};

// Requires sample_time_s > 0, plant.p >= 0, plant.dead_time_s >= 0 (throws
// std::invalid_argument naming the field otherwise).
zoh_plant discretize_zoh(const first_order_plant& plant, double sample_time_s);

// Frequency response of the ZOH-discretised plant, Y(z)/U(z) at z = e^{j omega T_s}:
// (b_current z^{-d} + b_previous z^{-d-1}) / (z - a).
std::complex<double> zoh_response(const zoh_plant& plant, double omega_rad_s);

}  // namespace relayrig::tuner
