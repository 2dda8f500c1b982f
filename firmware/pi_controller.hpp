#pragma once
// Discrete PI controller of the emulated DSP firmware: C(s) = K_p + K_i/s
// (seed 1 eq. 2) discretised by Tustin, with output limits and anti-windup by
// conditional integration (the integrator is frozen while the output saturates
// in the direction the error pushes; seed 1 section 4.2 uses "output saturation
// and anti-windup"). Real-time safe: no allocation, no locks.
#include <algorithm>
#include <cmath>

namespace relayrig::firmware {

struct pi_gains {
  double kp = 0.0;  // proportional gain [output unit / input unit]
  double ki = 0.0;  // integral gain K_i = K_p / T_i [output unit / (input unit s)]
};

class pi_controller {
 public:
  void configure(pi_gains gains, double sample_time_s, double output_limit) {
    gains_ = gains;
    ts_ = sample_time_s;
    limit_ = output_limit;
  }
  void reset() {
    integral_ = 0.0;
    previous_error_ = 0.0;
  }
  // One sample: u[n] = K_p e[n] + I[n], I[n] = I[n-1] + K_i T_s (e[n] + e[n-1]) / 2.
  double step(double error) {
    const double candidate = integral_ + gains_.ki * ts_ * 0.5 * (error + previous_error_);
    previous_error_ = error;
    const double unclamped = gains_.kp * error + candidate;
    const bool pushing_out = (unclamped > limit_ && error > 0.0) || (unclamped < -limit_ && error < 0.0);
    if (!pushing_out) integral_ = std::clamp(candidate, -limit_, limit_);
    return std::clamp(gains_.kp * error + integral_, -limit_, limit_);
  }
  double integral() const { return integral_; }

 private:
  pi_gains gains_{};
  double ts_ = 1.0;
  double limit_ = 1e300;
  double integral_ = 0.0;
  double previous_error_ = 0.0;
};

}  // namespace relayrig::firmware
