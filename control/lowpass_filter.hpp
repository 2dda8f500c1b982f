#pragma once
// The relay loop's low-pass filter f(s) = 1/(T_f s + 1) (seed 1 eq. 18),
// discretised by Tustin, s = (2/T_s)(z - 1)/(z + 1):
//   f(z) = b (z + 1)/(z - a),  b = T_s/(2 T_f + T_s),  a = (2 T_f - T_s)/(2 T_f + T_s)
//   y[n] = a y[n-1] + b (x[n] + x[n-1])
// This is seed 1 eq. 20 with the numerator (z + 1): the printed (z - 1) has a
// zero at DC, a high-pass filter. With T_f = T_s/0.3 (eq. 19 with lg 0.5 ~ -0.3)
// b = 0.1304 and a = 0.7391, eq. 20's numbers. Unity gain at DC (z = 1: 2b/(1 - a) = 1).
// T_f = 0 means no filter: y = x.
// Real-time safe: two numbers of state, no allocation.
#include <cmath>
#include <stdexcept>

namespace relayrig::control {

class tustin_lowpass {
 public:
  // Requires T_f >= 0 and T_s > 0 (throws std::invalid_argument naming the field).
  void configure(double filter_tc_s, double sample_time_s) {
    if (!(sample_time_s > 0.0) || !std::isfinite(sample_time_s))
      throw std::invalid_argument("sample_time_s: expected > 0");
    if (!(filter_tc_s >= 0.0) || !std::isfinite(filter_tc_s)) throw std::invalid_argument("filter_tc_s: expected >= 0");
    enabled_ = filter_tc_s > 0.0;
    const double d = 2.0 * filter_tc_s + sample_time_s;
    gain_ = enabled_ ? sample_time_s / d : 1.0;
    pole_ = enabled_ ? (2.0 * filter_tc_s - sample_time_s) / d : 0.0;
    reset();
  }
  void reset() {
    output_ = 0.0;
    previous_input_ = 0.0;
  }
  double step(double x) {
    if (!enabled_) return output_ = x;
    output_ = pole_ * output_ + gain_ * (x + previous_input_);
    previous_input_ = x;
    return output_;
  }
  double gain() const { return gain_; }  // b
  double pole() const { return pole_; }  // a
  bool enabled() const { return enabled_; }

 private:
  bool enabled_ = false;
  double gain_ = 1.0, pole_ = 0.0;
  double output_ = 0.0, previous_input_ = 0.0;
};

}  // namespace relayrig::control
