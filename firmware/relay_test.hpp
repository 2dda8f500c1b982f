#pragma once
// The relay experiment of seed 1 Fig. 5 as the DSP runs it, sample by sample:
//   e[n] = r - y[n], delayed by M whole samples (tau = M T_s, eq. 8's e^{-tau s}),
//   filtered by the Tustin discretisation of 1/(T_f s + 1) (eq. 18; eq. 20 with the
//   numerator (z + 1), not the printed (z - 1) which would be a high-pass filter),
//   u[n] = bias + U sign(ef[n]), starting at +U from rest and keeping its last
//   output while ef[n] = 0, so that it switches only on a sign change.
// Identical, by construction, to `tuner relay-sim`, so that a run through the
// rig and the tuner's simulation of the same plant agree sample for sample.
// Real-time safe: fixed-size delay line, no allocation.
#include <array>
#include <cstdint>

namespace relayrig::firmware {

inline constexpr int kMaxRelayDelaySamples = 1024;

struct relay_settings {
  double amplitude = 1.0;    // U > 0, plant-input unit
  double bias = 0.0;         // added to the relay output (static load compensation)
  int delay_samples = 0;     // M in [0, kMaxRelayDelaySamples]
  double filter_tc_s = 0.0;  // T_f >= 0 [s]; 0 = no filter
};

struct relay_sample {
  double output;  // u[n]
  double input;   // ef[n]: the delayed, filtered error the relay switches on
};

class relay_test {
 public:
  void start(const relay_settings& settings, double sample_time_s) {
    s_ = settings;
    if (s_.filter_tc_s > 0.0) {
      // Tustin: s = (2/T_s)(z - 1)/(z + 1) in 1/(T_f s + 1).
      const double d = 2.0 * s_.filter_tc_s + sample_time_s;
      b_ = sample_time_s / d;
      a_ = (2.0 * s_.filter_tc_s - sample_time_s) / d;
    } else {
      b_ = 0.0;
      a_ = 0.0;
    }
    delay_.fill(0.0);
    head_ = 0;
    filtered_ = 0.0;
    previous_in_ = 0.0;
    sign_ = 1.0;
  }

  relay_sample step(double error) {
    // Delay line of M samples: the value written M steps ago.
    delay_[static_cast<std::size_t>(head_)] = error;
    int tail = head_ - s_.delay_samples;
    if (tail < 0) tail += kBuffer;
    const double delayed = delay_[static_cast<std::size_t>(tail)];
    head_ = (head_ + 1) % kBuffer;
    if (s_.filter_tc_s > 0.0) {
      filtered_ = a_ * filtered_ + b_ * (delayed + previous_in_);
      previous_in_ = delayed;
    } else {
      filtered_ = delayed;
    }
    if (filtered_ > 0.0) sign_ = 1.0;
    if (filtered_ < 0.0) sign_ = -1.0;
    return {s_.bias + s_.amplitude * sign_, filtered_};
  }

 private:
  static constexpr int kBuffer = kMaxRelayDelaySamples + 1;
  relay_settings s_{};
  std::array<double, kBuffer> delay_{};
  int head_ = 0;
  double a_ = 0.0, b_ = 0.0;
  double filtered_ = 0.0, previous_in_ = 0.0;
  double sign_ = 1.0;
};

}  // namespace relayrig::firmware
