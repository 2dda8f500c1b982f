// Seed 1 subcommands: relay-design, relay-sim, grid, target, fit, analyze
// (README, "tuner"). reproduce seed1-* lives in relay_reproduce.cpp.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <numbers>
#include <sstream>

#include "tuner/baselines.hpp"
#include "tuner/campaign.hpp"
#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"
#include "tuner/cli/relay_flags.hpp"
#include "tuner/model_fit.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/relay_analysis.hpp"
#include "tuner/relay_simulation.hpp"

namespace relayrig::tuner::cli {
namespace {

constexpr double deg = std::numbers::pi / 180.0;

struct relay_command_state {
  relay_flag_values flags;
  plant_flags plant;
};

const char* estimator_name(nyquist_estimator e) { return e == nyquist_estimator::fourier ? "fourier" : "df"; }

nlohmann::json prediction_json(const pi_gains& g, const first_order_plant& model, const char* source) {
  const auto pr = predict_second_order(g, model.k, model.p);
  return {{"model", source},
          {"zeta", number_or_null(pr.zeta)},
          {"omega_n", number_or_null(pr.omega_n_rad_s)},
          {"paper_estimate_rise_time_s", number_or_null(pr.paper_rise_time_s)},
          {"paper_estimate_settling_time_s", number_or_null(pr.paper_settling_time_s)}};
}

nlohmann::json estimator_error_json(const nyquist_point& est, const nyquist_point& truth) {
  return {{"magnitude_rel", est.magnitude / truth.magnitude - 1.0},
          {"phase_rad", std::remainder(est.phase_rad - truth.phase_rad, 2.0 * std::numbers::pi)}};
}

nlohmann::json identification_json(const relay_identification& id) {
  const auto& x = id.experiment;
  return {{"half_period_samples", x.half_period_samples},
          {"period_samples", x.period_samples},
          {"omega", x.omega_rad_s},
          {"amplitude", x.amplitude},
          {"samples_run", x.samples_run},
          {"describing_function", point_json(id.describing_function)},
          {"fourier", point_json(id.fourier)},
          {"true", point_json(id.truth)},
          {"describing_function_error", estimator_error_json(id.describing_function, id.truth)},
          {"fourier_error", estimator_error_json(id.fourier, id.truth)}};
}

nlohmann::json achieved_json(const relay_design_row& row) {
  return {{"phase_margin_deg", number_or_null(row.achieved_phase_margin_deg)},
          {"bandwidth", number_or_null(row.achieved_bandwidth_rad_s)}};
}

std::vector<int> delays_flag(const relay_flag_values& f) {
  std::vector<int> delays;
  for (const double m : f.numbers("--delays")) delays.push_back(parse_delay_samples("--delays", m));
  return delays;
}

void write_relay_csv(const std::string& path, const relay_record& rec) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (!file) throw bad_input("--record", "expected a writable path, got '" + path + "'");
  std::fputs("step,relay_output,relay_input,loop_input,loop_output\n", file);
  for (std::size_t i = 0; i < rec.relay_output.size(); ++i)
    std::fprintf(file, "%zu,%.17g,%.17g,%.17g,%.17g\n", i, rec.relay_output[i], rec.relay_input[i], rec.relay_output[i],
                 rec.plant_output[i]);
  std::fclose(file);
}

void add_relay_design(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand("relay-design", "PI from a relay test's omega and relay-input peak (seed 1 eqs. 13, 16, 17)");
  auto& f = st->flags;
  f.add(*cmd, "--omega", "oscillation frequency [rad/s]");
  f.add(*cmd, "--amplitude", "peak a of the relay input (after delay and filter)");
  f.add(*cmd, "--relay", "relay amplitude U");
  f.add(*cmd, "--delay", "inserted delay tau [s]");
  f.add(*cmd, "--filter-tc", "filter time constant T_f [s] (0: no filter)");
  f.add(*cmd, "--phase-margin", "requested phase margin [deg], in (0, 90)");
  cmd->callback([st] {
    const auto& f = st->flags;
    const double w = f.positive("--omega"), a = f.positive("--amplitude"), u = f.positive("--relay");
    const double tau = f.non_negative("--delay"), tf = f.non_negative("--filter-tc");
    const double pm = f.phase_margin_deg("--phase-margin");
    const nyquist_point point = describing_function_point(w, a, u, tau, tf);  // seed 1 eq. 13
    const pi_design d = design_pi_from_point(point, pm * deg);                // seed 1 eqs. 16-17
    if (!d.reachable) throw no_answer("--phase-margin", unreachable_reason(point, d, pm));
    nlohmann::json out = {{"nyquist", point_json(point)}};
    out.update(gains_json(d.gains));
    print_json(out);
  });
}

void add_relay_sim(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand("relay-sim", "Simulate the sampled relay experiment on a plant and design the PI");
  add_plant_flags(*cmd, st->plant);
  add_relay_loop_flags(*cmd, st->flags, true);
  st->flags.add(*cmd, "--phase-margin", "requested phase margin [deg], in (0, 90)");
  st->flags.add(*cmd, "--estimator", "df (seed 1 eq. 13) or fourier (first harmonic, default)", "df|fourier");
  st->flags.add(*cmd, "--record", "also write the experiment as a CSV for `analyze` (step,relay_output,relay_input,"
                                  "loop_input,loop_output) to this path", "PATH");
  cmd->callback([st] {
    const auto& f = st->flags;
    const first_order_plant plant = st->plant.plant();
    const relay_experiment_config cfg = relay_loop_config(f, true);
    require_relay_plant(plant, cfg);
    const double pm = f.phase_margin_deg("--phase-margin");
    const nyquist_estimator est = estimator_flag(f);
    const relay_identification id = identify_by_relay(plant, cfg, settle_rule_flag(f));
    if (!id.experiment.settled) throw no_answer("relay oscillation", id.experiment.failure_reason);
    if (f.given("--record")) write_relay_csv(f.text("--record"), record_relay_experiment(plant, cfg, id.experiment.samples_run));
    const relay_design_row row = design_and_verify(id, est, pm, plant);
    if (!row.design.reachable) throw no_answer("--phase-margin", unreachable_reason(id.point(est), row.design, pm));
    nlohmann::json out = identification_json(id);
    out["estimator"] = estimator_name(est);
    out["nyquist"] = point_json(id.point(est));
    out.update(gains_json(row.design.gains));
    out["achieved"] = achieved_json(row);
    out["predicted"] = prediction_json(row.design.gains, plant, "plant (eq. 6 ignores the dead time and sampling)");
    print_json(out);
  });
}

void add_grid(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand("grid", "Relay campaign: delays x phase margins (like seed 1 Tables 1-2)");
  add_plant_flags(*cmd, st->plant);
  add_relay_loop_flags(*cmd, st->flags, false);
  st->flags.add(*cmd, "--delays", "inserted delays M, comma-separated [samples]", "LIST");
  st->flags.add(*cmd, "--phase-margins", "phase margins, comma-separated [deg]", "LIST");
  st->flags.add(*cmd, "--estimator", "df or fourier (default)", "df|fourier");
  cmd->callback([st] {
    const auto& f = st->flags;
    const first_order_plant plant = st->plant.plant();
    const relay_experiment_config cfg = relay_loop_config(f, false);
    require_relay_plant(plant, cfg);
    const std::vector<int> delays = delays_flag(f);
    const std::vector<double> pms = f.numbers("--phase-margins");
    for (const double pm : pms)
      if (!(pm > 0.0 && pm < 90.0)) throw bad_input("--phase-margins", "expected phase margins in (0, 90) degrees");
    const nyquist_estimator est = estimator_flag(f);
    const campaign_table table = run_campaign(plant, cfg, delays, pms, est, settle_rule_flag(f));
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& pt : table.points) {
      nlohmann::json experiment = {{"delay_samples", pt.loop_delay_samples},
                                   {"settled", pt.identification.experiment.settled}};
      if (!pt.identification.experiment.settled) {
        experiment["reason"] = pt.identification.experiment.failure_reason;
        rows.push_back(experiment);
        continue;
      }
      experiment.update(identification_json(pt.identification));
      for (const auto& d : pt.designs) {
        nlohmann::json row = experiment;
        row["phase_margin_deg"] = d.phase_margin_deg;
        row["reachable"] = d.design.reachable;
        if (d.design.reachable) {
          row.update(gains_json(d.design.gains));
          row["achieved"] = achieved_json(d);
          if (table.model) row["predicted"] = prediction_json(d.design.gains, table.model->model, "fitted");
        } else {
          row["reason"] = unreachable_reason(pt.identification.point(est), d.design, d.phase_margin_deg);
        }
        rows.push_back(row);
      }
    }
    nlohmann::json out = {{"estimator", estimator_name(est)}, {"rows", rows}};
    out["model"] = table.model ? model_json(*table.model) : nlohmann::json(nullptr);
    print_json(out);
  });
}

void add_target(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand("target", "Find the inserted delay whose design meets a bandwidth (seed 1 step 5)");
  add_plant_flags(*cmd, st->plant);
  add_relay_loop_flags(*cmd, st->flags, false);
  st->flags.add(*cmd, "--phase-margin", "requested phase margin [deg], in (0, 90)");
  st->flags.add(*cmd, "--estimator", "df or fourier (default)", "df|fourier");
  st->flags.add(*cmd, "--bandwidth", "required closed-loop -3 dB bandwidth [rad/s]");
  st->flags.add(*cmd, "--min-delay-samples", "shortest delay searched (default 1)");
  st->flags.add(*cmd, "--max-delay-samples", "longest delay searched (default 64)");
  cmd->callback([st] {
    const auto& f = st->flags;
    const first_order_plant plant = st->plant.plant();
    const relay_experiment_config cfg = relay_loop_config(f, false);
    require_relay_plant(plant, cfg);
    const double pm = f.phase_margin_deg("--phase-margin");
    const double bw = f.positive("--bandwidth");
    auto delay_or = [&](const char* flag, int fallback) {
      return f.given(flag) ? parse_delay_samples(flag, f.number(flag)) : fallback;
    };
    const int lo = delay_or("--min-delay-samples", 1), hi = delay_or("--max-delay-samples", 64);
    if (hi < lo) throw bad_input("--max-delay-samples", "expected >= --min-delay-samples");
    const auto est = estimator_flag(f);
    const auto r = search_delay_for_bandwidth(plant, cfg, pm, est, bw, lo, hi, settle_rule_flag(f));
    if (!r.found) throw no_answer("--bandwidth", r.failure_reason);
    nlohmann::json probes = nlohmann::json::array();
    for (const auto& p : r.probes)
      probes.push_back({{"delay_samples", p.loop_delay_samples}, {"bandwidth", number_or_null(p.bandwidth_rad_s)}});
    nlohmann::json out = identification_json(r.identification);
    out["delay_samples"] = r.loop_delay_samples;
    out["estimator"] = estimator_name(est);
    out["nyquist"] = point_json(r.identification.point(est));
    out.update(gains_json(r.design.design.gains));
    out["achieved"] = achieved_json(r.design);
    out["probes"] = probes;
    out["monotone"] = r.monotone;
    print_json(out);
  });
}

void add_fit(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand(
      "fit", "Fit k e^{-Ls}/(s+p) to identified points (--points) or to relay experiments on a plant (--delays)");
  add_plant_flags(*cmd, st->plant);
  add_relay_loop_flags(*cmd, st->flags, false);
  st->flags.add(*cmd, "--delays", "inserted delays M for simulated experiments, comma-separated [samples]", "LIST");
  st->flags.add(*cmd, "--points", "identified points omega,magnitude,phase,omega,magnitude,phase,... [rad/s, -, rad]", "LIST");
  st->flags.add(*cmd, "--estimator", "df or fourier (default), with --delays", "df|fourier");
  st->flags.add(*cmd, "--tau-c", "SIMC closed-loop time constant [s] (default: the fitted dead time)");
  cmd->callback([st] {
    const auto& f = st->flags;
    std::vector<nyquist_point> points;
    nlohmann::json out;
    std::optional<first_order_plant> plant;
    double ts = 0.0;
    if (f.given("--points") == f.given("--delays"))
      throw bad_input("--points/--delays", "give identified points or a plant with delays, not both or neither");
    if (f.given("--points")) {
      const auto v = f.numbers("--points");
      if (v.size() % 3 != 0 || v.size() < 6)
        throw bad_input("--points", "expected at least 2 triples omega,magnitude,phase");
      for (std::size_t i = 0; i < v.size(); i += 3) {
        if (!(v[i] > 0.0) || !(v[i + 1] > 0.0)) throw bad_input("--points", "expected omega > 0 and magnitude > 0");
        points.push_back({v[i], v[i + 1], v[i + 2]});
      }
    } else {
      plant = st->plant.plant();
      const relay_experiment_config cfg = relay_loop_config(f, false);
      ts = cfg.sample_time_s;
      const auto est = estimator_flag(f);
      require_relay_plant(*plant, cfg);
      const std::vector<int> delays = delays_flag(f);
      const auto table = run_campaign(*plant, cfg, delays, {}, est, settle_rule_flag(f));
      for (const auto& pt : table.points)
        if (pt.identification.experiment.settled) points.push_back(pt.identification.point(est));
      out["estimator"] = estimator_name(est);
      // The classical critical point: a relay test without inserted delay or filter.
      relay_experiment_config critical = cfg;
      critical.loop_delay_samples = 0;
      critical.filter = loop_filter::none;
      const auto crit = identify_by_relay(*plant, critical, settle_rule_flag(f));
      if (crit.experiment.settled) {
        const pi_gains zn = ziegler_nichols_pi(crit.point(est));
        out["ziegler_nichols"] = gains_json(zn);
        out["ziegler_nichols"]["critical_point"] = point_json(crit.point(est));
        out["ziegler_nichols"]["achieved_phase_margin_deg"] =
            number_or_null(achieved_phase_margin_deg(zn, *plant, ts, crit.experiment.omega_rad_s));
      }
    }
    std::vector<double> omegas;
    for (const auto& p : points) omegas.push_back(p.omega_rad_s);
    std::sort(omegas.begin(), omegas.end());
    if (points.size() < 2 || std::unique(omegas.begin(), omegas.end()) - omegas.begin() < 2)
      throw no_answer("points", "expected at least 2 identified points at distinct frequencies");
    const model_fit_result fit = fit_first_order_model(points);
    out["model"] = model_json(fit);
    // The fitted dead time of sampled data includes the ZOH's T_s/2; SIMC designs
    // on it directly (no second T_s/2 is added for the achieved margin).
    const double tau_c = f.given("--tau-c") ? f.non_negative("--tau-c") : -1.0;
    if (fit.model.dead_time_s + std::max(0.0, tau_c) > 0.0) {
      const pi_gains simc = simc_pi(fit.model, tau_c);
      out["simc"] = gains_json(simc);
      if (plant)
        out["simc"]["achieved_phase_margin_deg"] =
            number_or_null(achieved_phase_margin_deg(simc, *plant, ts, omegas.front()));
    } else {
      out["simc"] = nullptr;
    }
    print_json(out);
  });
}

// The CSV of a recorded relay test: a header line naming the columns, then one
// line per sample. Columns used (others, e.g. step, are ignored):
//   relay_output  u[n], the relay's +-U                       (required)
//   relay_input   ef[n], the signal the relay switches on      (required)
//   loop_output   y[n], the plant output (alias plant_output)  (required)
//   loop_input    what reached the plant (alias plant_input; default relay_output)
relay_record read_relay_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw bad_input("--csv", "expected a readable file, got '" + path + "'");
  std::string line;
  if (!std::getline(in, line)) throw bad_input("--csv", "expected a header line");
  std::vector<std::string> names;
  {
    std::stringstream h(line);
    std::string name;
    while (std::getline(h, name, ',')) {
      while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
      while (!name.empty() && name.front() == ' ') name.erase(name.begin());
      names.push_back(name);
    }
  }
  auto column = [&](std::initializer_list<const char*> aliases) -> int {
    for (const char* a : aliases)
      for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i] == a) return static_cast<int>(i);
    return -1;
  };
  const int cu = column({"relay_output"}), cef = column({"relay_input"});
  const int cy = column({"loop_output", "plant_output"}), cpu = column({"loop_input", "plant_input"});
  if (cu < 0 || cef < 0 || cy < 0)
    throw bad_input("--csv", "expected columns relay_output, relay_input and loop_output in the header");
  relay_record rec;
  std::size_t line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line == "\r") continue;
    std::vector<double> v;
    std::stringstream l(line);
    std::string cell;
    while (std::getline(l, cell, ',')) {
      while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
      // NaN and inf are read as numbers here; the analysis rejects them with the sample's index.
      char* end = nullptr;
      const double x = std::strtod(cell.c_str(), &end);
      if (cell.empty() || *end != '\0')
        throw bad_input("--csv", "line " + std::to_string(line_no) + ": expected a number, got '" + cell + "'");
      v.push_back(x);
    }
    if (v.size() != names.size())
      throw bad_input("--csv", "line " + std::to_string(line_no) + ": expected " + std::to_string(names.size()) +
                                   " values, got " + std::to_string(v.size()));
    rec.relay_output.push_back(v[static_cast<std::size_t>(cu)]);
    rec.relay_input.push_back(v[static_cast<std::size_t>(cef)]);
    rec.plant_output.push_back(v[static_cast<std::size_t>(cy)]);
    if (cpu >= 0) rec.plant_input.push_back(v[static_cast<std::size_t>(cpu)]);
  }
  return rec;
}

void add_analyze(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand("analyze", "Analyze a recorded relay test (CSV) and design the PI");
  auto& f = st->flags;
  f.add(*cmd, "--csv", "recording: header with relay_output, relay_input, loop_output [, loop_input]", "PATH");
  f.add(*cmd, "--ts", "sample time T_s > 0 [s]");
  f.add(*cmd, "--delay-samples", "inserted loop delay M [samples] (for eq. 13)");
  f.add(*cmd, "--filter-tc", "loop filter T_f [s] (for eq. 13; 0 or absent: none)");
  f.add(*cmd, "--phase-margin", "requested phase margin [deg] (optional: design a PI)");
  f.add(*cmd, "--estimator", "df or fourier (default)", "df|fourier");
  f.add(*cmd, "--settle-tol", "cycle-to-cycle relative change counted as settled (default 0.02)");
  f.add(*cmd, "--min-cycles", "settled cycles required (default 3)");
  f.add(*cmd, "--max-samples", "only the first samples are searched (default 1000000)");
  cmd->callback([st] {
    const auto& f = st->flags;
    relay_analysis_options opt;
    opt.sample_time_s = f.positive("--ts");
    opt.loop_delay_s = f.whole_or("--delay-samples", 0) * opt.sample_time_s;
    opt.filter_tc_s = f.given("--filter-tc") ? f.non_negative("--filter-tc") : 0.0;
    if (f.given("--settle-tol")) opt.settle_rel_tol = f.positive("--settle-tol");
    opt.min_clean_cycles = f.whole_or("--min-cycles", 3);
    if (opt.min_clean_cycles < 1) throw bad_input("--min-cycles", "expected >= 1");
    opt.max_samples = static_cast<std::size_t>(f.whole_or("--max-samples", 1000000));
    const auto est = estimator_flag(f);
    const bool design = f.given("--phase-margin");
    const double pm = design ? f.phase_margin_deg("--phase-margin") : 0.0;
    const relay_analysis a = analyze_relay_record(read_relay_csv(f.text("--csv")), opt);
    if (a.failure == relay_failure::bad_record) throw bad_input("--csv", a.failure_reason);
    if (!a.ok()) {
      // The analysis names its own subject ("cycles: ...", "oscillation: ...").
      const auto colon = a.failure_reason.find(": ");
      throw no_answer(a.failure_reason.substr(0, colon), a.failure_reason.substr(colon + 2));
    }
    const nyquist_point& chosen = est == nyquist_estimator::fourier ? *a.fourier : *a.describing_function;
    nlohmann::json out = {
        {"period_samples", a.period_samples},
        {"half_period_high_samples", a.half_period_high_samples},
        {"half_period_low_samples", a.half_period_low_samples},
        {"omega", chosen.omega_rad_s},
        {"amplitude", a.amplitude},
        {"bias", a.bias},
        {"relay", a.relay_amplitude},
        {"first_sample", a.first_sample},
        {"span_samples", a.span_samples},
        {"describing_function", point_json(*a.describing_function)},
        {"fourier", point_json(*a.fourier)},
        {"estimator", estimator_name(est)},
        {"nyquist", point_json(chosen)},
        {"quality",
         {{"clean_cycles", a.quality.clean_cycles},
          {"period_spread_rel", a.quality.period_spread_rel},
          {"amplitude_spread_rel", a.quality.amplitude_spread_rel},
          {"fourier_spread_rel", a.quality.fourier_spread_rel},
          {"output_first_harmonic_share", a.quality.output_first_harmonic_share},
          {"chatter_removed", a.quality.chatter_removed}}}};
    if (design) {
      const pi_design d = design_pi_from_point(chosen, pm * deg);
      if (!d.reachable) throw no_answer("--phase-margin", unreachable_reason(chosen, d, pm));
      out.update(gains_json(d.gains));
    }
    print_json(out);
  });
}

}  // namespace

void add_relay_commands(CLI::App& app) {
  add_relay_design(app);
  add_relay_sim(app);
  add_grid(app);
  add_target(app);
  add_fit(app);
  add_analyze(app);
}

}  // namespace relayrig::tuner::cli
