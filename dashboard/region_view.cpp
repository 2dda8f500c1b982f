#include "dashboard/region_view.hpp"

#include <stdexcept>

#include "rig/stored_run.hpp"
#include "tuner/stability_region.hpp"

namespace relayrig::dashboard {

using json = nlohmann::json;

json region_view(const json& details) {
  json out{{"run_id", details.at("run").at("id")}, {"model", nullptr}, {"region", nullptr}, {"reason", ""},
           {"designs", json::array()}};
  std::optional<tuner::model_fit_result> fit;
  try {
    fit = rig::stored_run_model(details);
  } catch (const std::invalid_argument& e) {
    out["reason"] = std::string("the stored points: ") + e.what();
  }
  std::optional<tuner::pi_stabilising_region> set;
  if (fit) {
    const auto& m = fit->model;
    out["model"] = {{"k", m.k}, {"p_rad_s", m.p}, {"dead_time_s", m.dead_time_s}};
    set = tuner::pi_stabilising_set(m);
    if (!set)
      out["reason"] = "model: the set is defined for k > 0, p >= 0 and a dead time L > 0, got k = " +
                      std::to_string(m.k) + ", p = " + std::to_string(m.p) + " rad/s, L = " +
                      std::to_string(m.dead_time_s) + " s";
  } else if (out["reason"] == "") {
    out["reason"] = "model: no fitted model (it needs two identified points at distinct frequencies)";
  }
  if (set) {
    json kp = json::array(), ki = json::array();
    for (const auto& [x, y] : set->boundary) {
      kp.push_back(x);
      ki.push_back(y);
    }
    out["region"] = {{"kp_min", set->kp_min},
                     {"kp_max", set->kp_max},
                     {"kp", kp},
                     {"ki_max", ki},
                     {"of", "PI gains that stabilise the fitted model k e^(−Ls)/(s + p): D-partition, bounded by "
                            "K_i = 0 and the crossing curve k K_p = ω sin ωL − p cos ωL, "
                            "k K_i = ω² cos ωL + p ω sin ωL"}};
  }
  // Every design with gains, numbered as in rest/run (its point's index, its place in the point's designs).
  const auto points = details.value("points", json::array());
  for (const auto& p : points) {
    if (!p.is_object()) continue;
    const auto rows = p.value("designs", json::array());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const json& row = rows[k];
      if (!row.contains("kp") || !row.contains("ki") || !row["kp"].is_number() || !row["ki"].is_number()) continue;
      const double kp = row["kp"].get<double>(), ki = row["ki"].get<double>();
      json d{{"point_index", p.value("index", -1)},
             {"design_index", static_cast<int>(k)},
             {"delay_samples", p.value("delay_samples", 0)},
             {"phase_margin_deg", row.value("phase_margin_deg", json(nullptr))},
             {"kp", kp},
             {"ki", ki},
             {"ki_max", nullptr},
             {"inside", nullptr}};
      if (set) {
        if (const auto bound = tuner::ki_upper_bound(fit->model, kp)) d["ki_max"] = *bound;
        d["inside"] = tuner::stabilises(fit->model, kp, ki);
      }
      out["designs"].push_back(d);
    }
  }
  return out;
}

}  // namespace relayrig::dashboard
