#pragma once
// The relay experiment of seed 1 Fig. 5, sample by sample, as the DSP runs it
// and as the tuner simulates it (one implementation for both, so that a run
// through the rig and `tuner relay-sim` of the same plant agree sample for sample):
//   e[n]  = r - y[n], delayed by M whole samples (tau = M T_s, eq. 8's e^{-tau s}; delay_line),
//   ef[n] = the Tustin discretisation of 1/(T_f s + 1) (eq. 18, eq. 20 with the
//           numerator z + 1; tustin_lowpass), or ef = e for T_f = 0,
//   u[n]  = bias + U sign(ef[n]) (relay), held over one sample.
// Real-time safe: fixed-size state, no allocation. start() throws
// std::invalid_argument for settings outside their ranges (configuration time;
// the firmware validates commands before they reach it).
#include <cmath>
#include <stdexcept>

#include "control/delay_line.hpp"
#include "control/lowpass_filter.hpp"

namespace relayrig::control {

// The relay without hysteresis: u = bias + U sign(x). It starts at +U from rest
// and keeps its last output while x = 0, so that it switches only on a sign change.
class relay {
 public:
  void start(double amplitude, double bias) {
    amplitude_ = amplitude;
    bias_ = bias;
    sign_ = 1.0;
  }
  double step(double x) {
    if (x > 0.0) sign_ = 1.0;
    if (x < 0.0) sign_ = -1.0;
    return bias_ + amplitude_ * sign_;
  }

 private:
  double amplitude_ = 1.0, bias_ = 0.0, sign_ = 1.0;
};

struct relay_settings {
  double amplitude = 1.0;    // U > 0 [plant input unit]
  double bias = 0.0;         // added to the relay output (static load compensation)
  int delay_samples = 0;     // M in [0, kMaxDelaySamples]
  double filter_tc_s = 0.0;  // T_f >= 0 [s]; 0 = no filter
};

struct relay_sample {
  double output;  // u[n]
  double input;   // ef[n]: the delayed, filtered error the relay switches on
};

class relay_test {
 public:
  void start(const relay_settings& settings, double sample_time_s) {
    if (!(settings.amplitude > 0.0) || !std::isfinite(settings.amplitude))
      throw std::invalid_argument("relay amplitude: expected > 0");
    delay_.set_delay(settings.delay_samples);
    filter_.configure(settings.filter_tc_s, sample_time_s);
    relay_.start(settings.amplitude, settings.bias);
  }
  relay_sample step(double error) {
    const double filtered = filter_.step(delay_.step(error));
    return {relay_.step(filtered), filtered};
  }

 private:
  delay_line delay_;
  tustin_lowpass filter_;
  relay relay_;
};

}  // namespace relayrig::control
