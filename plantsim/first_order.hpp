// Generic single-channel plant G(s) = k e^{-h s} / (s + p) (seed 1's simulation
// study: 500/(s + 250) at T_s = 80 us), discretised exactly for an input held
// over each period (zero-order hold): no converter delay, no noise, and an
// exact reset to rest.
//
// With h = (d + f) T_s (d whole periods, 0 <= f < 1) and a = e^{-p T_s}:
//   y[k+1] = a y[k] + (k/p) [ (e^{-p (1-f) T_s} - a) u[k-d-1] + (1 - e^{-p (1-f) T_s}) u[k-d] ],
// the modified z-transform of the delayed first-order lag.
//
// Real-time safe: step() allocates nothing.
#pragma once

#include <array>
#include <cstdint>

#include "plantsim/params.hpp"

namespace relayrig::plantsim {

class first_order_plant {
 public:
  static constexpr int kMaxDelaySteps = 1002;

  explicit first_order_plant(const plant_config& c);

  /// Rest: y = 0, every delayed input 0; the step counter and plant time go on
  /// (lockstep rule 5: step indices never repeat within a plant process).
  void reset();
  /// Advances one period with u held.
  void step(double u);

  double output() const { return y_; }
  std::int64_t step_index() const { return step_; }
  double time_s() const { return static_cast<double>(step_) * ts_; }
  int delay_whole_steps() const { return d_; }
  double delay_fraction() const { return f_; }

 private:
  double input_delayed(int by) const;  // u[k - by]

  double ts_;
  double a_, b_now_, b_prev_;
  int d_;
  double f_;
  double y_ = 0;
  std::int64_t step_ = 0;
  std::array<double, kMaxDelaySteps + 2> u_hist_{};
  int head_ = 0;  // index of u[k] (the newest input)
};

}  // namespace relayrig::plantsim
