#include "rig/cascade.hpp"

#include <fmt/core.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "rig/rig_link.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;

constexpr const char* kStageFields[] = {"current", "speed"};

// A stage's campaign request: the fields common to the stages, then the
// stage's own (`own`, which win), then what the cascade sets. An error names
// the field as the request spells it ("current.relay_amplitude",
// "speed[1].speed_rad_s" for a stage's own field).
campaign_request stage_request(const json& j, const json& own, const std::string& stage, const std::string& loop,
                               const selection_rule& rule) {
  json r = json::object();
  for (const auto& [key, value] : j.items()) {
    bool skip = key == "loop" || key == "select" || key == "prepare";
    for (const char* s : kStageFields) skip = skip || key == s;
    if (!skip) r[key] = value;
  }
  if (!own.is_object()) throw std::invalid_argument(stage + ": expected an object of campaign fields, got " + own.dump());
  for (const auto& [key, value] : own.items()) {
    if (key == "select") continue;
    if (key == "delay_search")
      throw std::invalid_argument(stage + ".delay_search: a cascade stage asks for the search by its rule, \"select\": "
                                  "{\"rule\": \"delay_search\", \"bandwidth_hz\": ...}, got " + value.dump());
    if (key == "rig_id" || key == "loop" || key == "preset" || key == "inner_kp" || key == "inner_ki")
      throw std::invalid_argument(stage + "." + key + ": set by the cascade (" +
                                  (key == "inner_kp" || key == "inner_ki" ? "the chosen current_q design's gains"
                                                                          : "the request's own field") +
                                  "), got " + value.dump());
    r[key] = value;
  }
  if (r.contains("delay_search"))
    throw std::invalid_argument("delay_search: a cascade stage asks for the search by its rule, \"select\": "
                                "{\"rule\": \"delay_search\", \"bandwidth_hz\": ...}, got " + r.at("delay_search").dump());
  // Seed 1 step 5: the stage runs the search instead of its grid (checked with the campaign's fields).
  if (rule.rule == selection_rule::kind::delay_search) r["delay_search"] = {{"bandwidth_hz", rule.target_bandwidth_hz}};
  r["loop"] = loop;
  if (loop == "speed") {
    if (!own.contains("speed_rad_s"))
      throw std::invalid_argument(stage + ".speed_rad_s: the speed stage's relay runs about an operating speed: "
                                  "expected a value > 0 [rad/s], got nothing");
    // Placeholders that pass validation: the chosen current gains replace them.
    r["inner_kp"] = 1.0;
    r["inner_ki"] = 0.0;
  }
  try {
    return campaign_request::from_json(r);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    const std::string field = what.substr(0, what.find(':'));
    throw std::invalid_argument(own.contains(field) ? stage + "." + what : what);
  }
}

std::string pct(double x) { return fmt::format("{:.2f} %", x); }

}  // namespace

const char* selection_rule::name(kind k) {
  switch (k) {
    case kind::target_bandwidth: return "target_bandwidth";
    case kind::delay_search: return "delay_search";
    case kind::fastest_within_overshoot: break;
  }
  return "fastest_within_overshoot";
}

selection_rule selection_rule::from_json(const json& j, const std::string& field) {
  selection_rule s;
  if (!j.is_object()) throw std::invalid_argument(field + ": expected an object {\"rule\": ...}, got " + j.dump());
  for (const auto& [key, value] : j.items())
    if (key != "rule" && key != "max_overshoot_pct" && key != "bandwidth_hz")
      throw std::invalid_argument(field + "." + key + ": unknown field");
  const std::string rule = j.contains("rule") && j.at("rule").is_string() ? j.at("rule").get<std::string>() : "";
  if (rule == "fastest_within_overshoot") {
    s.rule = kind::fastest_within_overshoot;
  } else if (rule == "target_bandwidth") {
    s.rule = kind::target_bandwidth;
  } else if (rule == "delay_search") {
    s.rule = kind::delay_search;
  } else {
    throw std::invalid_argument(field + ".rule: expected \"fastest_within_overshoot\", \"target_bandwidth\" or "
                                "\"delay_search\", got " + (j.contains("rule") ? j.at("rule").dump() : std::string("nothing")));
  }
  if (j.contains("max_overshoot_pct")) {
    const auto& v = j.at("max_overshoot_pct");
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0.0 || v.get<double>() > 100.0)
      throw std::invalid_argument(field + ".max_overshoot_pct: expected a percentage in [0, 100], got " + v.dump());
    s.max_overshoot_pct = v.get<double>();
  }
  if (s.rule == kind::target_bandwidth || s.rule == kind::delay_search) {
    const json v = j.value("bandwidth_hz", json());
    if (!v.is_number() || !std::isfinite(v.get<double>()) || !(v.get<double>() > 0.0) || v.get<double>() > 1e6)
      throw std::invalid_argument(field + ".bandwidth_hz: the " + name(s.rule) + " rule needs a target in (0, 1e6] Hz, got " +
                                  (v.is_null() ? std::string("nothing") : v.dump()));
    s.target_bandwidth_hz = v.get<double>();
  }
  return s;
}

json selection_rule::to_json() const {
  json j{{"rule", name(rule)}};
  if (rule == kind::fastest_within_overshoot) j["max_overshoot_pct"] = max_overshoot_pct;
  else j["bandwidth_hz"] = target_bandwidth_hz;
  return j;
}

json chosen_design::to_json() const {
  const auto& d = design;
  json j{{"kp", d.gains.kp},
         {"ki", d.gains.ki},
         {"delay_samples", d.delay_samples},
         {"phase_margin_deg", d.phase_margin_deg},
         {"point_index", d.point_index},
         {"reason", reason}};
  if (d.measured_overshoot_pct) j["measured_overshoot_pct"] = *d.measured_overshoot_pct;
  if (d.measured_rise_time_s) j["measured_rise_time_s"] = *d.measured_rise_time_s;
  if (d.model_bandwidth_rad_s) j["model_bandwidth_hz"] = *d.model_bandwidth_rad_s / (2.0 * std::numbers::pi);
  return j;
}

selection_rule single_loop_rule(const campaign_request& request) {
  selection_rule rule;
  if (request.delay_search_bandwidth_hz) {
    rule.rule = selection_rule::kind::delay_search;
    rule.target_bandwidth_hz = *request.delay_search_bandwidth_hz;
  }
  return rule;
}

std::optional<chosen_design> choose_design(const std::vector<campaign_design_summary>& designs,
                                           const selection_rule& rule, std::string& why_none,
                                           const delay_search_report* search) {
  const campaign_design_summary* best = nullptr;
  int qualified = 0;
  if (rule.rule == selection_rule::kind::delay_search) {
    if (!search) {
      why_none = "the delay_search rule takes the design its search found, and this campaign ran a grid, not the search";
      return std::nullopt;
    }
    const std::string tests = fmt::format("{} relay tests for the {} delays in [{}, {}] samples", search->probes.size(),
                                          search->delays_in_range(), search->min_delay_samples,
                                          search->max_delay_samples);
    if (!search->delay_samples) {
      why_none = "no delay meets the target " + fmt::format("{:.4g} Hz", rule.target_bandwidth_hz) + ": " +
                 search->failure_reason + " (" + tests + ")";
      return std::nullopt;
    }
    for (const auto& d : designs)
      if (d.delay_samples == *search->delay_samples) best = &d;
    if (!best) {
      why_none = fmt::format("the search found delay {} samples, whose design is not among the stage's",
                             *search->delay_samples);
      return std::nullopt;
    }
    const double hz = 2.0 * std::numbers::pi;
    std::string reached = best->model_bandwidth_rad_s ? fmt::format("{:.4g} Hz", *best->model_bandwidth_rad_s / hz)
                                                      : std::string("no bandwidth");
    if (best->model_bandwidth_rad_s && *best->model_bandwidth_rad_s < search->target_bandwidth_rad_s)
      reached += " (below the target on the model of all the points: the model moved as points were added)";
    return chosen_design{*best, fmt::format("the longest delay whose design at {:g} deg has a bandwidth on the "
                                            "identified model >= the target {:.4g} Hz: delay {} samples, {} ({}{})",
                                            best->phase_margin_deg, rule.target_bandwidth_hz, best->delay_samples,
                                            reached, tests, search->monotone ? "" : "; the bandwidth was not "
                                            "monotone in the delay, so a longer one may meet it too")};
  }
  if (rule.rule == selection_rule::kind::fastest_within_overshoot) {
    int measured = 0;
    for (const auto& d : designs) {
      if (!d.measured_overshoot_pct || !d.measured_rise_time_s) continue;
      ++measured;
      if (*d.measured_overshoot_pct > rule.max_overshoot_pct) continue;
      ++qualified;
      // The shortest rise time; of equal ones, the larger phase margin.
      if (!best || *d.measured_rise_time_s < *best->measured_rise_time_s ||
          (*d.measured_rise_time_s == *best->measured_rise_time_s && d.phase_margin_deg > best->phase_margin_deg))
        best = &d;
    }
    if (!best) {
      why_none = measured == 0 ? "no design has a measured step (the rule needs \"validate\": true)"
                               : fmt::format("none of the {} measured designs kept its overshoot within {}", measured,
                                             pct(rule.max_overshoot_pct));
      return std::nullopt;
    }
    return chosen_design{*best, fmt::format("fastest measured step within {} overshoot: rise time {:.4g} s, overshoot "
                                            "{} ({} of {} designs qualified)",
                                            pct(rule.max_overshoot_pct), *best->measured_rise_time_s,
                                            pct(*best->measured_overshoot_pct), qualified, designs.size())};
  }
  const double target = 2.0 * std::numbers::pi * rule.target_bandwidth_hz;
  for (const auto& d : designs) {
    if (!d.model_bandwidth_rad_s) continue;
    ++qualified;
    if (!best || std::abs(*d.model_bandwidth_rad_s - target) < std::abs(*best->model_bandwidth_rad_s - target))
      best = &d;
  }
  if (!best) {
    why_none = "no design has a bandwidth on the identified model (fewer than 2 points at distinct frequencies)";
    return std::nullopt;
  }
  return chosen_design{*best, fmt::format("bandwidth {:.4g} Hz on the identified model, nearest the target {:.4g} Hz "
                                          "({} designs)",
                                          *best->model_bandwidth_rad_s / (2.0 * std::numbers::pi),
                                          rule.target_bandwidth_hz, qualified)};
}

cascade_request cascade_request::from_json(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("request: expected a JSON object");
  if (j.value("loop", std::string()) != "cascade")
    throw std::invalid_argument("loop: expected \"cascade\", got " + j.value("loop", json("nothing")).dump());
  if (!j.contains("current")) throw std::invalid_argument("current: expected an object of campaign fields, got nothing");
  if (!j.contains("speed"))
    throw std::invalid_argument("speed: expected an object of campaign fields (or an array of 1-2, load out and in), "
                                "got nothing");
  const json common_select = j.value("select", json());
  auto select_of = [&](const json& own, const std::string& stage) {
    const json s = own.is_object() ? own.value("select", json()) : json();
    if (!s.is_null()) return selection_rule::from_json(s, stage + ".select");
    if (!common_select.is_null()) return selection_rule::from_json(common_select, "select");
    return selection_rule{};
  };
  cascade_request c;
  c.current_select = select_of(j.at("current"), "current");
  c.current = stage_request(j, j.at("current"), "current", "current_d", c.current_select);
  c.rig_id = c.current.rig_id;
  c.preset = c.current.preset;
  const json& speed = j.at("speed");
  if (speed.is_array() && (speed.empty() || speed.size() > 2))
    throw std::invalid_argument("speed: expected 1 or 2 speed stages (seed 1 Fig. 17: load out, load in), got " +
                                std::to_string(speed.size()));
  const json stages = speed.is_array() ? speed : json::array({speed});
  for (std::size_t i = 0; i < stages.size(); ++i) {
    const std::string name = speed.is_array() ? "speed[" + std::to_string(i) + "]" : "speed";
    const selection_rule rule = select_of(stages[i], name);
    c.speed.push_back({stage_request(j, stages[i], name, "speed", rule), rule});
  }
  if (c.speed.size() == 2 && c.speed[0].request.load_connected == c.speed[1].request.load_connected)
    throw std::invalid_argument("speed[1].load_connected: two speed stages are load out and load in: expected " +
                                std::string(c.speed[0].request.load_connected ? "false" : "true") + ", got " +
                                (c.speed[1].request.load_connected ? "true" : "false"));
  auto needs_steps = [](const campaign_request& r, const selection_rule& rule, const std::string& stage) {
    if (rule.rule == selection_rule::kind::fastest_within_overshoot && !r.validate)
      throw std::invalid_argument(stage + ".validate: the fastest_within_overshoot rule chooses by the measured step: "
                                  "expected true, got false");
  };
  if (j.contains("prepare")) c.prepare = preparation_request::from_json(j.at("prepare"), "prepare");
  if (c.prepare.resolver_alignment && c.prepare.resolver_alignment->current_a > c.current.current_limit_a)
    throw std::invalid_argument(fmt::format(
        "prepare.resolver_alignment.current_a: expected at most the current limit (current_limit_a = {:g} A), got {:g}",
        c.current.current_limit_a, c.prepare.resolver_alignment->current_a));
  needs_steps(c.current, c.current_select, "current");
  for (const auto& s : c.speed) needs_steps(s.request, s.select, "speed");
  return c;
}

json cascade_request::to_json() const {
  auto stage = [](const campaign_request& r, const selection_rule& rule) {
    json s = r.to_json();
    for (const char* k : {"rig_id", "loop", "preset", "inner_kp", "inner_ki", "delay_search"}) s.erase(k);
    s["select"] = rule.to_json();
    return s;
  };
  json speeds = json::array();
  for (const auto& s : speed) speeds.push_back(stage(s.request, s.select));
  json j{{"rig_id", rig_id}, {"loop", "cascade"}, {"current", stage(current, current_select)}, {"speed", speeds}};
  if (!preset.empty()) j["preset"] = preset;
  if (!prepare.empty()) j["prepare"] = prepare.to_json();
  return j;
}

std::vector<const campaign_request*> cascade_request::stage_requests() const {
  std::vector<const campaign_request*> out{&current};
  for (const auto& s : speed) out.push_back(&s.request);
  return out;
}

std::string cascade_stage::key(const std::vector<cascade_stage>& stages) const {
  if (loop != "speed") return loop;
  int speeds = 0;
  for (const auto& s : stages) speeds += s.loop == "speed";
  return speeds == 2 && request.load_connected ? "speed_load_connected" : "speed";
}

cascade_outcome run_cascade(const cascade_request& request, const rig_endpoint& at, store::run_store* store,
                            const campaign_observer& observer, const std::atomic<bool>& stop,
                            const std::vector<std::string>& rig_ids, const std::string& cascade_id,
                            const cascade_resume* resume) {
  const std::vector<std::string> rigs = rig_ids.empty() ? std::vector<std::string>{request.rig_id} : rig_ids;
  const auto t0 = std::chrono::steady_clock::now();
  cascade_outcome out;
  out.status = "finished";
  std::vector<std::pair<campaign_request, const selection_rule*>> plan;
  for (const char* loop : {"current_d", "current_q"}) {
    plan.emplace_back(request.current, &request.current_select);
    plan.back().first.loop = loop;
  }
  for (const auto& s : request.speed) plan.emplace_back(s.request, &s.select);
  std::optional<chosen_design> current_q;  // the speed stages' inner loop
  // A preparation step on every rig; false (the cascade ended, with its reason) when one did not finish.
  int steps = 0;
  auto prepared = [&](const std::string& step, auto run) {
    for (const auto& rig : rigs) {
      ++steps;
      const std::string id = cascade_id.empty() ? std::string() : cascade_id + "-prep" + std::to_string(steps);
      preparation_outcome p = run(rig, id);
      const bool ok = p.status == "finished";
      if (!ok) {
        out.status = p.status;
        out.error = "prepare." + step + ": " + (p.error.empty() ? p.status : p.error);
      }
      out.preparation.emplace_back(rig, std::move(p));
      if (!ok) return false;
    }
    return true;
  };
  const campaign_request& common = request.current;
  if (request.prepare.current_offset_samples &&
      !prepared("current_offsets", [&](const std::string& rig, const std::string& id) {
        return calibrate_current_offsets(rig, *request.prepare.current_offset_samples, common.current_limit_a,
                                         common.voltage_limit_v, at, store, observer, stop, id);
      })) {
    out.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  }
  bool aligned = false;  // the resolver alignment runs once, before the first speed stage
  for (auto& [req, rule] : plan) {
    if (req.loop == "speed" && current_q && request.prepare.resolver_alignment && !aligned) {
      aligned = true;
      if (!prepared("resolver_alignment", [&](const std::string& rig, const std::string& id) {
            return align_resolver(rig, *request.prepare.resolver_alignment, current_q->design.gains,
                                  req.current_limit_a, req.voltage_limit_v, at, store, observer, stop, id);
          }))
        break;
    }
    cascade_stage stage;
    stage.loop = req.loop;
    stage.request = req;
    stage.select = *rule;
    if (stage.loop == "speed") {
      // Seed 1 section 3.2: the speed loop is tuned with the chosen current design closed.
      stage.request.inner_kp = current_q->design.gains.kp;
      stage.request.inner_ki = current_q->design.gains.ki;
    }
    const int k = static_cast<int>(out.stages.size()) + 1;
    const campaign_resume* continued = nullptr;  // this stage's run, begun before an interruption
    if (resume)
      if (const auto it = resume->stages.find(k); it != resume->stages.end()) continued = &it->second;
    if (!cascade_id.empty() && rigs.size() == 1)
      stage.outcome = run_campaign(stage.request, at, store, observer, stop, cascade_id + "-" + std::to_string(k),
                                   continued);
    else
      stage.outcome = run_campaign_on_rigs(stage.request, rigs, at, store, observer, stop);
    if (stage.outcome.status == "finished") {
      stage.chosen = choose_design(stage.outcome.designs, *rule, stage.why_none,
                                   stage.outcome.delay_search ? &*stage.outcome.delay_search : nullptr);
      if (!stage.chosen) {
        out.status = "failed";
        out.error = stage.loop + ": no design chosen: " + stage.why_none;
      }
    } else {
      out.status = stage.outcome.status;
      out.error = stage.loop + ": " + (stage.outcome.error.empty() ? stage.outcome.status : stage.outcome.error);
    }
    if (stage.loop == "current_q") current_q = stage.chosen;
    out.stages.push_back(std::move(stage));
    if (out.status != "finished") break;
  }
  out.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::string cascade_of_campaign(const store::run_store& store, const std::string& campaign_id) {
  const auto dash = campaign_id.rfind('-');
  if (dash == std::string::npos || dash == 0) return {};
  std::string k = campaign_id.substr(dash + 1);
  if (k.rfind("prep", 0) == 0) k.erase(0, 4);
  if (k.empty() || k.find_first_not_of("0123456789") != std::string::npos) return {};
  const std::string id = campaign_id.substr(0, dash);
  return store.find_cascade(id) ? id : std::string();
}

selection_rule stored_run_rule(const store::run_store& store, const nlohmann::json& run_details) {
  try {
    const std::string campaign_id = run_details.at("run").at("campaign_id").get<std::string>();
    if (const std::string cascade = cascade_of_campaign(store, campaign_id); !cascade.empty()) {
      const std::string k = campaign_id.substr(cascade.size() + 1);
      if (k.rfind("prep", 0) != 0) {
        const cascade_request request = cascade_request::from_json(store.find_cascade(cascade)->request);
        const std::size_t stage = std::stoul(k);  // 1, 2: the current loops; 3, ...: the speed stages
        if (stage == 1 || stage == 2) return request.current_select;
        if (stage >= 3 && stage - 3 < request.speed.size()) return request.speed[stage - 3].select;
      }
    }
    return single_loop_rule(campaign_request::from_json(run_details.at("request")));
  } catch (const std::exception&) {
    return selection_rule{};  // a request of an older store: the default
  }
}

}  // namespace relayrig::rig
