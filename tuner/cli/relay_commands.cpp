// Seed 1 subcommands: relay-design, relay-sim, grid, target, fit, analyze
// (README, "tuner"). reproduce seed1-* lives in relay_reproduce.cpp.
#include <fmt/os.h>

#include <cmath>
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

// The flags of one relay subcommand, typed; each command uses the ones it registers.
struct relay_command_state {
  plant_flags plant;
  relay_loop_flags loop;
  std::string estimator = "fourier";
  std::optional<double> phase_margin_deg;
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

// "achieved" as the CLI contract defines it (docs/tuner-cli.md): the loop seen
// as continuous with the ZOH's T_s/2 (equivalent_phase_margin_deg); beside it
// the campaign's meaning, the exact sampled loop of the firmware's Tustin PI
// (tuner/true_loop.hpp), which the design row carries.
nlohmann::json achieved_json(const relay_design_row& row, const relay_identification& id,
                             const first_order_plant& plant) {
  const double ts = id.config.sample_time_s, w = id.experiment.omega_rad_s;
  return {{"phase_margin_deg", number_or_null(equivalent_phase_margin_deg(row.design.gains, plant, ts, w))},
          {"bandwidth", number_or_null(equivalent_bandwidth_rad_s(row.design.gains, plant, ts, w))},
          {"sampled_phase_margin_deg", number_or_null(row.achieved_phase_margin_deg)},
          {"sampled_bandwidth", number_or_null(row.achieved_bandwidth_rad_s)}};
}

// A baseline's phase margin on the exact sampled loop, as a campaign's designs are scored.
std::optional<double> sampled_phase_margin_deg(const pi_gains& g, const first_order_plant& plant, double ts) {
  return sampled_plant_loop(plant, ts).score(g, 1.0, false, false).achieved_phase_margin_deg();
}

void add_phase_margin_flag(CLI::App& cmd, std::optional<double>& pm, bool required = true) {
  cmd.add_option("--phase-margin", pm, "requested phase margin [deg], in (0, 90)")
      ->check(phase_margin_deg())
      ->required(required);
}

void write_relay_csv(const std::string& path, const relay_record& rec) {
  std::optional<fmt::ostream> file;
  try {
    file.emplace(fmt::output_file(path));
  } catch (const std::system_error&) {
    throw usage_error("--record", "expected a writable path, got '" + path + "'");
  }
  file->print("step,relay_output,relay_input,loop_input,loop_output\n");
  for (std::size_t i = 0; i < rec.relay_output.size(); ++i)
    file->print("{},{:.17g},{:.17g},{:.17g},{:.17g}\n", i, rec.relay_output[i], rec.relay_input[i], rec.relay_output[i],
                rec.plant_output[i]);
}

void add_relay_design(CLI::App& app) {
  struct flags {
    double omega_rad_s = 0.0, amplitude = 0.0, relay_amplitude = 0.0, delay_s = 0.0, filter_tc_s = 0.0;
    std::optional<double> phase_margin_deg;
  };
  auto st = std::make_shared<flags>();
  auto* cmd = app.add_subcommand("relay-design", "PI from a relay test's omega and relay-input peak (seed 1 eqs. 13, 16, 17)");
  cmd->add_option("--omega", st->omega_rad_s, "oscillation frequency [rad/s]")->required()->check(positive_number());
  cmd->add_option("--amplitude", st->amplitude, "peak a of the relay input (after delay and filter)")
      ->required()
      ->check(positive_number());
  cmd->add_option("--relay", st->relay_amplitude, "relay amplitude U")->required()->check(positive_number());
  cmd->add_option("--delay", st->delay_s, "inserted delay tau [s]")->required()->check(non_negative_number());
  cmd->add_option("--filter-tc", st->filter_tc_s, "filter time constant T_f [s] (0: no filter)")
      ->required()
      ->check(non_negative_number());
  add_phase_margin_flag(*cmd, st->phase_margin_deg);
  cmd->callback([st] {
    const double w = st->omega_rad_s, a = st->amplitude, u = st->relay_amplitude;
    const double tau = st->delay_s, tf = st->filter_tc_s;
    const double pm = *st->phase_margin_deg;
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
  add_relay_loop_flags(*cmd, st->loop, true);
  add_phase_margin_flag(*cmd, st->phase_margin_deg);
  add_estimator_flag(*cmd, st->estimator, "df (seed 1 eq. 13) or fourier (first harmonic)");
  auto record = std::make_shared<std::string>();
  cmd->add_option("--record", *record,
                  "also write the experiment as a CSV for `analyze` (step,relay_output,relay_input,"
                  "loop_input,loop_output) to this path")
      ->type_name("PATH");
  cmd->callback([st, record] {
    const first_order_plant plant = st->plant.plant();
    const relay_experiment_config cfg = st->loop.config();
    require_relay_plant(plant, cfg);
    const double pm = *st->phase_margin_deg;
    const nyquist_estimator est = estimator_of(st->estimator);
    const relay_identification id = identify_by_relay(plant, cfg, st->loop.settle_rule());
    if (!id.experiment.settled) throw no_answer("relay oscillation", id.experiment.failure_reason);
    if (!record->empty()) write_relay_csv(*record, record_relay_experiment(plant, cfg, id.experiment.samples_run));
    const relay_design_row row = design_and_verify(id, est, pm, plant);
    if (!row.design.reachable) throw no_answer("--phase-margin", unreachable_reason(id.point(est), row.design, pm));
    nlohmann::json out = identification_json(id);
    out["estimator"] = estimator_name(est);
    out["nyquist"] = point_json(id.point(est));
    out.update(gains_json(row.design.gains));
    out["achieved"] = achieved_json(row, id, plant);
    out["predicted"] = prediction_json(row.design.gains, plant, "plant (eq. 6 ignores the dead time and sampling)");
    print_json(out);
  });
}

void add_grid(CLI::App& app) {
  auto st = std::make_shared<relay_command_state>();
  auto* cmd = app.add_subcommand("grid", "Relay campaign: delays x phase margins (like seed 1 Tables 1-2)");
  add_plant_flags(*cmd, st->plant);
  add_relay_loop_flags(*cmd, st->loop, false);
  auto delays = std::make_shared<std::vector<int>>();
  auto pms = std::make_shared<std::vector<double>>();
  add_list_option(*cmd, "--delays", *delays, "inserted delays M, comma-separated [samples]")
      ->required()
      ->check(delay_samples());
  add_list_option(*cmd, "--phase-margins", *pms, "phase margins, comma-separated [deg]")
      ->required()
      ->check(phase_margin_deg());
  add_estimator_flag(*cmd, st->estimator, "df or fourier");
  cmd->callback([st, delays, pms] {
    const first_order_plant plant = st->plant.plant();
    const relay_experiment_config cfg = st->loop.config();
    require_relay_plant(plant, cfg);
    const nyquist_estimator est = estimator_of(st->estimator);
    const campaign_table table = run_campaign(plant, cfg, *delays, *pms, est, st->loop.settle_rule());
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
          row["achieved"] = achieved_json(d, pt.identification, plant);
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
  add_relay_loop_flags(*cmd, st->loop, false);
  add_phase_margin_flag(*cmd, st->phase_margin_deg);
  add_estimator_flag(*cmd, st->estimator, "df or fourier");
  struct search {
    double bandwidth_rad_s = 0.0;
    int min_delay_samples = 1, max_delay_samples = 64;
  };
  auto s = std::make_shared<search>();
  cmd->add_option("--bandwidth", s->bandwidth_rad_s, "required closed-loop -3 dB bandwidth [rad/s]")
      ->required()
      ->check(positive_number());
  cmd->add_option("--min-delay-samples", s->min_delay_samples, "shortest delay searched")
      ->check(delay_samples())
      ->capture_default_str();
  cmd->add_option("--max-delay-samples", s->max_delay_samples, "longest delay searched")
      ->check(delay_samples())
      ->capture_default_str();
  cmd->callback([st, s] {
    const first_order_plant plant = st->plant.plant();
    const relay_experiment_config cfg = st->loop.config();
    require_relay_plant(plant, cfg);
    const double pm = *st->phase_margin_deg;
    const double bw = s->bandwidth_rad_s;
    const int lo = s->min_delay_samples, hi = s->max_delay_samples;
    if (hi < lo) throw usage_error("--max-delay-samples", "expected >= --min-delay-samples");
    const auto est = estimator_of(st->estimator);
    const auto r = search_delay_for_bandwidth(plant, cfg, pm, est, bw, lo, hi, st->loop.settle_rule());
    if (!r.found) throw no_answer("--bandwidth", r.failure_reason);
    nlohmann::json probes = nlohmann::json::array();
    for (const auto& p : r.probes)
      probes.push_back({{"delay_samples", p.loop_delay_samples}, {"bandwidth", number_or_null(p.bandwidth_rad_s)}});
    nlohmann::json out = identification_json(r.identification);
    out["delay_samples"] = r.loop_delay_samples;
    out["estimator"] = estimator_name(est);
    out["nyquist"] = point_json(r.identification.point(est));
    out.update(gains_json(r.design.design.gains));
    out["achieved"] = achieved_json(r.design, r.identification, plant);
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
  add_relay_loop_flags(*cmd, st->loop, false, /*required=*/false);
  struct sources {
    std::vector<int> delays;
    std::vector<double> points;
    std::optional<double> tau_c_s;
  };
  auto src = std::make_shared<sources>();
  add_list_option(*cmd, "--delays", src->delays,
                  "inserted delays M for simulated experiments, comma-separated [samples]")
      ->check(delay_samples());
  add_list_option(*cmd, "--points", src->points,
                  "identified points omega,magnitude,phase,omega,magnitude,phase,... [rad/s, -, rad]")
      ->check(finite_number());
  add_estimator_flag(*cmd, st->estimator, "df or fourier, with --delays");
  cmd->add_option("--tau-c", src->tau_c_s, "SIMC closed-loop time constant [s] (default: the fitted dead time)")
      ->check(non_negative_number());
  cmd->callback([st, src] {
    std::vector<nyquist_point> points;
    nlohmann::json out;
    std::optional<first_order_plant> plant;
    double ts = 0.0;
    if (src->points.empty() == src->delays.empty())
      throw usage_error("--points/--delays", "give identified points or a plant with delays, not both or neither");
    if (!src->points.empty()) {
      const auto& v = src->points;
      if (v.size() % 3 != 0 || v.size() < 6)
        throw usage_error("--points", "expected at least 2 triples omega,magnitude,phase");
      for (std::size_t i = 0; i < v.size(); i += 3) {
        if (!(v[i] > 0.0) || !(v[i + 1] > 0.0)) throw usage_error("--points", "expected omega > 0 and magnitude > 0");
        points.push_back({v[i], v[i + 1], v[i + 2]});
      }
    } else {
      plant = st->plant.plant();
      const relay_experiment_config cfg = st->loop.config();
      ts = cfg.sample_time_s;
      const auto est = estimator_of(st->estimator);
      require_relay_plant(*plant, cfg);
      const auto table = run_campaign(*plant, cfg, src->delays, {}, est, st->loop.settle_rule());
      for (const auto& pt : table.points)
        if (pt.identification.experiment.settled) points.push_back(pt.identification.point(est));
      out["estimator"] = estimator_name(est);
      // The classical critical point: a relay test without inserted delay or filter.
      relay_experiment_config critical = cfg;
      critical.loop_delay_samples = 0;
      critical.filter = loop_filter::none;
      const auto crit = identify_by_relay(*plant, critical, st->loop.settle_rule());
      if (crit.experiment.settled) {
        const pi_gains zn = ziegler_nichols_pi(crit.point(est));
        out["ziegler_nichols"] = gains_json(zn);
        out["ziegler_nichols"]["critical_point"] = point_json(crit.point(est));
        out["ziegler_nichols"]["achieved_phase_margin_deg"] =
            number_or_null(sampled_phase_margin_deg(zn, *plant, ts));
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
    const double tau_c = src->tau_c_s.value_or(-1.0);
    if (fit.model.dead_time_s + std::max(0.0, tau_c) > 0.0) {
      const pi_gains simc = simc_pi(fit.model, tau_c);
      out["simc"] = gains_json(simc);
      if (plant)
        out["simc"]["achieved_phase_margin_deg"] =
            number_or_null(sampled_phase_margin_deg(simc, *plant, ts));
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
  if (!in) throw usage_error("--csv", "expected a readable file, got '" + path + "'");
  std::string line;
  if (!std::getline(in, line)) throw usage_error("--csv", "expected a header line");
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
    throw usage_error("--csv", "expected columns relay_output, relay_input and loop_output in the header");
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
        throw usage_error("--csv", "line " + std::to_string(line_no) + ": expected a number, got '" + cell + "'");
      v.push_back(x);
    }
    if (v.size() != names.size())
      throw usage_error("--csv", "line " + std::to_string(line_no) + ": expected " + std::to_string(names.size()) +
                                     " values, got " + std::to_string(v.size()));
    rec.relay_output.push_back(v[static_cast<std::size_t>(cu)]);
    rec.relay_input.push_back(v[static_cast<std::size_t>(cef)]);
    rec.plant_output.push_back(v[static_cast<std::size_t>(cy)]);
    if (cpu >= 0) rec.plant_input.push_back(v[static_cast<std::size_t>(cpu)]);
  }
  return rec;
}

void add_analyze(CLI::App& app) {
  struct flags {
    std::string csv_path;
    relay_analysis_options options;
    int loop_delay_samples = 0;
    std::string estimator = "fourier";
    std::optional<double> phase_margin_deg;
  };
  auto st = std::make_shared<flags>();
  auto& opt = st->options;
  auto* cmd = app.add_subcommand("analyze", "Analyze a recorded relay test (CSV) and design the PI");
  cmd->add_option("--csv", st->csv_path, "recording: header with relay_output, relay_input, loop_output [, loop_input]")
      ->required()
      ->type_name("PATH");
  cmd->add_option("--ts", opt.sample_time_s, "sample time T_s > 0 [s]")->required()->check(positive_number());
  cmd->add_option("--delay-samples", st->loop_delay_samples, "inserted loop delay M [samples] (for eq. 13)")
      ->check(whole_number(0, 1000000000))
      ->capture_default_str();
  cmd->add_option("--filter-tc", opt.filter_tc_s, "loop filter T_f [s] (for eq. 13; 0: none)")
      ->check(non_negative_number())
      ->capture_default_str();
  add_phase_margin_flag(*cmd, st->phase_margin_deg, /*required=*/false);
  cmd->get_option("--phase-margin")->description("requested phase margin [deg], in (0, 90) (optional: design a PI)");
  add_estimator_flag(*cmd, st->estimator, "df or fourier");
  cmd->add_option("--settle-tol", opt.settle_rel_tol, "cycle-to-cycle relative change counted as settled")
      ->check(positive_number())
      ->capture_default_str();
  cmd->add_option("--min-cycles", opt.min_clean_cycles, "settled cycles required")
      ->check(whole_number(1, 1000000000))
      ->capture_default_str();
  cmd->add_option("--max-samples", opt.max_samples, "only the first samples are searched")
      ->check(whole_number(0, 1000000000))
      ->capture_default_str();
  cmd->callback([st] {
    relay_analysis_options opt = st->options;
    opt.loop_delay_s = st->loop_delay_samples * opt.sample_time_s;
    const auto est = estimator_of(st->estimator);
    const bool design = st->phase_margin_deg.has_value();
    const double pm = st->phase_margin_deg.value_or(0.0);
    const relay_analysis a = analyze_relay_record(read_relay_csv(st->csv_path), opt);
    if (a.failure == relay_failure::bad_record) throw usage_error("--csv", a.failure_reason);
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
