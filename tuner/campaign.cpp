#include "tuner/campaign.hpp"

#include <cmath>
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

target_search_result search_delay_for_bandwidth(const first_order_plant& plant, const relay_experiment_config& base,
                                                double pm, nyquist_estimator estimator, double target, int m_min,
                                                int m_max, const relay_settle_rule& rule) {
  if (m_min < 0 || m_max < m_min) throw std::invalid_argument("delay range: expected 0 <= m_min <= m_max");
  target_search_result out;
  const simulated_relay_runner runner(plant, base, rule);
  std::map<int, std::pair<relay_identification, relay_design_row>> runs;
  auto probe = [&](int m) -> std::optional<double> {
    if (!runs.count(m)) {
      auto id = runner.identify(m);
      relay_design_row row;
      if (id.experiment.settled) row = design_and_verify(id, estimator, pm, plant);
      runs.emplace(m, std::make_pair(std::move(id), row));
      out.probes.push_back({m, runs.at(m).second.achieved_bandwidth_rad_s});
    }
    return runs.at(m).second.achieved_bandwidth_rad_s;
  };
  auto finish = [&](int m) {
    // runs is ordered by delay: the verified bandwidths must not increase.
    std::optional<double> previous;
    for (const auto& [delay, run] : runs) {
      const auto& bw = run.second.achieved_bandwidth_rad_s;
      if (bw && previous && *bw > *previous) out.monotone = false;
      if (bw) previous = bw;
    }
    out.found = true;
    out.loop_delay_samples = m;
    out.identification = runs.at(m).first;
    out.design = runs.at(m).second;
    return out;
  };
  const auto bw_lo = probe(m_min);
  if (!bw_lo) {
    out.failure_reason = "delay " + std::to_string(m_min) +
                         " samples: no verified design (experiment not settled or margin unreachable)";
    return out;
  }
  if (*bw_lo < target) {
    out.failure_reason = "bandwidth: the shortest delay (" + std::to_string(m_min) + " samples) already gives " +
                         std::to_string(*bw_lo) + " rad/s < the target " + std::to_string(target) + " rad/s";
    return out;
  }
  const auto bw_hi = probe(m_max);
  if (bw_hi && *bw_hi >= target) return finish(m_max);
  // Invariant: bw(lo) >= target, and hi fails (below target or no design).
  int lo = m_min, hi = m_max;
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    const auto bw = probe(mid);
    if (bw && *bw >= target)
      lo = mid;
    else
      hi = mid;
  }
  return finish(lo);
}

}  // namespace relayrig::tuner
