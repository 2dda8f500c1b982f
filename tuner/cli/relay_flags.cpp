#include "tuner/cli/relay_flags.hpp"

#include <fmt/core.h>

#include "control/delay_line.hpp"
#include "tuner/discrete_plant.hpp"

namespace relayrig::tuner::cli {

CLI::Validator phase_margin_deg() {
  return finite_number(
      "a phase margin in (0, 90) degrees", [](double pm) { return pm > 0.0 && pm < 90.0; }, "in (0, 90)");
}

CLI::Validator delay_samples() {
  // The range of control::delay_line::fits, the firmware's own test of a delay.
  return whole_number(0, control::kMaxDelaySamples);
}

void require_relay_plant(const first_order_plant& plant, const relay_experiment_config& config) {
  const zoh_plant zp = discretize_zoh(plant, config.sample_time_s);
  if (!control::delay_line::fits(zp.delay_samples))
    throw usage_error("--dead-time",
                      fmt::format("expected below {} sample periods for a simulated relay test, got {:.6g}",
                                  control::kMaxDelaySamples + 1, plant.dead_time_s / config.sample_time_s));
}

void add_relay_loop_flags(CLI::App& cmd, relay_loop_flags& f, bool with_delay, bool required) {
  cmd.add_option("--ts", f.sample_time_s, "sample time T_s > 0 [s]")->check(positive_number())->required(required);
  cmd.add_option("--relay", f.relay_amplitude, "relay amplitude U > 0 [plant input unit]")
      ->check(positive_number())
      ->required(required);
  if (with_delay)
    cmd.add_option("--delay-samples", f.loop_delay_samples, "inserted loop delay M >= 0 [samples]")
        ->check(delay_samples())
        ->required(required);
  cmd.add_option("--filter-tc", f.filter_tc_s, "loop filter time constant T_f >= 0 [s] (ignored with --filter none)")
      ->check(non_negative_number());
  cmd.add_option("--filter", f.filter, "loop filter")->check(CLI::IsMember({"tustin", "none"}))->capture_default_str();
  cmd.add_option("--max-samples", f.max_samples, "give up when not settled after this many samples")
      ->check(whole_number(1, 1000000000))
      ->capture_default_str();
}

relay_experiment_config relay_loop_flags::config() const {
  if (!sample_time_s) throw usage_error("--ts", "required");
  if (!relay_amplitude) throw usage_error("--relay", "required");
  relay_experiment_config cfg;
  cfg.sample_time_s = *sample_time_s;
  cfg.relay_amplitude = *relay_amplitude;
  cfg.loop_delay_samples = loop_delay_samples;
  if (filter == "tustin") {
    if (!filter_tc_s) throw usage_error("--filter-tc", "required with --filter tustin");
    cfg.filter = loop_filter::tustin;
    cfg.filter_tc_s = *filter_tc_s;
  } else {
    cfg.filter = loop_filter::none;
    cfg.filter_tc_s = 0.0;  // accepted and ignored
  }
  return cfg;
}

relay_settle_rule relay_loop_flags::settle_rule() const {
  relay_settle_rule rule;
  rule.max_samples = max_samples;
  return rule;
}

void add_estimator_flag(CLI::App& cmd, std::string& estimator, const std::string& help) {
  cmd.add_option("--estimator", estimator, help)->check(CLI::IsMember({"df", "fourier"}))->capture_default_str();
}

nyquist_estimator estimator_of(const std::string& e) {
  return e == "df" ? nyquist_estimator::describing_function : nyquist_estimator::fourier;
}

nlohmann::json point_json(const nyquist_point& p) { return {{"magnitude", p.magnitude}, {"phase", p.phase_rad}}; }
nlohmann::json gains_json(const pi_gains& g) { return {{"kp", g.kp}, {"ti", g.ti_s}, {"ki", g.ki}}; }
nlohmann::json model_json(const model_fit_result& fit) {
  const auto rl = current_loop_from_model(fit.model);
  return {{"k", fit.model.k},
          {"p", fit.model.p},
          {"dead_time", fit.model.dead_time_s},
          {"points", fit.points},
          {"rms_rel_error", fit.rms_rel_error},
          {"max_rel_error", fit.max_rel_error},
          {"pole_at_bound", fit.pole_at_bound},
          {"current_loop", {{"inductance_h", rl.inductance_h}, {"resistance_ohm", rl.resistance_ohm}}}};
}

std::string unreachable_reason(const nyquist_point& point, const pi_design& d, double pm_deg) {
  return fmt::format(
      "margin unreachable: a PI reaches {:.6g} deg only from a plant phase in ({:.6g}, {:.6g}) rad; the identified "
      "point has {:.6g} rad at {:.6g} rad/s",
      pm_deg, d.phase_min_rad, d.phase_max_rad, point.phase_rad, point.omega_rad_s);
}

}  // namespace relayrig::tuner::cli
