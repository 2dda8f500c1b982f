#include "tuner/baselines.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace relayrig::tuner {

pi_gains ziegler_nichols_pi(const nyquist_point& point) {
  if (!(point.magnitude > 0.0) || !(point.omega_rad_s > 0.0))
    throw std::invalid_argument("critical_point: expected omega > 0 and magnitude > 0");
  const double ku = 1.0 / point.magnitude;
  const double tu_s = 2.0 * std::numbers::pi / point.omega_rad_s;
  return pi_gains::from_kp_ti(0.45 * ku, tu_s / 1.2);
}

pi_gains simc_pi(const first_order_plant& model, double tau_c_s) {
  const double theta = model.dead_time_s;
  const double tau_c = tau_c_s < 0.0 ? theta : tau_c_s;
  if (!(tau_c + theta > 0.0)) throw std::invalid_argument("tau_c_s: expected tau_c + dead time > 0");
  if (!(model.k != 0.0) || !(model.p >= 0.0)) throw std::invalid_argument("model: expected k != 0 and p >= 0");
  const double integrator_ti = 4.0 * (tau_c + theta);
  return pi_gains::from_kp_ti(1.0 / (model.k * (tau_c + theta)),
                              model.p > 0.0 ? std::min(1.0 / model.p, integrator_ti) : integrator_ti);
}

}  // namespace relayrig::tuner
