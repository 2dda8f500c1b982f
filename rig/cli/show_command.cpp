// rig show: what the dashboard shows of a stored run, for a CI job to keep:
// --json, the document GET /api/runs/<id> serves (dashboard::run_view
// over the store's run_details); --csv, one row per design with the point it was
// designed on, SI units in the column names (docs/accept.md, "Recordings").
// rig export-gains: one design of a stored run in firmware form (a C header or
// JSON): the PI form and its Tustin discretisation as the firmware runs it, the
// gains with units, T_s, the limits, and where the design came from. A rule
// chooses it by rig/cascade.hpp's choose_design on the run's designs rebuilt by
// rig/stored_run.hpp, exactly as a live cascade chooses. The firmware form is
// dashboard/gains_export.hpp's, which the dashboard's download serves too.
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
#include "dashboard/design_view.hpp"
#include "dashboard/frames.hpp"
#include "dashboard/gains_export.hpp"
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
// there is not created: these commands only read. `rule` (optional): the rule
// its design was chosen by (rig::stored_run_rule).
json load_run(const std::string& run_text, const std::string& store_path, selection_rule* rule = nullptr) {
  const auto id = store::parse_run_id(run_text);
  if (!id) throw usage_error("RUN", "expected a run id (a positive integer, as `rig runs` lists them), got '" + run_text + "'");
  struct stat st {};
  if (::stat(store_path.c_str(), &st) != 0 || !S_ISREG(st.st_mode))
    throw usage_error("--store", "expected a run store (a SQLite file of rig tune --store), got '" + store_path +
                                     "', which is not a file");
  const store::run_store store(store_path);
  auto details = store.run_details(*id);
  if (!details) throw usage_error("RUN", "no run " + run_text + " in " + store_path);
  if (rule) *rule = stored_run_rule(store, *details);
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

using export_choice = dashboard::gains_choice;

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
  const json e = dashboard::gains_json(c, details, u);
  if (f.format == "json") std::printf("%s\n", e.dump(2).c_str());
  else std::printf("%s", dashboard::gains_c_header(e).c_str());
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
    selection_rule rule;
    json details = load_run(s->run, s->store_path, &rule);
    const json shown = dashboard::run_view(std::move(details), rule);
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
