#include "dashboard/design_view.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <fmt/core.h>

#include "dashboard/frames.hpp"
#include "dashboard/gains_export.hpp"
#include "dashboard/region_view.hpp"
#include "rig/campaign_json.hpp"
#include "rig/cascade.hpp"
#include "rig/stored_run.hpp"
#include "tuner/closed_loop.hpp"
#include "tuner/model_fit.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

json number_or_null(const std::optional<double>& x) { return x && std::isfinite(*x) ? json(*x) : json(nullptr); }

const json& points_of(const json& details) {
  static const json none = json::array();
  const auto it = details.find("points");
  return it != details.end() && it->is_array() ? *it : none;
}

const json* find_point(const json& details, int index) {
  for (const auto& p : points_of(details))
    if (p.is_object() && p.value("index", -1) == index) return &p;
  return nullptr;
}

web::http_reply reply(int status, const json& body) { return {status, body.dump(), "application/json"}; }
web::http_reply error_reply(int status, const std::string& what) { return {status, web::json_error(what), "application/json"}; }

json hz_or_null(const std::optional<double>& w) { return w ? number_or_null(*w / kTwoPi) : json(nullptr); }

}  // namespace

json run_view(json details, const rig::selection_rule& rule) {
  std::optional<tuner::model_fit_result> fit;
  std::vector<rig::stored_design> designs;
  std::string unreadable;
  try {
    fit = rig::stored_run_model(details);
    designs = rig::stored_designs(details);
  } catch (const std::invalid_argument& e) {
    unreadable = e.what();  // a row the store did not write as it does now: shown, not fatal
  }
  const std::string loop = details.contains("run") ? details["run"].value("loop", "") : "";
  json out = frames::run_reply(std::move(details));
  // The tuner's fit of the identified points (k e^{-Ls}/(s + p)); a current loop's 1/(L s + R).
  if (fit) {
    json m{{"k", fit->model.k},
           {"p_rad_s", fit->model.p},
           {"dead_time_s", fit->model.dead_time_s},
           {"rms_rel_error", fit->rms_rel_error},
           {"points", fit->points}};
    if (loop != "speed" && fit->model.k > 0.0) {
      const auto rl = tuner::current_loop_from_model(fit->model);
      m["resistance_ohm"] = rl.resistance_ohm;
      m["inductance_h"] = rl.inductance_h;
    }
    out["model"] = m;
  } else {
    out["model"] = nullptr;
  }
  // The design the run's rule chooses among its designs (rig/cascade.hpp). A
  // search's design needs its search report, which the store does not keep:
  // such a run is recommended by the default rule, and says so.
  const rig::selection_rule by = rule.rule == rig::selection_rule::kind::delay_search ? rig::selection_rule{} : rule;
  json rec{{"rule", by.to_json()}, {"point_index", nullptr}, {"design_index", nullptr}, {"reason", ""}};
  std::string why_none = unreadable.empty() ? "" : "the stored designs: " + unreadable;
  if (unreadable.empty()) {
    if (const auto chosen = rig::choose_design(rig::summaries_of(designs), by, why_none)) {
      for (const auto& d : designs) {
        if (d.summary.point_index != chosen->design.point_index ||
            d.summary.phase_margin_deg != chosen->design.phase_margin_deg)
          continue;
        const json* p = find_point(out, d.summary.point_index);
        const json& rows = p ? p->value("designs", json::array()) : json::array();
        for (std::size_t k = 0; k < rows.size(); ++k)
          if (rows[k].value("phase_margin_deg", json()) == json(d.summary.phase_margin_deg))
            rec["design_index"] = static_cast<int>(k);
        rec["point_index"] = d.summary.point_index;
        rec["reason"] = chosen->reason;
      }
    }
  }
  if (rec["point_index"].is_null()) rec["reason"] = why_none.empty() ? "no design chosen" : why_none;
  if (by.rule != rule.rule)
    rec["reason"] = "by the default rule (the run searched its delay, and the store keeps no search report): " +
                    rec["reason"].get<std::string>();
  out["recommendation"] = rec;
  return out;
}

std::optional<int> validation_record_index(const json& details, int point, int design) {
  const json* p = find_point(details, point);
  if (!p) return std::nullopt;
  const json rows = p->value("designs", json::array());
  if (design < 0 || design >= static_cast<int>(rows.size()) || !rows[design].contains("validation")) return std::nullopt;
  int reachable_before = 0;  // the campaign validates each reachable design in turn
  for (int k = 0; k < design; ++k) reachable_before += rows[k].contains("kp") ? 1 : 0;
  return point * 100 + reachable_before;
}

json design_view(const json& details, int point, int design, const std::optional<json>& measured) {
  const json* p = find_point(details, point);
  if (!p) throw std::out_of_range("point: expected the index of one of the run's points, got " + std::to_string(point));
  const json rows = p->value("designs", json::array());
  if (design < 0 || design >= static_cast<int>(rows.size()))
    throw std::out_of_range("design: expected 0.." + std::to_string(static_cast<int>(rows.size()) - 1) +
                            " (the point's phase margins), got " + std::to_string(design));
  const json& row = rows[design];
  if (!row.contains("kp"))
    throw std::invalid_argument("design: point " + std::to_string(point) + "'s design " + std::to_string(design) +
                                " has no gains: " + row.value("status", std::string("not designed")));
  const double kp = row.at("kp").get<double>(), ki = row.at("ki").get<double>();
  const double ts = p->value("sample_time_s", 0.0);
  const double omega = p->value("omega_rad_s", 0.0);
  json out{{"point_index", point},
           {"design_index", design},
           {"delay_samples", p->value("delay_samples", 0)},
           {"phase_margin_deg", row.value("phase_margin_deg", json(nullptr))},
           {"kp", kp},
           {"ki", ki},
           {"ti", row.value("ti", json(nullptr))},
           {"sample_time_s", ts},
           {"achieved_phase_margin_deg", row.value("achieved_phase_margin_deg", json(nullptr))},
           {"validation", row.value("validation", json(nullptr))},
           {"model_bode", nullptr},
           {"model_margins", nullptr},
           {"model_step", nullptr},
           {"truth_bode", nullptr},
           {"truth_step", nullptr},
           {"measured_step", nullptr}};

  // The step measured on the rig, as y/r (the record holds y about its start: rig/campaign.cpp).
  double horizon_s = omega > 0.0 ? 10.0 * kTwoPi / omega : 0.0;
  const double amplitude = row.contains("validation") ? row["validation"].value("step_amplitude", 0.0) : 0.0;
  if (measured && measured->contains("loop_output") && !measured->at("loop_output").empty() && amplitude != 0.0) {
    const double mts = measured->value("sample_time_s", ts);
    json t = json::array(), y = json::array();
    const json& yo = measured->at("loop_output");
    for (std::size_t i = 0; i < yo.size(); ++i) {
      t.push_back(static_cast<double>(i) * mts);
      y.push_back(yo[i].is_number() ? json(yo[i].get<double>() / amplitude) : json(nullptr));
    }
    horizon_s = static_cast<double>(yo.size()) * mts;
    out["measured_step"] = {{"t_s", t}, {"y", y}, {"step_amplitude", amplitude}, {"of", "step test on the rig, y/r"}};
  }
  // The ground truth's curves: the campaign keeps them for the first reachable design of a point.
  int first_reachable = -1;
  for (int k = 0; k < static_cast<int>(rows.size()) && first_reachable < 0; ++k)
    if (rows[k].contains("kp")) first_reachable = k;
  if (design == first_reachable && p->contains("bode")) {
    out["truth_bode"] = p->at("bode");
    if (p->contains("step")) out["truth_step"] = p->at("step");
    if (!measured && out["truth_step"].is_object() && !out["truth_step"]["t_s"].empty())
      horizon_s = out["truth_step"]["t_s"].back().get<double>();
  }
  // On the model the run's campaign fitted (continuous, its dead time exact), as the
  // tuner predicts a design (rig/campaign.cpp: the model bandwidth, seed 2's model_predicted).
  if (const auto fit = rig::stored_run_model(details); fit && horizon_s > 0.0) {
    tuner::evaluation_options eo;
    eo.horizon_s = horizon_s;
    eo.curves = true;
    eo.max_curve_points = 400;
    const tuner::loop_evaluation ev = tuner::evaluate_pi_loop(fit->model, kp, ki, eo);
    // The band a sampled loop has (up to the Nyquist frequency 1/(2 T_s)) from a
    // 30th of the point's frequency, or the truth's band when it is drawn beside.
    double lo_hz = omega / kTwoPi / 30.0, hi_hz = ts > 0.0 ? 0.5 / ts : 1e300;
    if (out["truth_bode"].is_object() && !out["truth_bode"]["freq_hz"].empty()) {
      lo_hz = out["truth_bode"]["freq_hz"].front().get<double>();
      hi_hz = out["truth_bode"]["freq_hz"].back().get<double>();
    }
    const json all = rig::bode_json(ev, "open loop C M on the fitted model M = k e^{-Ls}/(s + p)");
    json bode{{"freq_hz", json::array()}, {"mag_db", json::array()}, {"phase_deg", json::array()}, {"of", all["of"]}};
    for (std::size_t i = 0; i < all["freq_hz"].size(); ++i) {
      const double f = all["freq_hz"][i].get<double>();
      if (f < lo_hz || f > hi_hz) continue;
      for (const char* key : {"freq_hz", "mag_db", "phase_deg"}) bode[key].push_back(all[key][i]);
    }
    out["model_bode"] = bode;
    out["model_margins"] = {{"phase_margin_deg", number_or_null(ev.margins.phase_margin_deg)},
                            {"crossover_hz", hz_or_null(ev.margins.crossover_rad_s)},
                            {"gain_margin_db", number_or_null(ev.margins.gain_margin_db)},
                            {"phase_crossover_hz", hz_or_null(ev.margins.phase_crossover_rad_s)},
                            {"stable", ev.stable}};
    if (!ev.step.t_s.empty())
      out["model_step"] = {{"t_s", ev.step.t_s}, {"y", ev.step.y}, {"of", "unit reference step on the fitted model"}};
  }
  return out;
}

namespace {

// A run's design (`tail`: "/designs/<point>/<design>" or that and "/gains"): its
// curves (rest/design), or its firmware form (rig export-gains' JSON or C header).
web::http_reply design_reply(const store::run_store& store, const json& details, std::int64_t run_id,
                             const std::string& tail, const web::http_request& r) {
  const std::string usage = "path: expected /api/runs/<id>, /api/runs/<id>/region, /api/runs/<id>/designs/<point>/<design> or "
                            "/api/runs/<id>/designs/<point>/<design>/gains, got " + r.path;
  std::vector<std::string> parts;
  for (std::size_t at = 1; at <= tail.size();) {
    const auto next = tail.find('/', at);
    parts.push_back(tail.substr(at, next == std::string::npos ? std::string::npos : next - at));
    if (next == std::string::npos) break;
    at = next + 1;
  }
  if (tail.empty() || tail[0] != '/' || (parts.size() != 3 && parts.size() != 4) || parts[0] != "designs" ||
      (parts.size() == 4 && parts[3] != "gains"))
    return error_reply(404, usage);
  auto index_of = [](const std::string& text) -> std::optional<int> {
    if (text.empty() || text.size() > 6 || text.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
    return std::stoi(text);
  };
  const auto point = index_of(parts[1]), design = index_of(parts[2]);
  if (!point) return error_reply(400, "point: expected a point's index (a whole number), got '" + parts[1] + "'");
  if (!design) return error_reply(400, "design: expected a design's index in its point (a whole number), got '" + parts[2] + "'");
  try {
    if (parts.size() == 3) {
      std::optional<json> measured;
      if (const auto k = validation_record_index(details, *point, *design)) measured = store.record(run_id, *k, "step");
      return reply(200, design_view(details, *point, *design, measured));
    }
    const auto format_it = r.query.find("format");
    const std::string format = format_it == r.query.end() ? "json" : format_it->second;
    if (format != "json" && format != "c-header")
      return error_reply(400, "format: expected json or c-header, got '" + format + "'");
    const json& run = details.at("run");
    const loop_units* u = units_of_loop(run.value("loop", ""));
    if (!u) return error_reply(400, "loop: expected one of the units table's, got '" + run.value("loop", "") + "'");
    const json view = design_view(details, *point, *design, std::nullopt);  // throws naming the point or design it is not
    for (const auto& d : rig::stored_designs(details)) {
      if (d.summary.point_index != *point || json(d.summary.phase_margin_deg) != view["phase_margin_deg"]) continue;
      const gains_choice c{d, "picked on the dashboard: point " + std::to_string(*point) + ", phase margin " +
                                  fmt::format("{:g}", d.summary.phase_margin_deg) + " deg",
                           {{"point", *point}, {"phase_margin_deg", d.summary.phase_margin_deg}}};
      const json g = gains_json(c, details, *u);
      if (format == "json") return reply(200, g);
      web::http_reply h{200, gains_c_header(g), "text/x-c; charset=utf-8"};
      h.headers.push_back({"Content-Disposition", "attachment; filename=\"relayrig_" + run.value("loop", "") + "_run" +
                                                      std::to_string(run_id) + "_point" + std::to_string(*point) +
                                                      "_pm" + fmt::format("{:g}", d.summary.phase_margin_deg) + ".h\""});
      return h;
    }
    return error_reply(404, "design: point " + std::to_string(*point) + "'s design " + std::to_string(*design) +
                                " is not one of the run's reachable designs");
  } catch (const std::out_of_range& e) {
    return error_reply(404, e.what());
  } catch (const std::invalid_argument& e) {
    return error_reply(404, e.what());
  }
}

}  // namespace

web::http_reply run_route(const store::run_store& store, const web::http_request& r) {
  const std::string rest = r.path.substr(std::string("/api/runs/").size());
  const std::string id_text = rest.substr(0, rest.find('/'));
  const auto id = store::parse_run_id(id_text);
  if (!id) return error_reply(400, "run id: expected a positive integer, got '" + id_text + "'");
  auto details = store.run_details(*id);
  if (!details) return error_reply(404, "run " + id_text + ": no such run");
  if (rest == id_text) {
    const rig::selection_rule rule = rig::stored_run_rule(store, *details);
    return reply(200, run_view(std::move(*details), rule));
  }
  if (rest == id_text + "/region") return reply(200, region_view(*details));
  return design_reply(store, *details, *id, rest.substr(id_text.size()), r);
}

}  // namespace relayrig::dashboard
