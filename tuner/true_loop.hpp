#pragma once
// The tuned loop as it truly is: ground truth, used to score designs and never
// to tune. "Achieved" has one meaning everywhere (a campaign on a simulated
// plant, on the bus, in the tuner's CLI): the figures of the exact sampled loop
// that the firmware's Tustin PI closes on this loop.
//   sampled_plant_loop  a first-order plant with dead time, ZOH-discretised
//                       exactly at the loop's T_s (seed 1 eq. 3; a machine's
//                       current loop at standstill, 1/(L s + R) with the
//                       converter's delay);
//   sampled_speed_loop  the speed loop as the firmware runs it (the closed
//                       current loop, the shaft, the resolver-difference
//                       estimate, the speed period: tuner/speed_loop_model.hpp).
#include <complex>
#include <optional>

#include "tuner/closed_loop.hpp"
#include "tuner/plant.hpp"
#include "tuner/speed_loop_model.hpp"

namespace relayrig::tuner {

// A design scored on the true loop.
struct design_score {
  loop_evaluation loop;  // margins of C(z) P(z), -3 dB bandwidth, stability; the unit step when asked
  // Speed loop: max |i_q* - i_q0| of the unit reference step [A per rad/s].
  std::optional<double> peak_input_per_unit_step;
  std::optional<double> achieved_phase_margin_deg() const { return loop.margins.phase_margin_deg; }
  std::optional<double> achieved_bandwidth_rad_s() const { return loop.bandwidth_rad_s; }
};

class true_loop {
 public:
  virtual ~true_loop() = default;
  virtual double sample_time_s() const = 0;
  // The loop's sampled response P(e^{j omega T_s}) (the relay's Nyquist point, truly).
  virtual std::complex<double> response(double omega_rad_s) const = 0;
  // The firmware's Tustin PI on this loop. `step`: also the unit reference step
  // over horizon_s (predicted overshoot, rise and settling time); `curves`: the
  // frequency and time series for plots.
  virtual design_score score(const pi_gains& gains, double horizon_s, bool step, bool curves) const = 0;
};

class sampled_plant_loop final : public true_loop {
 public:
  sampled_plant_loop(const first_order_plant& plant, double sample_time_s) : plant_(plant), ts_(sample_time_s) {}
  double sample_time_s() const override { return ts_; }
  std::complex<double> response(double omega_rad_s) const override;
  design_score score(const pi_gains& gains, double horizon_s, bool step, bool curves) const override;
  const first_order_plant& plant() const { return plant_; }

 private:
  first_order_plant plant_;
  double ts_;
};

class sampled_speed_loop final : public true_loop {
 public:
  explicit sampled_speed_loop(speed_loop_model model) : model_(std::move(model)) {}
  double sample_time_s() const override { return model_.sample_time_s(); }
  std::complex<double> response(double omega_rad_s) const override { return model_.response(omega_rad_s); }
  design_score score(const pi_gains& gains, double horizon_s, bool step, bool curves) const override;
  const speed_loop_model& model() const { return model_; }

 private:
  speed_loop_model model_;
};

}  // namespace relayrig::tuner
