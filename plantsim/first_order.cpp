#include "plantsim/first_order.hpp"

#include <cmath>

namespace relayrig::plantsim {

first_order_plant::first_order_plant(const plant_config& c) : ts_(c.sample_time_s) {
  const double k = c.first_order.k, p = c.first_order.p;
  const double periods = c.first_order.dead_time_s / ts_;
  d_ = static_cast<int>(std::floor(periods + 1e-9));
  f_ = periods - d_;
  if (f_ < 1e-9) f_ = 0.0;
  if (d_ > kMaxDelaySteps - 2) throw preset_error(c.name + ": dead_time_s: expected at most 1000 sample periods");
  a_ = std::exp(-p * ts_);
  const double a_frac = std::exp(-p * (1.0 - f_) * ts_);
  b_now_ = (k / p) * -std::expm1(-p * (1.0 - f_) * ts_);  // (k/p)(1 - e^{-p (1-f) T})
  b_prev_ = (k / p) * (a_frac - a_);
  reset();
}

void first_order_plant::reset() {
  // The step counter goes on (docs/lcm-contract.md, lockstep rule 5).
  y_ = 0;
  u_hist_.fill(0.0);
  head_ = 0;
}

double first_order_plant::input_delayed(int by) const {
  const int n = static_cast<int>(u_hist_.size());
  return u_hist_[static_cast<std::size_t>(((head_ - by) % n + n) % n)];
}

void first_order_plant::step(double u) {
  head_ = (head_ + 1) % static_cast<int>(u_hist_.size());
  u_hist_[static_cast<std::size_t>(head_)] = u;
  y_ = a_ * y_ + b_now_ * input_delayed(d_) + b_prev_ * input_delayed(d_ + 1);
  ++step_;
}

}  // namespace relayrig::plantsim
