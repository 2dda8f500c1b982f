#pragma once
// Discrete PI controller C(s) = K_p + K_i/s (seed 1 eq. 2) discretised by Tustin,
// s = (2/T_s)(z - 1)/(z + 1), as the firmware runs it: in positional form
//   u[n] = K_p e[n] + I[n],  I[n] = I[n-1] + K_i T_s (e[n] + e[n-1])/2,
// with output limits and anti-windup by conditional integration: while the error
// pushes the output past a limit, the integrator moves only as far as puts the
// output at that limit (seed 1 section 4.2 uses "output saturation and
// anti-windup"), and I is kept within the limits, so the output holds at the
// limit and leaves it as soon as the error reverses.
// Without saturation this is C(z) = (c0 z + c1)/(z - 1) (tustin_pi below).
// Real-time safe: no allocation, no locks.
#include <algorithm>
#include <complex>
#include <limits>

#include "control/pi_gains.hpp"

namespace relayrig::control {

// The transfer function of the unsaturated controller:
//   C(z) = (c0 z + c1)/(z - 1),  c0 = K_p + K_i T_s/2,  c1 = -K_p + K_i T_s/2,
// i.e. u[n] = u[n-1] + c0 e[n] + c1 e[n-1].
struct tustin_pi {
  double c0 = 0.0, c1 = 0.0;
  static tustin_pi of(const pi_gains& gains, double sample_time_s) {
    return {gains.kp + 0.5 * gains.ki * sample_time_s, -gains.kp + 0.5 * gains.ki * sample_time_s};
  }
  std::complex<double> response(std::complex<double> z) const { return (c0 * z + c1) / (z - 1.0); }
};

class pi_controller {
 public:
  // output_limit > 0: |u| <= output_limit (infinity: no limit).
  void configure(const pi_gains& gains, double sample_time_s,
                 double output_limit = std::numeric_limits<double>::infinity()) {
    gains_ = gains;
    ts_ = sample_time_s;
    limit_ = output_limit;
  }
  // Off only in a deliberately broken firmware (firmware_defect::no_anti_windup):
  // the integrator then runs through the limit and the output stays saturated
  // long after the error reversed.
  void set_anti_windup(bool on) { anti_windup_ = on; }
  void reset() {
    integral_ = 0.0;
    previous_error_ = 0.0;
  }
  double step(double error) {
    const double candidate = integral_ + gains_.ki * ts_ * 0.5 * (error + previous_error_);
    previous_error_ = error;
    const double proportional = gains_.kp * error;
    double next = candidate;
    if (!anti_windup_) {
      integral_ = candidate;
      return std::clamp(proportional + integral_, -limit_, limit_);
    }
    // Pushing out: integrate only up to the value that puts the output at the
    // limit (never beyond, never back against the error), so that the output
    // reaches the limit and holds there.
    if (error > 0.0 && proportional + candidate > limit_)
      next = std::min(candidate, std::max(integral_, limit_ - proportional));
    else if (error < 0.0 && proportional + candidate < -limit_)
      next = std::max(candidate, std::min(integral_, -limit_ - proportional));
    integral_ = std::clamp(next, -limit_, limit_);
    return std::clamp(proportional + integral_, -limit_, limit_);
  }
  double integral() const { return integral_; }

 private:
  pi_gains gains_{};
  double ts_ = 1.0;
  double limit_ = std::numeric_limits<double>::infinity();
  double integral_ = 0.0;
  double previous_error_ = 0.0;
  bool anti_windup_ = true;
};

}  // namespace relayrig::control
