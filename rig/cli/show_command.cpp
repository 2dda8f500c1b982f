// rig show: what the dashboard shows of a stored run, for a CI job to keep:
// --json, the document GET /api/runs/<id> serves (dashboard::frames::run_reply
// over the store's run_details); --csv, one row per design with the point it was
// designed on, SI units in the column names (docs/accept.md, "Recordings").
// rig export-gains: one design of a stored run in firmware form (a C header or
// JSON): the PI form and its Tustin discretisation as the firmware runs it, the
// gains with units, T_s, the limits, and where the design came from. A rule
// chooses it by rig/cascade.hpp's choose_design on the run's designs rebuilt by
// rig/stored_run.hpp, exactly as a live cascade chooses.
#include <sys/stat.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>
#include <fmt/core.h>

#include "cli/entry.hpp"
#include "control/pi_controller.hpp"
#include "dashboard/frames.hpp"
#include "rig/cascade.hpp"
#include "rig/cli/commands.hpp"
#include "rig/stored_run.hpp"
#include "store/run_store.hpp"

namespace relayrig::rig::cli {
namespace {

using json = nlohmann::json;
using relayrig::cli::no_answer;
using relayrig::cli::usage_error;

constexpr const char* kDefaultStore = "build/runs.sqlite";

// The run's stored details, or exit 2 naming RUN or --store. A store that is not
// there is not created: these commands only read.
json load_run(const std::string& run_text, const std::string& store_path) {
  const auto id = store::parse_run_id(run_text);
  if (!id) throw usage_error("RUN", "expected a run id (a positive integer, as `rig runs` lists them), got '" + run_text + "'");
  struct stat st {};
  if (::stat(store_path.c_str(), &st) != 0 || !S_ISREG(st.st_mode))
    throw usage_error("--store", "expected a run store (a SQLite file of rig tune --store), got '" + store_path +
                                     "', which is not a file");
  const store::run_store store(store_path);
  auto details = store.run_details(*id);
  if (!details) throw usage_error("RUN", "no run " + run_text + " in " + store_path);
  return std::move(*details);
}

const dashboard::loop_units& units_of(const json& run) {
  const std::string loop = run.value("loop", "");
  const dashboard::loop_units* u = dashboard::units_of_loop(loop);
  if (!u) throw std::runtime_error("run " + std::to_string(run.value("id", 0)) + ": unknown loop '" + loop + "'");
  return *u;
}

// A unit as a column name's suffix: "V/(A·s)" -> "v_per_a_s", "(rad/s)/A" -> "rad_per_s_per_a".
std::string unit_suffix(std::string_view unit) {
  std::string out;
  for (std::size_t i = 0; i < unit.size(); ++i) {
    const char c = unit[i];
    if (c == '/') {
      out += "_per_";
    } else if (c == '(' || c == ')') {
      continue;
    } else if (unit.substr(i, 2) == "\xC2\xB7") {  // the middle dot of a product
      out += '_';
      ++i;
    } else {
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    }
  }
  return out;
}

// ---- rig show --csv

// A CSV field (RFC 4180): numbers as the store's JSON writes them (they read
// back to the same double), text quoted when it holds a comma, quote or newline.
std::string csv_field(const json& v) {
  if (v.is_null()) return "";
  if (!v.is_string()) return v.dump();
  const std::string s = v.get<std::string>();
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (const char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

// The value at a path of keys, or null where the path ends early.
const json& at_or_null(const json& j, const std::vector<const char*>& path) {
  static const json null = nullptr;
  const json* at = &j;
  for (const char* key : path) {
    if (!at->is_object()) return null;
    const auto it = at->find(key);
    if (it == at->end()) return null;
    at = &*it;
  }
  return *at;
}

struct csv_column {
  std::string name;
  // Of the run, the point and the design row (null for a point without designs).
  std::function<json(const json& run, const json& point, const json& row)> value;
};

std::vector<csv_column> csv_columns(const dashboard::loop_units& u) {
  const std::string y = unit_suffix(u.y), plant = unit_suffix(u.plant);
  auto run = [](const char* key) { return [key](const json& r, const json&, const json&) { return at_or_null(r, {key}); }; };
  auto point = [](std::vector<const char*> path) {
    return [path](const json&, const json& p, const json&) { return at_or_null(p, path); };
  };
  auto row = [](std::vector<const char*> path) {
    return [path](const json&, const json&, const json& d) { return at_or_null(d, path); };
  };
  return {
      {"run_id", run("id")},
      {"campaign_id", run("campaign_id")},
      {"rig_id", run("rig_id")},
      {"loop", run("loop")},
      {"plant", run("plant")},
      {"run_status", run("status")},
      {"point_index", point({"index"})},
      {"point_status", point({"status"})},
      {"delay_samples", point({"delay_samples"})},
      {"delay_s",  // the inserted delay tau = M T_s (seed 1 eq. 12)
       [](const json&, const json& p, const json&) -> json {
         const json &m = at_or_null(p, {"delay_samples"}), &ts = at_or_null(p, {"sample_time_s"});
         if (!m.is_number() || !ts.is_number()) return nullptr;
         return m.get<double>() * ts.get<double>();
       }},
      {"sample_time_s", point({"sample_time_s"})},
      {"filter_tc_s", point({"filter_tc_s"})},
      {"period_samples", point({"period_samples"})},
      {"omega_rad_s", point({"omega_rad_s"})},
      {"oscillation_amplitude_" + y, point({"amplitude"})},
      {"fourier_magnitude_" + plant, point({"fourier", "magnitude"})},
      {"fourier_phase_rad", point({"fourier", "phase"})},
      {"df_magnitude_" + plant, point({"df", "magnitude"})},
      {"df_phase_rad", point({"df", "phase"})},
      {"truth_magnitude_" + plant, point({"truth", "magnitude"})},
      {"truth_phase_rad", point({"truth", "phase"})},
      {"phase_margin_deg", row({"phase_margin_deg"})},
      {"design_status",
       [](const json&, const json&, const json& d) -> json {
         if (!d.is_object()) return nullptr;
         return d.contains("status") ? d["status"] : json("designed");
       }},
      {"kp_" + unit_suffix(u.kp), row({"kp"})},
      {"ki_" + unit_suffix(u.ki), row({"ki"})},
      {"ti_s", row({"ti"})},
      {"achieved_phase_margin_deg", row({"achieved_phase_margin_deg"})},
      {"bandwidth_hz", row({"bandwidth_hz"})},
      {"predicted_stable", row({"predicted", "stable"})},
      {"predicted_overshoot_pct", row({"predicted", "overshoot_pct"})},
      {"predicted_rise_time_s", row({"predicted", "rise_time_s"})},
      {"predicted_settling_time_s", row({"predicted", "settling_time_s"})},
      {"step_amplitude_" + y, row({"validation", "step_amplitude"})},
      {"measured_overshoot_pct", row({"validation", "overshoot_pct"})},
      {"measured_rise_time_s", row({"validation", "rise_time_s"})},
      {"measured_settling_time_s", row({"validation", "settling_time_s"})},
      {"measured_final_error_" + y, row({"validation", "final_error"})},
  };
}

std::string run_csv(const json& shown) {
  const json& run = shown.at("run");
  const auto columns = csv_columns(units_of(run));
  std::string out;
  for (std::size_t c = 0; c < columns.size(); ++c) out += (c ? "," : "") + columns[c].name;
  out += "\n";
  auto line = [&](const json& p, const json& d) {
    for (std::size_t c = 0; c < columns.size(); ++c) out += (c ? "," : "") + csv_field(columns[c].value(run, p, d));
    out += "\n";
  };
  for (const auto& p : shown.at("points")) {
    const json& designs = at_or_null(p, {"designs"});
    // A point that was not identified (or not usable) has no designs: one row says why.
    if (!designs.is_array() || designs.empty()) {
      line(p, nullptr);
      continue;
    }
    for (const auto& d : designs) line(p, d);
  }
  return out;
}

// ---- rig export-gains

struct export_flags {
  std::string run;
  std::string store_path = kDefaultStore;
  std::string format;
  std::optional<int> point;
  std::optional<double> phase_margin_deg;
  std::string rule;
  std::optional<double> max_overshoot_pct;
  std::optional<double> bandwidth_hz;
};

struct export_choice {
  stored_design design;
  std::string reason;
  json chosen_by;
};

std::string fmt_number(double x) { return fmt::format("{:.4g}", x); }

// One design as an option of the "choose one" message.
std::string option_text(const stored_design& d, const dashboard::loop_units& u) {
  const auto& s = d.summary;
  std::string t = fmt::format("--point {} --phase-margin {} (delay {} samples, K_p {} {}, K_i {} {}", s.point_index,
                              json(s.phase_margin_deg).dump(), s.delay_samples, fmt_number(s.gains.kp), u.kp,
                              fmt_number(s.gains.ki), u.ki);
  if (s.measured_overshoot_pct) t += ", measured overshoot " + fmt_number(*s.measured_overshoot_pct) + " %";
  if (s.measured_rise_time_s) t += ", rise time " + fmt_number(*s.measured_rise_time_s) + " s";
  if (s.model_bandwidth_rad_s) t += ", model bandwidth " + fmt_number(*s.model_bandwidth_rad_s / (2.0 * std::numbers::pi)) + " Hz";
  return t + ")";
}

// The selection rule of the flags, validated by selection_rule::from_json (its
// messages with the flags' names).
selection_rule rule_of(const export_flags& f) {
  if (f.rule == "fastest_within_overshoot" && f.bandwidth_hz)
    throw usage_error("--bandwidth-hz", "the fastest_within_overshoot rule does not use it (it takes --max-overshoot), "
                                        "got --bandwidth-hz " + json(*f.bandwidth_hz).dump());
  if (f.rule == "target_bandwidth" && f.max_overshoot_pct)
    throw usage_error("--max-overshoot", "the target_bandwidth rule does not use it (it takes --bandwidth-hz), got "
                                         "--max-overshoot " + json(*f.max_overshoot_pct).dump());
  json j{{"rule", f.rule}};
  if (f.max_overshoot_pct) j["max_overshoot_pct"] = *f.max_overshoot_pct;
  if (f.bandwidth_hz) j["bandwidth_hz"] = *f.bandwidth_hz;
  try {
    return selection_rule::from_json(j, "select");
  } catch (const std::invalid_argument& e) {
    std::string what = e.what();
    const std::pair<const char*, const char*> names[] = {{"select.rule", "--rule"},
                                                         {"select.max_overshoot_pct", "--max-overshoot"},
                                                         {"select.bandwidth_hz", "--bandwidth-hz"}};
    for (const auto& [field, flag] : names)
      if (what.rfind(field, 0) == 0) what = flag + what.substr(std::string(field).size());
    const auto colon = what.find(": ");
    throw usage_error(what.substr(0, colon), colon == std::string::npos ? what : what.substr(colon + 2));
  }
}

export_choice choose(const export_flags& f, const std::vector<stored_design>& designs, const json& run,
                     const dashboard::loop_units& u) {
  const std::string run_name = "run " + std::to_string(run.value("id", 0));
  if (designs.empty()) throw no_answer("RUN", run_name + " has no reachable design");
  if (!f.rule.empty()) {
    if (f.point) throw usage_error("--point", "chooses a design by hand: expected it without --rule, got both");
    if (f.phase_margin_deg)
      throw usage_error("--phase-margin", "chooses a design by hand: expected it without --rule, got both");
    const selection_rule rule = rule_of(f);
    std::string why_none;
    const auto chosen = choose_design(summaries_of(designs), rule, why_none);
    if (!chosen) throw no_answer("--rule", run_name + ": " + why_none);
    // choose_design returns a copy of one of the summaries: find its stored row.
    for (const auto& d : designs)
      if (d.summary.point_index == chosen->design.point_index &&
          d.summary.phase_margin_deg == chosen->design.phase_margin_deg && d.summary.gains.kp == chosen->design.gains.kp)
        return {d, chosen->reason, rule.to_json()};
    throw std::logic_error("choose_design chose a design that is not the run's");
  }
  if (f.max_overshoot_pct) throw usage_error("--max-overshoot", "belongs to --rule fastest_within_overshoot, got no --rule");
  if (f.bandwidth_hz) throw usage_error("--bandwidth-hz", "belongs to --rule target_bandwidth, got no --rule");
  // By hand: the designs that --point and --phase-margin leave; exactly one is chosen.
  std::vector<const stored_design*> left;
  for (const auto& d : designs)
    if ((!f.point || d.summary.point_index == *f.point) &&
        (!f.phase_margin_deg || std::abs(d.summary.phase_margin_deg - *f.phase_margin_deg) < 1e-9))
      left.push_back(&d);
  if (left.size() == 1) {
    json by = json::object();
    if (f.point) by["point"] = *f.point;
    if (f.phase_margin_deg) by["phase_margin_deg"] = *f.phase_margin_deg;
    std::string reason = f.point || f.phase_margin_deg ? "asked for: point " + std::to_string(left[0]->summary.point_index) +
                                                             ", phase margin " + json(left[0]->summary.phase_margin_deg).dump() + " deg"
                                                       : "the run's only reachable design";
    return {*left[0], reason, by};
  }
  std::string asked;
  if (f.point) asked += "--point " + std::to_string(*f.point);
  if (f.phase_margin_deg) asked += std::string(asked.empty() ? "" : " ") + "--phase-margin " + json(*f.phase_margin_deg).dump();
  // The options: those the flags left, or every design when they left none.
  const bool none_fit = left.empty();
  if (none_fit)
    for (const auto& d : designs) left.push_back(&d);
  std::string options;
  for (const auto* d : left) options += (options.empty() ? "" : "; ") + option_text(*d, u);
  const std::string flag = f.point ? "--point" : f.phase_margin_deg ? "--phase-margin" : "--point/--rule";
  const std::string has = asked.empty() ? fmt::format("{} has {} designs", run_name, designs.size())
                          : none_fit    ? fmt::format("{} has no design for {}", run_name, asked)
                                        : fmt::format("{} has {} designs for {}", run_name, left.size(), asked);
  throw usage_error(flag, "expected one design, chosen by --point I --phase-margin X, --rule fastest_within_overshoot "
                          "[--max-overshoot P] or --rule target_bandwidth --bandwidth-hz B; got " + has + ": " + options);
}

// Everything the firmware form says, in one JSON document (the C header is written from it).
json export_json(const export_choice& c, const json& details, const dashboard::loop_units& u) {
  const json& run = details.at("run");
  const json request = details.value("request", json()).is_object() ? details.at("request") : json::object();
  const json& p = c.design.point;
  const json& row = c.design.row;
  const std::string loop = run.value("loop", "");
  const bool speed = loop == "speed";
  const double ts = p.at("sample_time_s").get<double>();
  const auto tustin = control::tustin_pi::of(c.design.summary.gains, ts);
  const double current_limit = request.value("current_limit_a", 0.0), voltage_limit = request.value("voltage_limit_v", 0.0);
  json j{{"loop", loop},
         {"run_id", run.at("id")},
         {"campaign_id", run.at("campaign_id")},
         {"rig_id", run.at("rig_id")},
         {"plant", run.at("plant")},
         {"pi",
          {{"form", "parallel"},
           {"law", "u = kp e + ki integral(e) dt, e = reference - measurement (seed 1 eq. 2)"},
           {"discretisation", "tustin"},
           {"firmware", "u[n] = kp e[n] + I[n], I[n] = I[n-1] + ki T_s (e[n] + e[n-1])/2 (control/pi_controller.hpp)"},
           {"anti_windup", "conditional integration: I moves only as far as puts u at its limit, and stays within it"},
           {"u", u.u},
           {"y", u.y}}},
         {"kp", {{"value", c.design.summary.gains.kp}, {"unit", u.kp}}},
         {"ki", {{"value", c.design.summary.gains.ki}, {"unit", u.ki}}},
         {"ti_s", row.value("ti", json(nullptr))},
         {"sample_time_s", ts},
         {"tustin", {{"c0", tustin.c0}, {"c1", tustin.c1}, {"of", "C(z) = (c0 z + c1)/(z - 1), unit of kp"}}},
         {"limits",
          {{"current_limit_a", current_limit},
           {"voltage_limit_v", voltage_limit},
           {"output_limit", speed ? current_limit : voltage_limit},
           {"output_limit_of", speed ? "current_limit_a: the q-axis current reference"
                                     : "voltage_limit_v: each axis's voltage, and the vector within V_dc/sqrt(3)"}}},
         {"point",
          {{"index", p.value("index", 0)},
           {"delay_samples", p.value("delay_samples", 0)},
           {"delay_s", p.value("delay_samples", 0) * ts},
           {"omega_rad_s", p.value("omega_rad_s", json(nullptr))},
           {"period_samples", p.value("period_samples", json(nullptr))},
           {"estimator", request.value("estimator", "fourier")}}},
         {"phase_margin_deg",
          {{"requested", c.design.summary.phase_margin_deg},
           {"achieved", row.value("achieved_phase_margin_deg", json(nullptr))},
           {"achieved_of", "the firmware's Tustin PI on the plant's true sampled loop (ground truth)"}}},
         {"chosen_by", c.chosen_by},
         {"reason", c.reason}};
  if (const auto& v = row.value("validation", json()); v.is_object())
    j["measured"] = {{"overshoot_pct", v.value("overshoot_pct", json(nullptr))},
                     {"rise_time_s", v.value("rise_time_s", json(nullptr))},
                     {"settling_time_s", v.value("settling_time_s", json(nullptr))}};
  if (c.design.summary.model_bandwidth_rad_s)
    j["model_bandwidth_hz"] = *c.design.summary.model_bandwidth_rad_s / (2.0 * std::numbers::pi);
  if (speed)
    j["inner"] = {{"kp", request.value("inner_kp", json(nullptr))},
                  {"ki", request.value("inner_ki", json(nullptr))},
                  {"unit_kp", "V/A"},
                  {"unit_ki", "V/(A·s)"},
                  {"of", "the current loop's gains closed while the speed loop was tuned"},
                  {"speed_rad_s", request.value("speed_rad_s", json(nullptr))},
                  {"load_connected", request.value("load_connected", false)}};
  return j;
}

// Text fit for a C comment (no "*/", ASCII for any firmware tool chain).
std::string c_comment(std::string s) {
  for (std::size_t at; (at = s.find("*/")) != std::string::npos;) s.replace(at, 2, "* /");
  for (std::size_t at; (at = s.find("\xC2\xB7")) != std::string::npos;) s.replace(at, 2, "*");
  return s;
}

std::string c_string(const std::string& s) {
  std::string q = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

// A double literal that reads back to the same double (nlohmann writes the
// shortest such digits); always with a '.' or an exponent, so C reads a double.
std::string c_double(const json& v) {
  std::string s = v.dump();
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string c_header(const json& e) {
  const std::string loop = e.at("loop");
  std::string up;
  for (const char c : loop) up += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  const std::string pre = "RELAYRIG_" + up + "_";
  const json& pt = e.at("point");
  const json& pm = e.at("phase_margin_deg");
  auto number_or_dash = [](const json& v) { return v.is_number() ? fmt_number(v.get<double>()) : std::string("-"); };
  std::string h;
  h += fmt::format("/* RelayRig gains of the {} loop: run {}, campaign {}, rig {}, plant {}.\n", loop,
                   e.at("run_id").get<std::int64_t>(), c_comment(e.at("campaign_id")), c_comment(e.at("rig_id")),
                   c_comment(e.at("plant")));
  h += " * Written by rig export-gains; the values read back to the stored doubles.\n *\n";
  h += " * PI, parallel form (seed 1 eq. 2): u = KP e + KI * integral of e dt, e = reference - measurement,\n";
  h += fmt::format(" * u in {}, e in {}. Tustin, as the RelayRig firmware runs it (control/pi_controller.hpp):\n",
                   c_comment(e["pi"]["u"]), c_comment(e["pi"]["y"]));
  h += " *   u[n] = KP e[n] + I[n],  I[n] = I[n-1] + KI TS_S (e[n] + e[n-1]) / 2,\n";
  h += " *   |u| <= OUTPUT_LIMIT, anti-windup by conditional integration (I moves only as far as puts u\n";
  h += " *   at the limit, and stays within it); unsaturated: C(z) = (TUSTIN_C0 z + TUSTIN_C1) / (z - 1).\n *\n";
  h += fmt::format(" * Identified point {}: inserted delay {} samples ({} s), omega {} rad/s, {} estimate.\n",
                   pt.at("index").get<int>(), pt.at("delay_samples").get<int>(), number_or_dash(pt.at("delay_s")),
                   number_or_dash(pt.at("omega_rad_s")), c_comment(pt.at("estimator")));
  h += fmt::format(" * Phase margin: requested {} deg, achieved {} deg (on the plant's true sampled loop).\n",
                   number_or_dash(pm.at("requested")), number_or_dash(pm.at("achieved")));
  h += " * Chosen: " + c_comment(e.at("reason")) + ".\n */\n";
  h += "#ifndef " + pre + "GAINS_H\n#define " + pre + "GAINS_H\n\n";
  auto define = [&](const std::string& name, const std::string& value, const std::string& comment) {
    h += fmt::format("#define {}{} {} /* {} */\n", pre, name, value, c_comment(comment));
  };
  define("KP", c_double(e["kp"]["value"]), "[" + e["kp"]["unit"].get<std::string>() + "] proportional gain K_p");
  define("KI", c_double(e["ki"]["value"]), "[" + e["ki"]["unit"].get<std::string>() + "] integral gain K_i");
  define("TS_S", c_double(e.at("sample_time_s")), "[s] sample time T_s of the loop");
  define("TUSTIN_C0", c_double(e["tustin"]["c0"]), "[" + e["kp"]["unit"].get<std::string>() + "] K_p + K_i T_s / 2");
  define("TUSTIN_C1", c_double(e["tustin"]["c1"]), "[" + e["kp"]["unit"].get<std::string>() + "] -K_p + K_i T_s / 2");
  define("OUTPUT_LIMIT", c_double(e["limits"]["output_limit"]),
         "[" + e["pi"]["u"].get<std::string>() + "] |u| limit: " + e["limits"]["output_limit_of"].get<std::string>());
  define("CURRENT_LIMIT_A", c_double(e["limits"]["current_limit_a"]), "[A] current limit of the tuning request");
  define("VOLTAGE_LIMIT_V", c_double(e["limits"]["voltage_limit_v"]), "[V] voltage limit of the tuning request");
  if (e.contains("inner")) {
    const json& in = e["inner"];
    if (in["kp"].is_number()) define("INNER_KP", c_double(in["kp"]), "[V/A] the current loop's K_p it was tuned with");
    if (in["ki"].is_number()) define("INNER_KI", c_double(in["ki"]), "[V/(A*s)] the current loop's K_i it was tuned with");
  }
  define("PHASE_MARGIN_DEG", c_double(pm.at("requested")), "[deg] requested phase margin");
  if (pm.at("achieved").is_number())
    define("ACHIEVED_PHASE_MARGIN_DEG", c_double(pm.at("achieved")), "[deg] achieved on the true sampled loop");
  define("DELAY_SAMPLES", std::to_string(pt.at("delay_samples").get<int>()), "inserted delay of the relay test [samples]");
  if (pt.at("omega_rad_s").is_number())
    define("OMEGA_RAD_S", c_double(pt.at("omega_rad_s")), "[rad/s] frequency of the identified point");
  define("RUN_ID", std::to_string(e.at("run_id").get<std::int64_t>()), "run in the store (rig runs)");
  define("CAMPAIGN_ID", c_string(e.at("campaign_id")), "campaign");
  define("PLANT", c_string(e.at("plant")), "plant the rig reported");
  define("LOOP", c_string(loop), "loop");
  h += "\n#endif /* " + pre + "GAINS_H */\n";
  return h;
}

void run_export(const export_flags& f) {
  const json details = load_run(f.run, f.store_path);
  const json& run = details.at("run");
  if (run.value("status", "") != "finished")
    throw usage_error("RUN", "expected a finished run to take gains from, got run " + f.run + " (" +
                                 run.value("status", "") + ")");
  const dashboard::loop_units& u = units_of(run);
  std::vector<stored_design> designs;
  try {
    designs = stored_designs(details);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("run " + f.run + " in " + f.store_path + ": " + e.what());
  }
  const export_choice c = choose(f, designs, run, u);
  const json e = export_json(c, details, u);
  if (f.format == "json") std::printf("%s\n", e.dump(2).c_str());
  else std::printf("%s", c_header(e).c_str());
}

}  // namespace

void add_show_commands(CLI::App& app) {
  struct show_flags {
    std::string run;
    std::string store_path = kDefaultStore;
    bool csv = false, json = false;
  };
  auto s = std::make_shared<show_flags>();
  auto* show = app.add_subcommand("show", "What the dashboard shows of a stored run: --json, or --csv (a row per design)");
  show->add_option("RUN", s->run, "run id (rig runs)")->required();
  show->add_option("--store", s->store_path, "SQLite file of the runs")->capture_default_str();
  show->add_flag("--csv", s->csv, "one row per design, with its point; SI units in the column names");
  show->add_flag("--json", s->json, "the document GET /api/runs/<id> serves");
  show->callback([s] {
    if (s->csv == s->json)
      throw usage_error("--csv/--json", s->csv ? "one format: expected --csv or --json, got both"
                                               : "a format: expected --csv or --json, got neither");
    const json shown = dashboard::frames::run_reply(load_run(s->run, s->store_path));
    if (s->json) std::printf("%s\n", shown.dump(2).c_str());
    else std::printf("%s", run_csv(shown).c_str());
  });

  auto f = std::make_shared<export_flags>();
  auto* exp = app.add_subcommand("export-gains", "One design of a stored run in firmware form (a C header or JSON)");
  exp->add_option("RUN", f->run, "run id (rig runs)")->required();
  exp->add_option("--store", f->store_path, "SQLite file of the runs")->capture_default_str();
  exp->add_option("--format", f->format, "c-header or json")->required()->check(CLI::IsMember({"c-header", "json"}));
  exp->add_option("--point", f->point, "the design's point (its index in the run)");
  exp->add_option("--phase-margin", f->phase_margin_deg, "the design's requested phase margin [deg]");
  exp->add_option("--rule", f->rule, "choose by a rule, as the cascade does (docs/cascade.md)")
      ->check(CLI::IsMember({"fastest_within_overshoot", "target_bandwidth"}));
  exp->add_option("--max-overshoot", f->max_overshoot_pct, "fastest_within_overshoot: the measured overshoot's bound [%]");
  exp->add_option("--bandwidth-hz", f->bandwidth_hz, "target_bandwidth: the target -3 dB bandwidth [Hz]");
  exp->callback([f] { run_export(*f); });
}

}  // namespace relayrig::rig::cli
