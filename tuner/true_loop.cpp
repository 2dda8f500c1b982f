#include "tuner/true_loop.hpp"

#include "tuner/discrete_plant.hpp"

namespace relayrig::tuner {

std::complex<double> sampled_plant_loop::response(double omega_rad_s) const {
  return zoh_response(discretize_zoh(plant_, ts_), omega_rad_s);
}

design_score sampled_plant_loop::score(const pi_gains& gains, double horizon_s, bool step, bool curves) const {
  evaluation_options o;
  o.sample_time_s = ts_;
  o.horizon_s = horizon_s;
  o.step_response = step;
  o.curves = curves;
  return {evaluate_pi_loop(plant_, gains.kp, gains.ki, o), std::nullopt};
}

design_score sampled_speed_loop::score(const pi_gains& gains, double horizon_s, bool /*step*/, bool curves) const {
  // The lifted speed loop's step costs little beside its eigenvalues: always computed.
  auto e = model_.evaluate_pi(gains.kp, gains.ki, horizon_s, curves);
  return {std::move(e.loop), e.peak_current_per_unit_step};
}

}  // namespace relayrig::tuner
