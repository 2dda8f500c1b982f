#include "tuner/campaign.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <stdexcept>

namespace relayrig::tuner {
relay_identification identify_by_relay(const first_order_plant& plant, const relay_experiment_config& config,
                                       const relay_settle_rule& rule) {
  relay_identification id;
  id.config = config;
  id.experiment = simulate_relay_experiment(plant, config, rule);
  if (!id.experiment.settled) return id;
  const double w = id.experiment.omega_rad_s;
  id.describing_function = describing_function_point(w, id.experiment.amplitude, config.relay_amplitude,
                                                     config.loop_delay_s(), config.effective_filter_tc_s());
  id.fourier = to_nyquist_point(w, id.experiment.fourier_response);
  id.truth = to_nyquist_point(w, sampled_plant_loop(plant, config.sample_time_s).response(w));
  return id;
}

relay_identification simulated_relay_runner::identify(int loop_delay_samples) const {
  relay_experiment_config cfg = base_;
  cfg.loop_delay_samples = loop_delay_samples;
  return identify_by_relay(plant_, cfg, rule_);
}

relay_design_row design_and_verify(const relay_identification& id, nyquist_estimator estimator,
                                   double phase_margin_deg, const first_order_plant& plant) {
  const sampled_plant_loop truth(plant, id.config.sample_time_s);
  return design_on_point(id.point(estimator), phase_margin_deg, &truth, false, false);
}

std::optional<model_fit_result> fit_campaign_model(const std::vector<nyquist_point>& points) {
  bool distinct = false;
  for (const auto& p : points) distinct |= p.omega_rad_s != points.front().omega_rad_s;
  if (points.size() < 2 || !distinct) return std::nullopt;
  return fit_first_order_model(points);
}

campaign_table run_campaign(const first_order_plant& plant, const relay_experiment_config& base,
                            const std::vector<int>& delays, const std::vector<double>& pms,
                            nyquist_estimator estimator, const relay_settle_rule& rule) {
  simulated_relay_runner runner(plant, base, rule);
  return run_relay_campaign(runner, {delays, pms, estimator, false, false});
}

namespace {

// "1234 rad/s (196.4 Hz)": a bandwidth in both units, the tuner's and the request's.
std::string bandwidth_text(double rad_s) {
  char text[64];
  std::snprintf(text, sizeof text, "%.6g rad/s (%.4g Hz)", rad_s, rad_s / (2.0 * std::numbers::pi));
  return text;
}

}  // namespace

bool bandwidth_non_increasing(const std::vector<delay_probe>& probes) {
  std::map<int, std::optional<double>> by_delay;
  for (const auto& p : probes) by_delay[p.loop_delay_samples] = p.bandwidth_rad_s;
  std::optional<double> previous;
  for (const auto& [delay, bw] : by_delay) {
    if (bw && previous && *bw > *previous) return false;
    if (bw) previous = bw;
  }
  return true;
}

delay_search_outcome bisect_delay_for_bandwidth(const std::function<delay_probe(int)>& probe, double target,
                                                int m_min, int m_max) {
  if (m_min < 0 || m_max < m_min) throw std::invalid_argument("delay range: expected 0 <= m_min <= m_max");
  delay_search_outcome out;
  std::map<int, delay_probe> probed;
  auto bandwidth_at = [&](int m) -> const delay_probe& {
    if (!probed.count(m)) {
      delay_probe p = probe(m);
      p.loop_delay_samples = m;
      out.probes.push_back(p);
      probed.emplace(m, std::move(p));
    }
    return probed.at(m);
  };
  auto meets = [&](const delay_probe& p) { return p.bandwidth_rad_s && *p.bandwidth_rad_s >= target; };
  auto finish = [&](int m) {
    out.monotone = bandwidth_non_increasing(out.probes);
    out.found = true;
    out.loop_delay_samples = m;
    return out;
  };
  const delay_probe& shortest = bandwidth_at(m_min);
  if (!shortest.bandwidth_rad_s) {
    out.failure_reason = "delay " + std::to_string(m_min) + " samples: " + shortest.why_none;
    return out;
  }
  if (!meets(shortest)) {
    out.failure_reason = "bandwidth: the shortest delay (" + std::to_string(m_min) + " samples) already gives " +
                         bandwidth_text(*shortest.bandwidth_rad_s) + " < the target " + bandwidth_text(target);
    out.monotone = bandwidth_non_increasing(out.probes);
    return out;
  }
  if (meets(bandwidth_at(m_max))) return finish(m_max);
  // Invariant: lo meets the target; hi misses it (below the target, or no design).
  int lo = m_min, hi = m_max;
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    if (meets(bandwidth_at(mid)))
      lo = mid;
    else
      hi = mid;
  }
  return finish(lo);
}

target_search_result search_delay_for_bandwidth(const first_order_plant& plant, const relay_experiment_config& base,
                                                double pm, nyquist_estimator estimator, double target, int m_min,
                                                int m_max, const relay_settle_rule& rule) {
  const simulated_relay_runner runner(plant, base, rule);
  std::map<int, std::pair<relay_identification, relay_design_row>> runs;
  auto probe = [&](int m) {
    auto id = runner.identify(m);
    relay_design_row row;
    if (id.experiment.settled) row = design_and_verify(id, estimator, pm, plant);
    delay_probe p{m, row.achieved_bandwidth_rad_s, {}};
    if (!p.bandwidth_rad_s) p.why_none = "no verified design (experiment not settled or margin unreachable)";
    runs.emplace(m, std::make_pair(std::move(id), std::move(row)));
    return p;
  };
  target_search_result out;
  static_cast<delay_search_outcome&>(out) = bisect_delay_for_bandwidth(probe, target, m_min, m_max);
  if (out.found) {
    out.identification = runs.at(out.loop_delay_samples).first;
    out.design = runs.at(out.loop_delay_samples).second;
  }
  return out;
}

}  // namespace relayrig::tuner
