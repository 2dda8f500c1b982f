#pragma once
// Figures of a measured step response (the rig's validation of a design), by
// the same definitions as the tuner's predictions (tuner::measure_unit_step):
// overshoot (max y / r - 1) 100 %, 10-90 % rise time and 2 % settling time (last
// exit from the band, from the step) interpolated between samples, IAE and ISE
// of r - y over the record in the loop's unit.
#include <nlohmann/json.hpp>

#include <optional>
#include <vector>

namespace relayrig::rig {

struct step_metrics {
  std::optional<double> overshoot_pct;
  std::optional<double> rise_time_s;
  std::optional<double> settling_time_s;  // empty if still outside the band at the end
  double final_error = 0.0;               // r - y at the last sample
  double iae = 0.0;                       // [unit s]
  double ise = 0.0;                       // [unit^2 s]
  nlohmann::json to_json() const;
};

// y[n] sampled at t = n T_s after a reference step of `amplitude` at n = 0.
step_metrics measure_step(const std::vector<double>& y, double amplitude, double sample_time_s);

}  // namespace relayrig::rig
