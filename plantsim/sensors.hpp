// Sensors as the drive's DSP sees them, sampled once per PWM period at the
// start of the period: phase-current transducers (gain error, offset, Gaussian
// noise) into a bipolar ADC with `adc_bits` (mid-tread), a resolver angle with
// `resolver_bits` per electrical revolution and noise, and the DC-link voltage.
// Noise comes from the project's own generator (rng.hpp) so that a run is
// reproduced bit for bit from (run seed, experiment index).
//
// Real-time safe: sample() allocates nothing.
#pragma once

#include <array>
#include <cstdint>

#include "plantsim/params.hpp"
#include "plantsim/rng.hpp"

namespace relayrig::plantsim {

class drive_plant;

struct phase_sample {
  std::array<double, 3> phase_current_a{};  // [A] as the ADC reports them
  double rotor_angle_rad = 0;               // [rad] electrical, [0, 2 pi)
  double dc_link_v = 0;                     // [V]
};

/// Mid-tread quantiser of a bipolar ADC spanning [-full_scale, full_scale):
/// LSB = 2 full_scale / 2^bits, codes saturate at the ends of the range.
double adc_quantise(double x, double full_scale, int bits);

class drive_sensors {
 public:
  drive_sensors(const sensor_params& p, std::uint64_t seed) : p_(p), rng_(seed) {}
  void reseed(std::uint64_t seed) { rng_.reseed(seed); }
  phase_sample sample(const drive_plant& plant);

 private:
  sensor_params p_;
  noise_rng rng_;
};

}  // namespace relayrig::plantsim
