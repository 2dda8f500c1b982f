// Seed 2 subcommands and closed-loop evaluation (README, "tuner"):
// lambertw-pi, smith-pi, evaluate, stability-region, and reproduce seed2-*.
#include <fmt/core.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "tuner/closed_loop.hpp"
#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"
#include "tuner/pole_placement.hpp"
#include "tuner/smith.hpp"
#include "tuner/stability_region.hpp"

namespace relayrig::tuner::cli {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

struct design_command_state {
  plant_flags plant;
  double zeta = 0.0, wn_rad_s = 0.0;  // --zeta, --wn
};

nlohmann::json complex_json(std::complex<double> z) { return nlohmann::json::array({z.real(), z.imag()}); }

nlohmann::json hz_or_null(const std::optional<double>& omega_rad_s) {
  return omega_rad_s ? number_or_null(*omega_rad_s / kTwoPi) : nlohmann::json(nullptr);
}

// --zeta Z --wn W, both > 0.
void add_zeta_wn(CLI::App& cmd, design_command_state& st) {
  cmd.add_option("--zeta", st.zeta, "damping ratio zeta > 0 of the desired poles")
      ->required()
      ->check(positive_number());
  cmd.add_option("--wn", st.wn_rad_s, "natural frequency omega_n > 0 of the desired poles [rad/s]")
      ->required()
      ->check(positive_number());
}

// Where (kp, ki) lies with respect to the PI stabilising set (null where the
// set is not defined: no dead time, negative gain).
nlohmann::json stabilising_set_json(const first_order_plant& plant, double kp, double ki) {
  if (!(plant.dead_time_s > 0.0) || !(plant.k > 0.0)) return nullptr;
  const auto ki_max = ki_upper_bound(plant, kp);
  return {{"ki_max", number_or_null(ki_max ? *ki_max : NAN)}, {"inside", stabilises(plant, kp, ki)}};
}

nlohmann::json evaluation_json(const loop_evaluation& ev, bool smith, bool curves) {
  nlohmann::json out = {
      {"stable", ev.stable},
      {"phase_margin_deg", number_or_null(ev.margins.phase_margin_deg)},
      {"gain_margin_db", number_or_null(ev.margins.gain_margin_db)},
      {"crossover_hz", hz_or_null(ev.margins.crossover_rad_s)},
      {"phase_crossover_hz", hz_or_null(ev.margins.phase_crossover_rad_s)},
      {"bandwidth_hz", hz_or_null(ev.bandwidth_rad_s)},
      {"overshoot_pct", number_or_null(ev.overshoot_pct)},
      {"rise_time_s", number_or_null(ev.rise_time_s)},
      {"settling_time_s", number_or_null(ev.settling_time_s)},
      {"iae", number_or_null(ev.iae)},
      {"ise", number_or_null(ev.ise)},
      {"smith", smith},
      {"integration_step_s", ev.integration_step_s},
  };
  if (!ev.rightmost_roots.empty()) {
    nlohmann::json roots = nlohmann::json::array();
    for (const auto& r : ev.rightmost_roots) roots.push_back(complex_json(r));
    out["rightmost"] = roots;
  }
  if (curves) {
    auto series = [](const time_response& r) {
      return nlohmann::json{{"t_s", r.t_s}, {"y", r.y}, {"u", r.u}};
    };
    out["step"] = series(ev.step);
    out["disturbance"] = series(ev.disturbance);
    std::vector<double> w, re, im, mag_db, phase_deg, closed_db;
    double unwrap = 0.0, prev = 0.0;
    for (std::size_t i = 0; i < ev.frequency.size(); ++i) {
      const auto& f = ev.frequency[i];
      double ph = std::arg(f.open_loop);
      if (i > 0) {
        while (ph + unwrap - prev > std::numbers::pi) unwrap -= kTwoPi;
        while (ph + unwrap - prev < -std::numbers::pi) unwrap += kTwoPi;
      }
      prev = ph + unwrap;
      w.push_back(f.omega_rad_s);
      re.push_back(f.open_loop.real());
      im.push_back(f.open_loop.imag());
      mag_db.push_back(20.0 * std::log10(std::abs(f.open_loop)));
      phase_deg.push_back(prev * 180.0 / std::numbers::pi);
      closed_db.push_back(f.closed_loop_db);
    }
    out["nyquist"] = {{"omega", w}, {"re", re}, {"im", im}};
    out["bode"] = {{"omega", w}, {"magnitude_db", mag_db}, {"phase_deg", phase_deg}, {"closed_loop_db", closed_db}};
  }
  return out;
}

void add_lambertw_pi(CLI::App& app) {
  auto st = std::make_shared<design_command_state>();
  auto* cmd = app.add_subcommand("lambertw-pi",
                                 "PI by dominant pole placement with the matrix Lambert W (seed 2 eqs. 9-13)");
  add_plant_flags(*cmd, st->plant);
  add_zeta_wn(*cmd, *st);
  cmd->callback([st] {
    const auto plant = st->plant.plant(/*dead_time_required=*/true);
    const double zeta = st->zeta, wn = st->wn_rad_s;
    const auto outcome = design_lambert_w_pi(plant, zeta, wn);
    if (!outcome.design) throw no_answer("lambertw-pi", outcome.failure);
    const auto& d = *outcome.design;
    nlohmann::json rightmost = nlohmann::json::array();
    for (const auto& r : d.rightmost) rightmost.push_back(complex_json(r));
    const auto direct = direct_pole_placement(plant, zeta, wn);
    nlohmann::json q = nlohmann::json::array();
    for (int i = 0; i < 2; ++i)
      q.push_back({complex_json(d.lambert_w.q(i, 0)), complex_json(d.lambert_w.q(i, 1))});
    const auto set = stabilising_set_json(plant, d.gains.kp, d.gains.ki);
    nlohmann::json warnings = nlohmann::json::array();
    if (!d.dominant && !d.rightmost.empty()) {
      warnings.push_back(
          fmt::format("the assigned poles are not dominant: a root at {:.6g}{:+.6g}j lies at or right of them",
                      d.rightmost.front().real(), d.rightmost.front().imag()));
    }
    if (set.is_object() && !set["inside"].get<bool>()) warnings.push_back("the gains lie outside the PI stabilising set");
    print_json({{"kp", d.gains.kp},
                {"ki", d.gains.ki},
                {"assigned", complex_json(d.assigned.first)},
                {"assigned_second", complex_json(d.assigned.second)},
                {"rightmost", rightmost},
                {"dominant", d.dominant},
                {"assignment_residual", d.assignment_residual},
                {"lambert_w", {{"branch", d.lambert_w.branch},
                               {"eq12_residual", d.lambert_w.eq12_residual},
                               {"eigen_residual", d.lambert_w.eigen_residual},
                               {"condition", d.lambert_w.condition},
                               {"q", q}}},
                {"direct", {{"kp", direct->kp}, {"ki", direct->ki}, {"agreement", d.gains_agreement}}},
                {"stabilising_set", set},
                {"warnings", warnings}});
  });
}

void add_smith_pi(CLI::App& app) {
  auto st = std::make_shared<design_command_state>();
  auto* cmd = app.add_subcommand("smith-pi", "PI for a Smith predictor with a perfect model (seed 2 eq. 14)");
  add_plant_flags(*cmd, st->plant);
  add_zeta_wn(*cmd, *st);
  cmd->callback([st] {
    const auto plant = st->plant.plant();
    const auto d = design_smith_pi(plant, st->zeta, st->wn_rad_s);
    nlohmann::json warnings = nlohmann::json::array();
    if (d.warning) warnings.push_back(*d.warning);
    print_json({{"kp", d.gains.kp}, {"ki", d.gains.ki}, {"warnings", warnings}});
  });
}

void add_evaluate(CLI::App& app) {
  struct flags {
    plant_flags plant;
    double kp = 0.0, ki = 0.0;
    evaluation_options options;
  };
  auto st = std::make_shared<flags>();
  auto& opt = st->options;
  auto* cmd = app.add_subcommand("evaluate", "Closed-loop evaluation of a PI on the plant (continuous or sampled)");
  add_plant_flags(*cmd, st->plant);
  cmd->add_option("--kp", st->kp, "proportional gain K_p")->required()->check(finite_number());
  cmd->add_option("--ki", st->ki, "integral gain K_i [1/s]")->required()->check(finite_number());
  cmd->add_option("--ts", opt.sample_time_s, "sample time T_s > 0 [s]: sampled-data loop (ZOH plant, Tustin PI)")
      ->check(positive_number());
  cmd->add_option("--horizon", opt.horizon_s, "T > 0 of the step response and of IAE, ISE [s]")
      ->check(positive_number())
      ->capture_default_str();
  cmd->add_option("--disturbance", opt.disturbance_amplitude,
                  "with --curves: step at the plant input (seed 2 Figs. 5-6)")
      ->check(finite_number())
      ->capture_default_str();
  cmd->add_option("--disturbance-time", opt.disturbance_time_s,
                  "with --curves: when the disturbance steps [s] (default: the horizon)")
      ->check(non_negative_number());
  cmd->add_flag("--smith", opt.smith_predictor, "Smith predictor with a perfect model (margins are then null)");
  cmd->add_flag("--curves", opt.curves, "add step, disturbance, nyquist and bode arrays");
  cmd->callback([st] {
    const auto plant = st->plant.plant();
    const double kp = st->kp, ki = st->ki;
    const evaluation_options& opt = st->options;
    if (opt.sample_time_s && *opt.sample_time_s > opt.horizon_s)
      throw usage_error("--ts", "expected a sample time below the horizon");
    const auto ev = evaluate_pi_loop(plant, kp, ki, opt);
    auto out = evaluation_json(ev, opt.smith_predictor, opt.curves);
    // The set is that of the continuous loop without a predictor.
    out["stabilising_set"] =
        (opt.smith_predictor || opt.sample_time_s) ? nlohmann::json(nullptr) : stabilising_set_json(plant, kp, ki);
    print_json(out);
  });
}

void add_stability_region(CLI::App& app) {
  auto st = std::make_shared<design_command_state>();
  auto* cmd = app.add_subcommand("stability-region",
                                 "PI stabilising set (K_p, K_i) of the plant with dead time (D-partition)");
  add_plant_flags(*cmd, st->plant);
  auto points = std::make_shared<int>(201);
  cmd->add_option("--points", *points, "number of boundary points")
      ->check(whole_number(3, 1000000000))
      ->capture_default_str();
  cmd->callback([st, points] {
    const auto plant = st->plant.plant(/*dead_time_required=*/true);
    if (!(plant.k > 0.0)) throw usage_error(st->plant.k ? "--k" : "--km", "expected a positive plant gain");
    const auto region = pi_stabilising_set(plant, *points);
    if (!region) throw no_answer("stability-region", "no stabilising set for this plant");
    nlohmann::json boundary = nlohmann::json::array();
    for (const auto& [kp, ki] : region->boundary) boundary.push_back({kp, ki});
    print_json({{"kp_min", region->kp_min}, {"kp_max", region->kp_max}, {"boundary", boundary}});
  });
}

// ---- reproduce seed2-* -------------------------------------------------------
// The printed values of seed 2 (Gerov and Jovanovic), Tables I-IV, as printed.

const first_order_plant& seed2_plant() {
  static const first_order_plant plant = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);  // K_m, T_m, h
  return plant;
}

nlohmann::json cell(double paper, double computed) {
  return {{"paper", paper}, {"computed", computed}, {"diff", computed - paper}};
}

struct seed2_row {
  double zeta, wn;
  double lambda_re, lambda_im;  // printed, rounded to two digits
  double kp, ki, iae, ise;
};

pi_gains lambert_w_gains(double zeta, double wn) {
  const auto outcome = design_lambert_w_pi(seed2_plant(), zeta, wn);
  if (!outcome.design) throw no_answer("reproduce", outcome.failure);
  return outcome.design->gains;
}

nlohmann::json table_from_rows(const std::vector<seed2_row>& rows, const char* swept) {
  nlohmann::json out;
  out["columns"] = {"zeta", "omega_n", "lambda_re", "lambda_im", "Kp", "Ki", "IAE", "ISE"};
  out["swept"] = swept;
  nlohmann::json json_rows = nlohmann::json::array();
  for (const auto& r : rows) {
    const auto g = lambert_w_gains(r.zeta, r.wn);
    const auto ev = evaluate_pi_loop(seed2_plant(), g.kp, g.ki);
    const auto poles = poles_for(r.zeta, r.wn);
    json_rows.push_back({{"zeta", r.zeta},
                         {"omega_n", r.wn},
                         {"lambda_re", cell(r.lambda_re, poles.first.real())},
                         {"lambda_im", cell(r.lambda_im, poles.first.imag())},
                         {"Kp", cell(r.kp, g.kp)},
                         {"Ki", cell(r.ki, g.ki)},
                         {"IAE", cell(r.iae, *ev.iae)},
                         {"ISE", cell(r.ise, *ev.ise)}});
  }
  out["rows"] = json_rows;
  return out;
}

const char* kMetricErratum =
    "IAE and ISE are integrals of 1 - y over 0-30 s for a unit reference step without the disturbance; computed "
    "with the dead time exact. They come out 0.1-0.3 % below the printed values throughout (tolerance 0.5 %); Table "
    "III's IAE for the same (0.7, 0.4) design is 3.4673, 0.25 % below Table I's 3.476, so the paper's own "
    "simulations differ by that much";
const char* kLambdaNote =
    "lambda is printed to two digits (-0.42 +- 0.43i for -0.42 +- 0.4285i); Table I's first row prints 0.49i for "
    "0.4999i (rounding would give 0.50i)";

nlohmann::json seed2_table1() {
  auto t = table_from_rows({{0.7, 0.7, -0.49, 0.49, 1.8808, 0.7775, 2.804, 1.797},
                            {0.7, 0.6, -0.42, 0.43, 1.6964, 0.7046, 2.913, 1.699},
                            {0.7, 0.5, -0.35, 0.36, 1.4437, 0.5913, 3.091, 1.961},
                            {0.7, 0.4, -0.28, 0.29, 1.1175, 0.4498, 3.476, 2.206}},
                           "omega_n");
  // The Smith predictor's ISE for (0.7, 0.6), which the printed 1.699 matches.
  const auto s = design_smith_pi(seed2_plant(), 0.7, 0.6);
  evaluation_options smith;
  smith.smith_predictor = true;
  const auto ev = evaluate_pi_loop(seed2_plant(), s.gains.kp, s.gains.ki, smith);
  t["errata"] = {
      fmt::format("Table I, omega_n = 0.6: the printed ISE 1.699 is not the Lambert W design's (computed "
                  "{:.4f}); it matches the Smith predictor's ISE for the same zeta, omega_n (computed {:.4f})",
                  t["rows"][1]["ISE"]["computed"].get<double>(), *ev.ise),
      kMetricErratum, kLambdaNote};
  return t;
}

nlohmann::json seed2_table2() {
  auto t = table_from_rows({{0.4, 0.5, -0.20, 0.46, 1.1361, 0.7738, 4.307, 2.359},
                            {0.5, 0.5, -0.25, 0.43, 1.2729, 0.7069, 3.717, 2.153},
                            {0.6, 0.5, -0.30, 0.40, 1.3736, 0.6663, 3.342, 2.032},
                            {0.7, 0.5, -0.35, 0.36, 1.4437, 0.5913, 3.091, 1.961}},
                           "zeta");
  t["errata"] = {"Table II, zeta = 0.6: K_i = 0.6463 (printed 0.6663, a typo); the printed IAE and ISE belong to "
                 "0.6463",
                 kMetricErratum, kLambdaNote};
  return t;
}

struct comparison_row {
  double zeta, wn;
  bool smith;
  double a, b, c, d;  // Table III: Kp, Ki, IAE, ISE; Table IV: Ts, Tr, Mp
};

loop_evaluation evaluate_method(double zeta, double wn, bool smith, pi_gains& gains) {
  if (smith) {
    gains = design_smith_pi(seed2_plant(), zeta, wn).gains;
  } else {
    gains = lambert_w_gains(zeta, wn);
  }
  evaluation_options opt;
  opt.smith_predictor = smith;
  return evaluate_pi_loop(seed2_plant(), gains.kp, gains.ki, opt);
}

nlohmann::json seed2_table3() {
  const std::vector<comparison_row> rows = {{0.85, 0.3, false, 0.869, 0.274, 4.0346, 2.6654},
                                            {0.85, 0.3, true, 1.040, 0.360, 4.0730, 2.6613},
                                            {0.7, 0.4, false, 1.117, 0.450, 3.4673, 2.2059},
                                            {0.7, 0.4, true, 1.240, 0.640, 3.4568, 2.2417}};
  nlohmann::json out;
  out["columns"] = {"zeta", "omega_n", "method", "Kp", "Ki", "IAE", "ISE"};
  nlohmann::json json_rows = nlohmann::json::array();
  for (const auto& r : rows) {
    pi_gains g;
    const auto ev = evaluate_method(r.zeta, r.wn, r.smith, g);
    json_rows.push_back({{"zeta", r.zeta},
                         {"omega_n", r.wn},
                         {"method", r.smith ? "Smith" : "LambertW"},
                         {"Kp", cell(r.a, g.kp)},
                         {"Ki", cell(r.b, g.ki)},
                         {"IAE", cell(r.c, *ev.iae)},
                         {"ISE", cell(r.d, *ev.ise)}});
  }
  out["rows"] = json_rows;
  out["errata"] = {kMetricErratum,
                   "The Smith rows are evaluated with a perfect model: the loop sees the delay-free model, the "
                   "output is the delay-free response delayed by h"};
  return out;
}

nlohmann::json seed2_table4() {
  const std::vector<comparison_row> rows = {{0.85, 0.3, false, 15.6, 5.59, 2.34, 0.0},
                                            {0.85, 0.3, true, 9.60, 5.97, 1.80, 0.0},
                                            {0.7, 0.4, false, 13.9, 3.21, 10.9, 0.0},
                                            {0.7, 0.4, true, 14.1, 3.71, 7.82, 0.0}};
  nlohmann::json out;
  out["columns"] = {"zeta", "omega_n", "method", "Ts", "Tr", "Mp_pct"};
  nlohmann::json json_rows = nlohmann::json::array();
  for (const auto& r : rows) {
    pi_gains g;
    const auto ev = evaluate_method(r.zeta, r.wn, r.smith, g);
    json_rows.push_back({{"zeta", r.zeta},
                         {"omega_n", r.wn},
                         {"method", r.smith ? "Smith" : "LambertW"},
                         {"Ts", cell(r.a, *ev.settling_time_s)},
                         {"Tr", cell(r.b, *ev.rise_time_s)},
                         {"Mp_pct", cell(r.c, *ev.overshoot_pct)}});
  }
  out["rows"] = json_rows;
  out["errata"] = {"Definitions that reproduce the table: settling time = last exit from the 2 % band measured "
                   "from t = 0 (dead time included), rise time 10-90 %, overshoot (max y - 1) 100, unit reference "
                   "step, no disturbance"};
  return out;
}

}  // namespace

void add_design_commands(CLI::App& app) {
  add_lambertw_pi(app);
  add_smith_pi(app);
  add_evaluate(app);
  add_stability_region(app);
}

nlohmann::json reproduce_seed2(const std::string& table) {
  if (table == "seed2-table1") return seed2_table1();
  if (table == "seed2-table2") return seed2_table2();
  if (table == "seed2-table3") return seed2_table3();
  if (table == "seed2-table4") return seed2_table4();
  throw usage_error("table", "expected seed2-table1..seed2-table4, got '" + table + "'");
}

}  // namespace relayrig::tuner::cli
