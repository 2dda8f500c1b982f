#include "control/zoh_plant.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace relayrig::control {
namespace {

std::string shown(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

// Within this many samples of a whole number, a dead time is that whole number.
constexpr double kWholeSampleTolerance = 1e-9;

}  // namespace

zoh_plant discretize_zoh(const first_order_plant& plant, double ts) {
  if (!(ts > 0.0) || !std::isfinite(ts)) throw std::invalid_argument("sample_time_s: expected > 0, got " + shown(ts));
  if (!std::isfinite(plant.k)) throw std::invalid_argument("k: expected a finite gain, got " + shown(plant.k));
  if (!std::isfinite(plant.p)) throw std::invalid_argument("p: expected a finite pole, got " + shown(plant.p));
  if (!(plant.dead_time_s >= 0.0) || !std::isfinite(plant.dead_time_s))
    throw std::invalid_argument("dead_time_s: expected >= 0, got " + shown(plant.dead_time_s));
  zoh_plant out;
  out.sample_time_s = ts;
  const double in_samples = plant.dead_time_s / ts;
  const double whole = std::floor(in_samples + kWholeSampleTolerance);
  if (!(whole <= 1e9))
    throw std::invalid_argument("dead_time_s: expected at most 1e9 samples, got " + shown(in_samples));
  out.delay_samples = static_cast<int>(whole);
  const double theta = in_samples - whole;
  out.delay_fraction = theta < kWholeSampleTolerance ? 0.0 : theta;
  out.a = std::exp(-plant.p * ts);
  // The input held since the start of the sample reaches the output for the last
  // (1 - theta) T_s of it; the previous one for the first theta T_s.
  const double late = decay_integral(plant.p, (1.0 - out.delay_fraction) * ts);
  out.b_current = plant.k * late;
  out.b_previous = plant.k * (decay_integral(plant.p, ts) - late);
  return out;
}

std::complex<double> zoh_response(const zoh_plant& plant, double omega) {
  const std::complex<double> z = std::polar(1.0, omega * plant.sample_time_s);
  const std::complex<double> z_inv_d = std::polar(1.0, -omega * plant.sample_time_s * plant.delay_samples);
  return (plant.b_current + plant.b_previous / z) * z_inv_d / (z - plant.a);
}

}  // namespace relayrig::control
