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

/// Injected faults on one reading (scenario_fault_t's sensor kinds), applied
/// to the transducer's output before the ADC, as a failing transducer would:
/// x -> gain x + offset + N(0, noise_rms^2), or the stuck value. Several faults
/// on one reading compose: gains multiply, offsets add, noise adds in power,
/// stuck wins.
struct reading_fault {
  double gain = 1.0;
  double offset = 0.0;     // [A], [rad], [V]
  double noise_rms = 0.0;  // [A rms], [rad rms], [V rms]
  bool stuck = false;
  double stuck_value = 0.0;
  bool active() const { return stuck || gain != 1.0 || offset != 0.0 || noise_rms > 0.0; }
  double apply(double x, noise_rng& rng) const {
    if (stuck) return stuck_value;
    x = gain * x + offset;
    if (noise_rms > 0.0) x += noise_rms * rng.gaussian();
    return x;
  }
};

struct sensor_faults {
  std::array<reading_fault, 3> current{};  // phases a, b, c
  reading_fault angle{};                    // electrical rotor angle
  reading_fault dc_link{};
};

/// Mid-tread quantiser of a bipolar ADC spanning [-full_scale, full_scale):
/// LSB = 2 full_scale / 2^bits, codes saturate at the ends of the range.
double adc_quantise(double x, double full_scale, int bits);

class drive_sensors {
 public:
  drive_sensors(const sensor_params& p, std::uint64_t seed) : p_(p) { reseed(seed); }
  /// The preset's noise and the injected faults' noise are separate streams of
  /// one seed, so that injecting a fault leaves the preset's noise as it was.
  void reseed(std::uint64_t seed) {
    rng_.reseed(seed);
    fault_rng_.reseed(seed ^ 0x5EED'FA17'0000'0001ULL);
  }
  void set_faults(const sensor_faults& f) { faults_ = f; }
  phase_sample sample(const drive_plant& plant);

 private:
  sensor_params p_;
  noise_rng rng_;
  noise_rng fault_rng_;
  sensor_faults faults_{};
};

}  // namespace relayrig::plantsim
