#pragma once
// Fixed-capacity delay line: x[n] in, x[n - M] out, M whole samples in
// [0, kMaxDelaySamples] (seed 1 eq. 8's e^{-tau s} with tau = M T_s, and the
// whole-sample part of a plant's dead time). Before the start it returns 0:
// the signal was at rest. The capacity is the one limit of every delay in the
// project (the relay test's M, the plants' dead time in samples).
// Real-time safe: a fixed array, no allocation; set_delay() throws on a bad M
// (configuration time only).
#include <array>
#include <stdexcept>
#include <string>

namespace relayrig::control {

inline constexpr int kMaxDelaySamples = 1024;

class delay_line {
 public:
  static constexpr int capacity = kMaxDelaySamples;
  static constexpr bool fits(int delay_samples) { return delay_samples >= 0 && delay_samples <= capacity; }

  explicit delay_line(int delay_samples = 0) { set_delay(delay_samples); }

  // Sets M and resets the line to rest. Throws std::invalid_argument naming the
  // value if M is outside [0, capacity].
  void set_delay(int delay_samples) {
    if (!fits(delay_samples))
      throw std::invalid_argument("delay_samples: expected 0.." + std::to_string(capacity) + ", got " +
                                  std::to_string(delay_samples));
    delay_ = delay_samples;
    reset();
  }
  void reset() {
    buffer_.fill(0.0);
    head_ = 0;
  }
  int delay_samples() const { return delay_; }

  // Writes x[n] and returns x[n - M] (x[n] itself for M = 0).
  double step(double x) {
    buffer_[static_cast<std::size_t>(head_)] = x;
    int tail = head_ - delay_;
    if (tail < 0) tail += kSize;
    head_ = head_ + 1 == kSize ? 0 : head_ + 1;
    return buffer_[static_cast<std::size_t>(tail)];
  }

 private:
  static constexpr int kSize = capacity + 1;
  std::array<double, kSize> buffer_{};
  int head_ = 0;
  int delay_ = 0;
};

}  // namespace relayrig::control
