#include "rig/campaign_json.hpp"

#include <cmath>
#include <complex>
#include <numbers>

#include <fmt/format.h>

namespace relayrig::rig {
namespace {

using json = nlohmann::json;

json number_or_null(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }
json number_or_null(const std::optional<double>& x) { return x ? number_or_null(*x) : json(nullptr); }

json nyquist_json(const tuner::nyquist_point& p) { return {{"magnitude", p.magnitude}, {"phase", p.phase_rad}}; }

}  // namespace

// The open loop's Bode curves of a scored design (phase unwrapped).
json bode_json(const tuner::loop_evaluation& ev, std::string_view of) {
  json f = json::array(), mag = json::array(), ph = json::array();
  double unwrap = 0.0, last = 0.0;
  for (std::size_t i = 0; i < ev.frequency.size(); ++i) {
    const auto& fp = ev.frequency[i];
    double a = std::arg(fp.open_loop) * 180.0 / std::numbers::pi;
    if (i > 0) {
      while (a + unwrap - last > 180.0) unwrap -= 360.0;
      while (a + unwrap - last < -180.0) unwrap += 360.0;
    }
    last = a + unwrap;
    f.push_back(fp.omega_rad_s / (2.0 * std::numbers::pi));
    mag.push_back(20.0 * std::log10(std::abs(fp.open_loop)));
    ph.push_back(last);
  }
  return {{"freq_hz", f}, {"mag_db", mag}, {"phase_deg", ph}, {"of", of}};
}

std::string bus_relay_point::status() const {
  if (!identified()) return "not identified: " + analysis.failure_reason;
  if (saturation && saturation->saturated()) {
    std::string findings;
    for (const auto& f : saturation->findings) findings += (findings.empty() ? "" : "; ") + f;
    return "not usable: the relay saturated: " + findings;
  }
  return "identified";
}

json point_json(const bus_relay_point& p) {
  json point{{"index", p.index},
             {"delay_samples", p.delay_samples},
             {"filter_tc_s", p.filter_tc_s},
             {"sample_time_s", p.sample_time_s},
             {"experiment_retries", p.experiment_retries}};
  if (!p.identified()) {
    point["status"] = p.status();
    return point;
  }
  const auto& an = p.analysis;
  point["omega_rad_s"] = p.chosen()->omega_rad_s;
  point["period_samples"] = an.period_samples;
  point["amplitude"] = an.amplitude;
  point["df"] = nyquist_json(*an.describing_function);
  point["fourier"] = nyquist_json(*an.fourier);
  point["quality"] = {{"clean_cycles", an.quality.clean_cycles},
                      {"period_spread_rel", an.quality.period_spread_rel},
                      {"fourier_spread_rel", an.quality.fourier_spread_rel},
                      {"output_first_harmonic_share", an.quality.output_first_harmonic_share}};
  // Ground truth, labelled as such: the true loop's sampled response at omega.
  point["truth"] = p.truth ? nyquist_json(*p.truth) : json(nullptr);
  if (const auto& op = p.operating_point) {
    point["operating_point"] = {{"speed_rad_s", op->speed_rad_s},
                                {"iq0_a_true", op->iq0_a_true},
                                {"inertia_kgm2", op->inertia_kgm2},
                                {"b_eq_nms", op->b_eq_nms},
                                {"load_connected", op->load_connected}};
    if (op->iq0_a_measured) point["operating_point"]["iq0_a_measured"] = *op->iq0_a_measured;
  }
  if (p.saturation) point["saturation"] = p.saturation->to_json();
  if (!p.usable()) point["status"] = p.status();
  return point;
}

json design_json(const bus_design& d, const bus_relay_point& p) {
  json row{{"phase_margin_deg", d.phase_margin_deg}};
  if (!d.design.reachable) {
    row["status"] = fmt::format("margin unreachable: plant phase {} rad outside ({}, {})", p.chosen()->phase_rad,
                                d.design.phase_min_rad, d.design.phase_max_rad);
    return row;
  }
  row["kp"] = d.design.gains.kp;
  row["ki"] = d.design.gains.ki;
  row["ti"] = d.design.gains.ti_s;
  if (d.scored) {
    // Scored on the true loop (never used to tune): the firmware's Tustin PI on the sampled loop.
    const tuner::loop_evaluation& ev = d.scored->loop;
    row["achieved_phase_margin_deg"] = number_or_null(d.achieved_phase_margin_deg);
    row["bandwidth_hz"] =
        d.achieved_bandwidth_rad_s ? json(*d.achieved_bandwidth_rad_s / (2.0 * std::numbers::pi)) : json(nullptr);
    row["predicted"] = {{"stable", ev.stable},
                        {"overshoot_pct", number_or_null(ev.overshoot_pct)},
                        {"rise_time_s", number_or_null(ev.rise_time_s)},
                        {"settling_time_s", number_or_null(ev.settling_time_s)}};
  }
  if (const auto& v = d.validation) {
    row["validation"] = v->measured.to_json();
    row["validation"]["step_amplitude"] = v->step_amplitude;
    if (v->peak_current_step_a) row["validation"]["peak_current_step_a"] = *v->peak_current_step_a;
    if (v->predicted_peak_current_step_a)
      row["validation"]["predicted_peak_current_step_a"] = *v->predicted_peak_current_step_a;
  }
  return row;
}

json pole_placement_json(const pole_placement_result& r, const bus_relay_point* at) {
  json j = r.spec.to_json();
  j["method"] = r.method;
  if (r.omega_n_rad_s) j["omega_n_rad_s"] = *r.omega_n_rad_s;
  if (!r.failure.empty()) {
    j["failure"] = r.failure;
    return j;
  }
  if (r.dominant) j["dominant"] = *r.dominant;
  if (const auto& m = r.smith_model)
    // The model the firmware's predictor ran, and its sampled dead time h - T_s/2 in samples.
    j["smith_model"] = {{"k", m->k},
                        {"p_rad_s", m->p},
                        {"dead_time_s", m->dead_time_s},
                        {"sampled_delay_samples", (m->dead_time_s - 0.5 * r.sample_time_s) / r.sample_time_s}};
  if (const auto& ev = r.model_predicted)
    j["model_predicted"] = {{"stable", ev->stable},
                            {"phase_margin_deg", number_or_null(ev->margins.phase_margin_deg)},
                            {"overshoot_pct", number_or_null(ev->overshoot_pct)},
                            {"rise_time_s", number_or_null(ev->rise_time_s)},
                            {"settling_time_s", number_or_null(ev->settling_time_s)}};
  if (r.design && at) {
    json row = design_json(*r.design, *at);  // the gains, the truth's figures and the rig's step
    row.erase("phase_margin_deg");           // not asked for: the model's margin is in model_predicted
    j.update(row);
    j["delay_samples"] = r.delay_samples;
  }
  return j;
}

json relay_ranging_json(const relay_ranging_result& r) {
  json tests = json::array();
  for (const auto& t : r.tests) {
    json x{{"relay_amplitude", t.relay_amplitude}, {"amplitude", number_or_null(t.amplitude)}};
    if (!t.why.empty()) x["why"] = t.why;
    tests.push_back(std::move(x));
  }
  return {{"target_amplitude", r.target_amplitude}, {"relay_amplitude", r.relay_amplitude}, {"tests", tests}};
}

json finished_point_json(const bus_campaign_point& pt) {
  const bus_relay_point& p = pt.identification;
  json point = point_json(p);
  if (!p.usable()) return point;
  json designs = json::array();
  for (const auto& d : pt.designs) {
    designs.push_back(design_json(d, p));
    // The first scored design's curves (the engine keeps them for one design per point).
    if (d.scored && !d.scored->loop.frequency.empty() && !point.contains("bode")) {
      point["bode"] = bode_json(d.scored->loop);
      point["step"] = {{"t_s", d.scored->loop.step.t_s},
                       {"y", d.scored->loop.step.y},
                       {"of", "unit reference step, ground truth"}};
    }
  }
  point["designs"] = designs;
  // The first design's figures at the top level, as the dashboard's table shows them.
  if (!designs.empty()) {
    const auto& first = designs[0];
    for (const char* k : {"phase_margin_deg", "kp", "ki", "ti", "achieved_phase_margin_deg", "bandwidth_hz"})
      if (first.contains(k)) point[k] = first[k];
    if (first.contains("validation")) point["overshoot_pct"] = first["validation"]["overshoot_pct"];
  }
  point["status"] = "identified";
  return point;
}

json truth_curve_json(const tuner::true_loop& truth, double omega_min, double omega_max) {
  json curve = json::array();
  const double lo = omega_min / 20.0, hi = std::min(omega_max * 5.0, 0.99 * std::numbers::pi / truth.sample_time_s());
  for (int i = 0; i <= 200; ++i) {
    const auto g = truth.response(lo * std::pow(hi / lo, i / 200.0));
    curve.push_back({g.real(), g.imag()});
  }
  return curve;
}

json delay_search_json(const delay_search_report& r) {
  auto hz = [](const std::optional<double>& rad_s) {
    return rad_s ? number_or_null(*rad_s / (2.0 * std::numbers::pi)) : json(nullptr);
  };
  json probes = json::array();
  for (const auto& p : r.probes) {
    json x{{"delay_samples", p.delay_samples},
           {"point_index", p.point_index},
           {"bandwidth_hz", hz(p.bandwidth_rad_s)},
           {"decided_bandwidth_hz", hz(p.decided_bandwidth_rad_s)}};
    if (!p.why_none.empty()) x["why_none"] = p.why_none;
    probes.push_back(std::move(x));
  }
  json j{{"target_bandwidth_hz", hz(r.target_bandwidth_rad_s)},
         {"phase_margin_deg", r.phase_margin_deg},
         {"min_delay_samples", r.min_delay_samples},
         {"max_delay_samples", r.max_delay_samples},
         {"delays_in_range", r.delays_in_range()},
         {"relay_tests", r.probes.size()},
         {"probes", probes},
         {"monotone", r.monotone},
         {"delay_samples", r.delay_samples ? json(*r.delay_samples) : json(nullptr)}};
  if (!r.failure_reason.empty()) j["failure_reason"] = r.failure_reason;
  return j;
}

namespace {

json outcome_fields(const campaign_outcome& out) {
  return {{"campaign_id", out.campaign_id}, {"run_id", out.run_id},           {"status", out.status},
          {"error", out.error},             {"points", out.points},           {"truth_nyquist", out.truth_nyquist},
          {"losses", out.losses},           {"de_energised", out.de_energised}};
}

json stage_json(const std::string& loop, const campaign_request& request, const campaign_outcome& out) {
  json s = outcome_fields(out);
  s["loop"] = loop;
  if (loop == "speed") {
    s["load_connected"] = request.load_connected;
    s["speed_rad_s"] = request.speed_rad_s;
    s["inner_kp"] = request.inner_kp;
    s["inner_ki"] = request.inner_ki;
  }
  if (!out.pole_placement.empty()) s["pole_placement"] = out.pole_placement;  // seed 2's designs, validated
  if (!out.relay_ranging.is_null()) s["relay_ranging"] = out.relay_ranging;
  if (out.delay_search) s["delay_search"] = delay_search_json(*out.delay_search);
  if (out.model)
    s["model"] = {{"k", out.model->model.k},
                  {"p", out.model->model.p},
                  {"dead_time_s", out.model->model.dead_time_s},
                  {"rms_rel_error", out.model->rms_rel_error},
                  {"points", out.model->points}};
  return s;
}

}  // namespace

json campaign_output_json(const campaign_request& request, const campaign_outcome& out, const selection_rule& rule,
                          double wall_time_s) {
  json j = outcome_fields(out);
  json stage = stage_json(request.loop, request, out);
  json chosen = json::object(), not_chosen = json::object();
  if (out.status == "finished") {
    std::string why;
    if (const auto c = choose_design(out.designs, rule, why, out.delay_search ? &*out.delay_search : nullptr)) {
      chosen[request.loop] = c->to_json();
      stage["chosen"] = chosen[request.loop];
    } else {
      not_chosen[request.loop] = why;
    }
  }
  j["stages"] = json::array({stage});
  j["chosen"] = chosen;
  if (!not_chosen.empty()) j["not_chosen"] = not_chosen;
  j["select"] = rule.to_json();
  j["wall_time_s"] = wall_time_s;
  return j;
}

namespace {
json triple(const std::array<double, 3>& x) { return json::array({x[0], x[1], x[2]}); }
}  // namespace

json preparation_json(const preparation_outcome& p) {
  json j{{"status", p.status}, {"error", p.error}, {"de_energised", p.de_energised}};
  if (p.current_offsets) {
    const auto& c = *p.current_offsets;
    json o{{"samples", c.samples}, {"offset_a", triple(c.offset_a)}, {"record_mean_a", triple(c.record_mean_a)}};
    o["truth_a"] = c.truth_a ? triple(*c.truth_a) : json();
    j["current_offsets"] = o;
  }
  if (p.resolver_alignment) {
    const auto& a = *p.resolver_alignment;
    j["resolver_alignment"] = {{"current_a", a.current_a},
                               {"duration_s", a.duration_s},
                               {"offset_rad", a.offset_rad},
                               {"record_estimate_rad", a.record_estimate_rad},
                               {"settled_spread_rad", a.settled_spread_rad},
                               {"truth_rad", a.truth_rad ? json(*a.truth_rad) : json()},
                               {"error_rad", a.error_rad ? json(*a.error_rad) : json()}};
  }
  return j;
}

json cascade_output_json(const cascade_request& request, const cascade_outcome& out) {
  json stages = json::array(), chosen = json::object(), not_chosen = json::object();
  for (const auto& st : out.stages) {
    json s = stage_json(st.loop, st.request, st.outcome);
    s["select"] = st.select.to_json();
    const std::string key = st.key(out.stages);
    if (st.chosen) {
      s["chosen"] = st.chosen->to_json();
      chosen[key] = s["chosen"];
    } else if (!st.why_none.empty()) {
      not_chosen[key] = st.why_none;
    }
    stages.push_back(std::move(s));
  }
  json j{{"loop", "cascade"}, {"status", out.status}, {"error", out.error}, {"request", request.to_json()},
         {"stages", stages},  {"chosen", chosen},     {"wall_time_s", out.wall_time_s}};
  if (!not_chosen.empty()) j["not_chosen"] = not_chosen;
  if (!out.preparation.empty()) {
    json prep = json::array();
    for (const auto& [rig, p] : out.preparation) {
      json step = preparation_json(p);
      step["rig_id"] = rig;
      step["step"] = p.current_offsets ? "current_offsets" : p.resolver_alignment ? "resolver_alignment" : "";
      prep.push_back(std::move(step));
    }
    j["preparation"] = prep;
  }
  return j;
}

}  // namespace relayrig::rig
