#pragma once
// Exact zero-order-hold discretisation of the first-order plant with dead time
//   P(s) = k/(s + p) e^{-H s}
// by the modified z-transform. With H/T_s = d + theta (d whole samples, 0 <= theta < 1)
// the input held over [nT_s, (n+1)T_s) is u[n]; over one sample the plant sees
// u[n-d-1] for the first theta T_s and u[n-d] for the last (1 - theta) T_s, so
//   y[n+1] = a y[n] + b_current u[n-d] + b_previous u[n-d-1],
//   a = e^{-p T_s},  b_current = k phi((1 - theta) T_s),  b_previous = k (phi(T_s) - phi((1 - theta) T_s)),
//   phi(x) = int_0^x e^{-p s} ds = (1 - e^{-p x})/p, and phi(x) = x for p = 0 (the integrator k/s).
// This is what a sampled relay test on a linear plant sees, and what the
// first-harmonic Fourier estimate of a settled relay test recovers exactly.
//
// The one rounding rule for the dead time in samples: d = floor(H/T_s + 1e-9),
// theta = H/T_s - d, and theta = 0 when below 1e-9. A dead time within 1e-9
// samples of a whole number is that whole number, from either side: H/T_s is
// computed in floating point (3 * 80e-6 / 80e-6 = 2.9999999999999996), and
// without the rule a whole number of samples would become d - 1 samples plus
// a fraction 1 - 4e-16 (the same plant to rounding, with one tap more).
#include <cmath>
#include <complex>

#include "control/delay_line.hpp"
#include "control/first_order_plant.hpp"

namespace relayrig::control {

struct zoh_plant {
  double sample_time_s = 0.0;   // [s] T_s
  double a = 1.0;               // pole e^{-p T_s}
  double b_current = 0.0;       // weight of u[n-d]     [output unit / input unit]
  double b_previous = 0.0;      // weight of u[n-d-1]   (fractional dead time)
  int delay_samples = 0;        // d (the rounding rule above)
  double delay_fraction = 0.0;  // theta in [0, 1)
};

// phi(x) = int_0^x e^{-p s} ds: the step response of 1/(s + p) at x (x for p = 0).
// expm1 keeps full precision when p x is small (speed loops, p T_s ~ 1e-4).
inline double decay_integral(double p, double x) { return p != 0.0 ? -std::expm1(-p * x) / p : x; }

// Requires sample_time_s > 0, finite k and p, dead_time_s >= 0 (throws
// std::invalid_argument naming the field and the value otherwise). Not
// real-time (validation, exp); do it once at configuration.
zoh_plant discretize_zoh(const first_order_plant& plant, double sample_time_s);

// Y(z)/U(z) = (b_current z^{-d} + b_previous z^{-d-1}) / (z - a) at z = e^{j omega T_s}.
std::complex<double> zoh_response(const zoh_plant& plant, double omega_rad_s);

// The discretised plant stepped sample by sample: step(u[n]) holds u[n] over one
// sample and moves y[n] to y[n+1]. The whole-sample dead time d runs through a
// delay_line (d <= kMaxDelaySamples); u[n-d-1] is the line's previous output.
// Starts at rest (y = 0, every past input 0). Real-time safe: no allocation.
class zoh_first_order {
 public:
  // Throws std::invalid_argument if d > kMaxDelaySamples.
  explicit zoh_first_order(const zoh_plant& coefficients)
      : c_(coefficients), inputs_(coefficients.delay_samples) {}

  void reset() {
    inputs_.reset();
    previous_delayed_ = 0.0;
    y_ = 0.0;
  }
  // New coefficients, at rest (a reconfiguration at a step boundary: no
  // allocation). Throws std::invalid_argument if d > kMaxDelaySamples.
  void reset_to(const zoh_plant& coefficients) {
    inputs_.set_delay(coefficients.delay_samples);
    c_ = coefficients;
    previous_delayed_ = 0.0;
    y_ = 0.0;
  }
  void step(double u) {
    const double u_d = inputs_.step(u);  // u[n-d]
    y_ = c_.a * y_ + c_.b_current * u_d + c_.b_previous * previous_delayed_;
    previous_delayed_ = u_d;  // u[n-d-1] at the next step
  }
  double output() const { return y_; }
  const zoh_plant& coefficients() const { return c_; }

 private:
  zoh_plant c_;
  delay_line inputs_;
  double previous_delayed_ = 0.0;
  double y_ = 0.0;
};

}  // namespace relayrig::control
