#include "tuner/discrete_plant.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace relayrig::tuner {
namespace {
// Integral of e^{-p s} over [0, x]: (1 - e^{-p x}) / p, and x for an integrator.
// expm1 keeps full precision when p x is small (speed loops, p T_s ~ 1e-4).
double decay_integral(double p, double x) { return p > 0.0 ? -std::expm1(-p * x) / p : x; }
}  // namespace

zoh_plant discretize_zoh(const first_order_plant& plant, double ts) {
  if (!(ts > 0.0) || !std::isfinite(ts)) throw std::invalid_argument("sample_time_s: expected > 0");
  if (!(plant.p >= 0.0) || !std::isfinite(plant.p)) throw std::invalid_argument("p: expected >= 0");
  if (!(plant.dead_time_s >= 0.0) || !std::isfinite(plant.dead_time_s))
    throw std::invalid_argument("dead_time_s: expected >= 0");
  zoh_plant out;
  out.sample_time_s = ts;
  const double in_samples = plant.dead_time_s / ts;
  // Round a dead time that is a whole number of samples up to rounding noise
  // (e.g. 3 * 80e-6 / 80e-6 = 2.9999999999999996) onto that whole number.
  double whole = std::floor(in_samples);
  if (in_samples - whole > 1.0 - 1e-9) whole += 1.0;
  out.delay_samples = static_cast<int>(whole);
  const double theta = std::max(0.0, in_samples - whole);  // fractional part of H / T_s
  out.a = std::exp(-plant.p * ts);
  // The input held since the start of the sample reaches the output for the last
  // (1 - theta) T_s of it; the previous one for the first theta T_s.
  const double late = decay_integral(plant.p, (1.0 - theta) * ts);
  out.b_current = plant.k * late;
  out.b_previous = plant.k * (decay_integral(plant.p, ts) - late);
  return out;
}

std::complex<double> zoh_response(const zoh_plant& plant, double omega) {
  const std::complex<double> z = std::polar(1.0, omega * plant.sample_time_s);
  const std::complex<double> z_inv_d = std::polar(1.0, -omega * plant.sample_time_s * plant.delay_samples);
  return (plant.b_current + plant.b_previous / z) * z_inv_d / (z - plant.a);
}

}  // namespace relayrig::tuner
