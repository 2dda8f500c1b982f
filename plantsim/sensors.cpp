#include "plantsim/sensors.hpp"

#include <cmath>
#include <numbers>

#include "plantsim/plant.hpp"

namespace relayrig::plantsim {

double adc_quantise(double x, double full_scale, int bits) {
  const double codes = std::ldexp(1.0, bits);
  const double lsb = 2.0 * full_scale / codes;
  double code = std::nearbyint(x / lsb);
  const double lo = -codes / 2, hi = codes / 2 - 1;
  if (code < lo) code = lo;
  if (code > hi) code = hi;
  return code * lsb;
}

phase_sample drive_sensors::sample(const drive_plant& plant) {
  phase_sample s;
  const auto i = plant.phase_currents_a();
  for (int k = 0; k < 3; ++k) {
    double v = (1.0 + p_.current_gain_error[k]) * i[k] + p_.current_offset_a[k];
    if (p_.current_noise_a > 0) v += p_.current_noise_a * rng_.gaussian();
    v = faults_.current[static_cast<std::size_t>(k)].apply(v, fault_rng_);
    s.phase_current_a[k] = adc_quantise(v, p_.current_full_scale_a, p_.adc_bits);
  }
  constexpr double k2pi = 2.0 * std::numbers::pi;
  double th = plant.electrical_angle_rad() + p_.resolver_offset_rad;
  if (p_.resolver_noise_rad > 0) th += p_.resolver_noise_rad * rng_.gaussian();
  th = faults_.angle.apply(th, fault_rng_);
  const double lsb = k2pi / std::ldexp(1.0, p_.resolver_bits);
  th = std::floor(th / lsb) * lsb;  // a resolver-to-digital converter truncates to its code
  th = std::fmod(th, k2pi);
  if (th < 0) th += k2pi;
  s.rotor_angle_rad = th;
  double v = plant.dc_link_v();
  if (p_.dc_link_noise_v > 0) v += p_.dc_link_noise_v * rng_.gaussian();
  v = faults_.dc_link.apply(v, fault_rng_);
  s.dc_link_v = v;
  return s;
}

}  // namespace relayrig::plantsim
