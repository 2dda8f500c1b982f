#include "rig/step_metrics.hpp"

#include <algorithm>
#include <cmath>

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
  // Work on the normalised response x = y / r so that negative steps read the same.
  std::vector<double> x(y.size());
  for (std::size_t i = 0; i < y.size(); ++i) x[i] = y[i] / amplitude;
  const double peak = *std::max_element(x.begin(), x.end());
  m.overshoot_pct = std::max(0.0, (peak - 1.0) * 100.0);
  auto crossing = [&](double level) -> std::optional<double> {
    for (std::size_t i = 1; i < x.size(); ++i)
      if (x[i - 1] < level && x[i] >= level) return (static_cast<double>(i - 1) + (level - x[i - 1]) / (x[i] - x[i - 1])) * ts;
    return std::nullopt;
  };
  const auto t10 = crossing(0.1), t90 = crossing(0.9);
  if (t10 && t90) m.rise_time_s = *t90 - *t10;
  std::optional<std::size_t> last_outside;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (std::abs(x[i] - 1.0) > 0.02) last_outside = i;
  if (!last_outside) m.settling_time_s = 0.0;
  else if (*last_outside + 1 < x.size()) m.settling_time_s = static_cast<double>(*last_outside + 1) * ts;
  for (double v : y) {
    const double e = amplitude - v;
    m.iae += std::abs(e) * ts;
    m.ise += e * e * ts;
  }
  m.final_error = amplitude - y.back();
  return m;
}

}  // namespace relayrig::rig
