// Generic single-channel plant G(s) = k e^{-h s} / (s + p) (seed 1's simulation
// study: 500/(s + 250) at T_s = 80 us), discretised exactly for an input held
// over each period (zero-order hold, modified z-transform for the fractional
// dead time; control/zoh_plant.hpp holds the equations and the one rounding rule
// for h in samples): no converter delay, no noise, and an exact reset to rest.
//
// Real-time safe: step() allocates nothing.
#pragma once

#include <cstdint>

#include "control/zoh_plant.hpp"
#include "plantsim/params.hpp"

namespace relayrig::plantsim {

class first_order_plant {
 public:
  // Throws preset_error when the dead time does not fit the delay line
  // (kMaxDelaySamples whole periods plus a fraction).
  explicit first_order_plant(const plant_config& c);

  /// Rest: y = 0, every delayed input 0; the step counter and plant time go on
  /// (lockstep rule 5: step indices never repeat within a plant process).
  void reset();
  /// Advances one period with u held.
  void step(double u);

  double output() const { return plant_.output(); }
  std::int64_t step_index() const { return step_; }
  double time_s() const { return static_cast<double>(step_) * plant_.coefficients().sample_time_s; }
  int delay_whole_steps() const { return plant_.coefficients().delay_samples; }
  double delay_fraction() const { return plant_.coefficients().delay_fraction; }

 private:
  control::zoh_first_order plant_;
  std::int64_t step_ = 0;
};

}  // namespace relayrig::plantsim
