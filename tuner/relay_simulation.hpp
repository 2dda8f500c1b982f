#pragma once
// The sampled relay experiment of seed 1 (Fig. 5) as the rig runs it, and as the
// CLI contract's relay-sim specifies it, built from the firmware's own elements
// (control/, docs/control.md):
//   plant   ZOH-discretised k/(s+p) e^{-Hs} (dead time exact, fractional part by
//           the modified z-transform; control/zoh_plant.hpp), H < (kMaxDelaySamples + 1) T_s;
//   e[n]  = -y[n - M]                        (reference 0, loop delay tau = M T_s, M <= kMaxDelaySamples)
//   ef[n] = Tustin discretisation of 1/(T_f s + 1) applied to e (or ef = e);
//   u[n]  = U sign(ef[n]), held over one sample; starts from rest at +U and keeps
//           its last value while ef = 0, so it switches only on a sign change; no
//           hysteresis (control/relay.hpp, the firmware's relay_test).
#include <complex>
#include <cstddef>
#include <string>
#include <vector>

#include "control/relay.hpp"
#include "tuner/discrete_plant.hpp"
#include "tuner/plant.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::tuner {

enum class loop_filter { tustin, none };

struct relay_experiment_config {
  double sample_time_s = 80e-6;  // [s] T_s
  double relay_amplitude = 1.0;  // U [plant input unit], > 0
  int loop_delay_samples = 0;    // M >= 0: tau = M T_s
  double filter_tc_s = 0.0;      // [s] T_f >= 0 (ignored with loop_filter::none)
  loop_filter filter = loop_filter::tustin;
  double loop_delay_s() const { return loop_delay_samples * sample_time_s; }
  // T_f as the describing function should see it: 0 without a filter.
  double effective_filter_tc_s() const { return filter == loop_filter::none ? 0.0 : filter_tc_s; }
};

// When the simulated oscillation counts as settled (the CLI contract's rule).
struct relay_settle_rule {
  int identical_periods = 3;          // consecutive periods of the same length in samples
  double amplitude_rel_tol = 1e-9;    // relative change of the relay-input peak between the last two periods
  std::size_t max_samples = 1000000;  // give up after this many samples
  int fourier_periods = 1;            // whole settled periods the Fourier estimate spans
};

// One sample of the loop.
struct relay_sample {
  double relay_output = 0.0;  // u[n]
  double relay_input = 0.0;   // ef[n]
  double plant_output = 0.0;  // y[n]
};

// The discrete loop. Construction validates (std::invalid_argument naming the
// field); step() is real-time safe (no allocation, no locks) and returns sample
// n, then advances the plant.
class relay_loop {
 public:
  relay_loop(const first_order_plant& plant, const relay_experiment_config& config);
  relay_sample step();
  std::size_t samples() const { return n_; }

 private:
  control::zoh_first_order plant_;
  control::relay_test relay_;
  std::size_t n_ = 0;
};

struct relay_simulation_result {
  bool settled = false;
  std::string failure_reason;  // when not settled: the quantity and what was expected
  int half_period_samples = 0;  // time at +U in the last period
  int period_samples = 0;
  double omega_rad_s = 0.0;     // 2 pi / (period T_s)
  double amplitude = 0.0;       // sample peak |ef| over the last period
  std::complex<double> fourier_response{0.0, 0.0};  // first-harmonic estimate y/u over the last period(s)
  std::size_t samples_run = 0;
};

// Runs the loop from rest until settled (rule) and estimates the plant's response.
relay_simulation_result simulate_relay_experiment(const first_order_plant& plant, const relay_experiment_config& config,
                                                  const relay_settle_rule& rule = {});

// The first `samples` samples of the loop, as a recording (for analysis and tests).
relay_record record_relay_experiment(const first_order_plant& plant, const relay_experiment_config& config,
                                     std::size_t samples);

}  // namespace relayrig::tuner
