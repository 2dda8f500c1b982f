#include "rig/step_metrics.hpp"

#include <cmath>

#include "tuner/closed_loop.hpp"

namespace relayrig::rig {

nlohmann::json step_metrics::to_json() const {
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); };
  return {{"overshoot_pct", opt(overshoot_pct)}, {"rise_time_s", opt(rise_time_s)},
          {"settling_time_s", opt(settling_time_s)}, {"final_error", final_error},
          {"iae", iae}, {"ise", ise}};
}

step_metrics measure_step(const std::vector<double>& y, double amplitude, double ts) {
  step_metrics m;
  if (y.empty() || amplitude == 0.0 || !(ts > 0.0)) return m;
  // The tuner's definitions on the normalised response y / r, so that a
  // measured step and a predicted one are read the same way.
  tuner::time_response r;
  r.t_s.reserve(y.size());
  r.y.reserve(y.size());
  for (std::size_t i = 0; i < y.size(); ++i) {
    r.t_s.push_back(static_cast<double>(i) * ts);
    r.y.push_back(y[i] / amplitude);
  }
  const tuner::step_figures f = tuner::measure_unit_step(r, r.t_s.back());
  m.overshoot_pct = f.overshoot_pct;
  m.rise_time_s = f.rise_time_s;
  m.settling_time_s = f.settling_time_s;
  m.iae = f.iae * std::abs(amplitude);  // back to the loop's unit
  m.ise = f.ise * amplitude * amplitude;
  m.final_error = amplitude - y.back();
  return m;
}

}  // namespace relayrig::rig
