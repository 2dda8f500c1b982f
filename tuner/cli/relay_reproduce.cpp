// tuner reproduce seed1-table1|seed1-table2: seed 1's simulation tables (plant
// 500/(s+250), T_s = 80 us, Tustin filter T_f = T_s/0.3) recomputed from
// simulated relay experiments, beside the printed values. The printed numbers
// below are the paper's, copied for comparison only; every "computed" value comes
// from the library. Columns follow the paper's own conventions (see the errata
// lines) so that the reproduction is exact where it can be; the extra columns
// give the corrected design (first-harmonic estimate) and the achieved margins.
#include <fmt/core.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "tuner/campaign.hpp"
#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/relay_seed1_tables.hpp"

namespace relayrig::tuner::cli {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double ts_s = seed1::sample_time_s;
const first_order_plant seed_plant = seed1::plant;

nlohmann::json cell(const nlohmann::json& paper, double computed) {
  nlohmann::json c = {{"paper", paper}, {"computed", number_or_null(computed)}};
  c["diff"] = paper.is_number() && std::isfinite(computed) ? nlohmann::json(computed - paper.get<double>())
                                                          : nlohmann::json(nullptr);
  return c;
}
nlohmann::json cell(const nlohmann::json& paper, const std::optional<double>& computed) {
  return cell(paper, computed ? *computed : std::nan(""));
}

relay_identification seed_experiment(int delay_samples) {
  const auto cfg = seed1::relay_config(delay_samples);
  auto id = identify_by_relay(seed_plant, cfg);
  if (!id.experiment.settled) throw no_answer("relay oscillation", id.experiment.failure_reason);
  return id;
}

// The point as the paper's tables print it: A_omega is 4/pi times eq. 13.
nyquist_point paper_convention(const nyquist_point& df) {
  nyquist_point p = df;
  p.magnitude *= 4.0 / pi;
  return p;
}

// Gains with the paper's "K_i" = 1/T_i, for eq. 6 as the paper evaluated it.
double paper_zeta(const pi_gains& g) {
  pi_gains as_printed = g;
  as_printed.ki = 1.0 / g.ti_s;
  return predict_second_order(as_printed, seed_plant.k, seed_plant.p).zeta;
}

double hz(const std::optional<double>& w) { return w ? *w / (2.0 * pi) : std::nan(""); }

// The columns both tables share: the paper's design recomputed (omega_n, zeta,
// 1/T_i, K_p as the paper evaluated them) and the achieved margins of it and of
// the Fourier design from the same experiment.
void add_design_columns(nlohmann::json& row, const pi_gains& design, const pi_gains& fourier, double omega,
                        double omega_n_hz, double zeta, double ki_printed, double kp) {
  row["omega_n_hz"] = cell(omega_n_hz, hz(equivalent_bandwidth_rad_s(design, seed_plant, ts_s, omega)));
  row["zeta"] = cell(zeta, paper_zeta(design));
  row["Ki_printed"] = cell(ki_printed, 1.0 / design.ti_s);
  row["Kp"] = cell(kp, design.kp);
  row["achieved_pm_deg"] = cell(nullptr, equivalent_phase_margin_deg(design, seed_plant, ts_s, omega));
  row["Kp_fourier"] = cell(nullptr, fourier.kp);
  row["Ki_fourier"] = cell(nullptr, fourier.ki);
  row["achieved_pm_deg_fourier"] = cell(nullptr, equivalent_phase_margin_deg(fourier, seed_plant, ts_s, omega));
}

std::vector<std::string> common_errata() {
  return {
      "the printed K_i column is 1/T_i, not K_p/T_i; computed K_i_printed is 1/T_i and the designs use K_i = K_p/T_i",
      "zeta was computed from eq. 6 with K_i = 1/T_i (as here); with the true K_i = K_p/T_i it is smaller",
      "omega_n is the -3 dB bandwidth of K_p(1 + 1/(T_i s)) 500/(s+250) e^{-s T_s/2} with K_i = K_p/T_i",
      "eq. 19: T_f = T_s/0.3 (lg 0.5 ~ -0.3); eq. 20 is the Tustin filter with numerator (z + 1), pole 0.7391, not p_d = 0.5",
      "the relay amplitude a of eq. 13 is the peak of the relay input (after delay and filter), not of the plant output",
      "eqs. 16-17 are the general design T_i = tan(phi_m - phi - pi/2)/omega, K_p = T_i omega/(A sqrt(1 + (T_i omega)^2)) "
      "with eq. 13 substituted; *_fourier columns use the first-harmonic estimate, exact for the sampled plant",
      "achieved_pm_deg: phase margin of the design on 500/(s+250) e^{-s T_s/2}; the describing-function designs miss "
      "the requested margin, the Fourier designs meet it"};
}

nlohmann::json table1() {
  nlohmann::json rows = nlohmann::json::array();
  double worst_df_phase = 0.0, ratio_min = 1e9, ratio_max = 0.0;
  for (const auto& r : seed1::table1) {
    const int m = static_cast<int>(std::lround(r.tau_us * 1e-6 / ts_s));
    const auto id = seed_experiment(m);
    const auto paper_point = paper_convention(id.describing_function);
    const auto design = design_pi_from_point(paper_point, 60.0 * pi / 180.0).gains;
    const auto fourier = design_pi_from_point(id.fourier, 60.0 * pi / 180.0).gains;
    const double w = id.experiment.omega_rad_s;
    worst_df_phase = std::max(worst_df_phase, std::abs(id.describing_function.phase_rad - id.truth.phase_rad));
    ratio_min = std::min(ratio_min, r.a_omega / id.truth.magnitude);
    ratio_max = std::max(ratio_max, r.a_omega / id.truth.magnitude);
    nlohmann::json row = {
        {"tau_us", cell(r.tau_us, m * std::round(ts_s * 1e9) / 1e3)},
        {"period_samples", cell(1.0 / (r.omega_hz * ts_s), id.experiment.period_samples)},
        {"omega_hz", cell(r.omega_hz, w / (2.0 * pi))},
        {"A_omega", cell(r.a_omega, paper_point.magnitude)},
        {"phi_omega_rad", cell(r.phi_omega_rad, id.describing_function.phase_rad)}};
    add_design_columns(row, design, fourier, w, r.omega_n_hz, r.zeta, r.ki_printed, r.kp);
    rows.push_back(row);
  }
  auto errata = common_errata();
  errata.insert(
      errata.begin(),
      fmt::format("the printed A_omega is 4/pi times eq. 13 (computed A_omega likewise) and {:.2f} to {:.2f} times the "
                  "true gain of the sampled plant at omega",
                  ratio_min, ratio_max));
  errata.insert(
      errata.begin() + 1,
      fmt::format("periods 16..46 samples come from a discrete loop: ZOH plant, no extra dead time, Tustin filter, "
                  "relay from rest; phi_omega is eq. 13's, up to {:.3f} rad from the sampled plant's true phase "
                  "(eq. 13 ignores the ZOH's half sample)",
                  worst_df_phase));
  return {{"columns",
           {"tau_us", "period_samples", "omega_hz", "A_omega", "phi_omega_rad", "omega_n_hz", "zeta", "Ki_printed", "Kp",
            "achieved_pm_deg", "Kp_fourier", "Ki_fourier", "achieved_pm_deg_fourier"}},
          {"rows", rows},
          {"errata", errata}};
}

nlohmann::json table2() {
  const auto id = seed_experiment(seed1::table2_delay_samples);  // tau = 400 us
  const auto paper_point = paper_convention(id.describing_function);
  const double w = id.experiment.omega_rad_s;
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& r : seed1::table2) {
    const double pm = r.phase_margin_deg * pi / 180.0;
    const auto design = design_pi_from_point(paper_point, pm).gains;
    const auto fourier = design_pi_from_point(id.fourier, pm).gains;
    nlohmann::json row = {{"phi_m_deg", cell(r.phase_margin_deg, r.phase_margin_deg)}};
    add_design_columns(row, design, fourier, w, r.omega_n_hz, r.zeta, r.ki_printed, r.kp);
    rows.push_back(row);
  }
  auto errata = common_errata();
  errata.insert(errata.begin(),
                "the point is the tau = 400 us test of Table 1 (32 samples); A_omega as printed is 4/pi times eq. 13");
  errata.insert(errata.begin() + 1,
                "omega_n: the printed values depart from the -3 dB bandwidth by up to several per cent at low phase "
                "margins (see diff); Table 1's agree within 1 %");
  return {{"columns",
           {"phi_m_deg", "omega_n_hz", "zeta", "Ki_printed", "Kp", "achieved_pm_deg", "Kp_fourier", "Ki_fourier",
            "achieved_pm_deg_fourier"}},
          {"rows", rows},
          {"errata", errata}};
}

}  // namespace

nlohmann::json reproduce_seed1(const std::string& table) {
  if (table == "seed1-table1") return table1();
  if (table == "seed1-table2") return table2();
  throw usage_error("table", "expected seed1-table1 or seed1-table2, got '" + table + "'");
}

}  // namespace relayrig::tuner::cli
