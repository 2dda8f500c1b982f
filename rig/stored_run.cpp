#include "rig/stored_run.hpp"

#include <stdexcept>

#include "tuner/campaign.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;

// The number the store wrote under `key`, or nothing where it wrote null or no field.
std::optional<double> number_at(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

double required_number(const json& j, const char* key, const std::string& path) {
  if (const auto v = number_at(j, key)) return *v;
  throw std::invalid_argument(path + "." + key + ": expected a number as the run store writes it, got " +
                              (j.contains(key) ? j.at(key).dump() : std::string("nothing")));
}

const json& points_of(const json& details) {
  static const json none = json::array();
  const auto it = details.find("points");
  return it != details.end() && it->is_array() ? *it : none;
}

bool usable(const json& point) { return point.is_object() && point.value("status", "") == "identified"; }

}  // namespace

std::vector<tuner::nyquist_point> stored_fourier_points(const json& details) {
  std::vector<tuner::nyquist_point> out;
  const json& points = points_of(details);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const json& p = points[i];
    if (!usable(p)) continue;
    const std::string path = "points[" + std::to_string(i) + "]";
    const json& f = p.value("fourier", json());
    if (!f.is_object()) throw std::invalid_argument(path + ".fourier: expected {\"magnitude\", \"phase\"}, got " + f.dump());
    // The Fourier and describing-function estimates share the relay's omega (tuner/relay_analysis.cpp).
    out.push_back({required_number(p, "omega_rad_s", path), required_number(f, "magnitude", path + ".fourier"),
                   required_number(f, "phase", path + ".fourier")});
  }
  return out;
}

std::optional<tuner::model_fit_result> stored_run_model(const json& details) {
  return tuner::fit_campaign_model(stored_fourier_points(details));
}

std::vector<stored_design> stored_designs(const json& details) {
  const auto model = stored_run_model(details);
  std::vector<stored_design> out;
  const json& points = points_of(details);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const json& p = points[i];
    if (!usable(p) || !p.contains("designs")) continue;
    const std::string path = "points[" + std::to_string(i) + "]";
    const json& rows = p.at("designs");
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const json& row = rows[k];
      // An unreachable margin's row has no gains (design_json says why in "status").
      if (!row.is_object() || !row.contains("kp")) continue;
      const std::string at = path + ".designs[" + std::to_string(k) + "]";
      stored_design d;
      d.summary.point_index = static_cast<int>(required_number(p, "index", path));
      d.summary.delay_samples = static_cast<int>(required_number(p, "delay_samples", path));
      d.summary.phase_margin_deg = required_number(row, "phase_margin_deg", at);
      d.summary.gains = tuner::pi_gains::from_kp_ki(required_number(row, "kp", at), required_number(row, "ki", at));
      if (const auto v = row.find("validation"); v != row.end() && v->is_object()) {
        d.summary.measured_overshoot_pct = number_at(*v, "overshoot_pct");
        d.summary.measured_rise_time_s = number_at(*v, "rise_time_s");
      }
      if (model) d.summary.model_bandwidth_rad_s = model_bandwidth_rad_s(model->model, d.summary.gains);
      d.point = p;
      d.point.erase("designs");
      d.point.erase("bode");
      d.point.erase("step");
      d.row = row;
      out.push_back(std::move(d));
    }
  }
  return out;
}

std::vector<campaign_design_summary> summaries_of(const std::vector<stored_design>& designs) {
  std::vector<campaign_design_summary> out;
  out.reserve(designs.size());
  for (const auto& d : designs) out.push_back(d.summary);
  return out;
}

}  // namespace relayrig::rig
