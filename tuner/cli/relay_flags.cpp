#include "tuner/cli/relay_flags.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "control/delay_line.hpp"
#include "tuner/discrete_plant.hpp"

namespace relayrig::tuner::cli {
namespace {
std::string shown(double x) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}
}  // namespace

double parse_number(const std::string& flag, const std::string& text) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(begin, &end);
  if (text.empty() || end == begin || *end != '\0' || errno == ERANGE || !std::isfinite(x))
    throw bad_input(flag, "expected a finite number, got '" + text + "'");
  return x;
}

int parse_whole(const std::string& flag, double x) {
  if (x < 0.0 || x != std::floor(x) || x > 1e9)
    throw bad_input(flag, "expected a whole number >= 0, got " + shown(x));
  return static_cast<int>(x);
}

int parse_delay_samples(const std::string& flag, double x) {
  const int m = parse_whole(flag, x);
  if (!control::delay_line::fits(m))
    throw bad_input(flag, "expected a delay of 0.." + std::to_string(control::kMaxDelaySamples) + " samples, got " +
                              std::to_string(m));
  return m;
}

void require_relay_plant(const first_order_plant& plant, const relay_experiment_config& config) {
  const zoh_plant zp = discretize_zoh(plant, config.sample_time_s);
  if (!control::delay_line::fits(zp.delay_samples))
    throw bad_input("--dead-time", "expected below " + std::to_string(control::kMaxDelaySamples + 1) +
                                       " sample periods for a simulated relay test, got " +
                                       shown(plant.dead_time_s / config.sample_time_s));
}

void relay_flag_values::add(CLI::App& command, const std::string& flag, const std::string& help,
                            const std::string& type_name) {
  auto& slot = values_[flag];
  command.add_option(flag, slot, help)->type_name(type_name);
}
bool relay_flag_values::given(const std::string& flag) const {
  const auto it = values_.find(flag);
  return it != values_.end() && it->second.has_value();
}
const std::string& relay_flag_values::text(const std::string& flag) const {
  if (!given(flag)) throw bad_input(flag, "required");
  return *values_.at(flag);
}
double relay_flag_values::number(const std::string& flag) const {
  if (!given(flag)) throw bad_input(flag, "required: expected a number");
  return parse_number(flag, *values_.at(flag));
}
double relay_flag_values::number_or(const std::string& flag, double fallback) const {
  return given(flag) ? number(flag) : fallback;
}
double relay_flag_values::positive(const std::string& flag) const { return require_positive(flag, number(flag)); }
double relay_flag_values::non_negative(const std::string& flag) const {
  return require_non_negative(flag, number(flag));
}
double relay_flag_values::phase_margin_deg(const std::string& flag) const {
  const double pm = number(flag);
  if (!(pm > 0.0 && pm < 90.0)) throw bad_input(flag, "expected a phase margin in (0, 90) degrees, got " + shown(pm));
  return pm;
}
int relay_flag_values::whole(const std::string& flag) const { return parse_whole(flag, number(flag)); }
int relay_flag_values::whole_or(const std::string& flag, int fallback) const {
  return given(flag) ? whole(flag) : fallback;
}
std::vector<double> relay_flag_values::numbers(const std::string& flag) const {
  std::vector<double> out;
  std::stringstream list(text(flag));
  std::string item;
  while (std::getline(list, item, ',')) out.push_back(parse_number(flag, item));
  if (out.empty()) throw bad_input(flag, "expected a comma-separated list of numbers");
  return out;
}

void add_relay_loop_flags(CLI::App& cmd, relay_flag_values& f, bool with_delay) {
  f.add(cmd, "--ts", "sample time T_s > 0 [s]");
  f.add(cmd, "--relay", "relay amplitude U > 0 [plant input unit]");
  if (with_delay) f.add(cmd, "--delay-samples", "inserted loop delay M >= 0 [samples]");
  f.add(cmd, "--filter-tc", "loop filter time constant T_f >= 0 [s] (ignored with --filter none)");
  f.add(cmd, "--filter", "loop filter: tustin (default) or none", "tustin|none");
  f.add(cmd, "--max-samples", "give up when not settled after this many samples (default 1000000)");
}

relay_experiment_config relay_loop_config(const relay_flag_values& f, bool with_delay) {
  relay_experiment_config cfg;
  cfg.sample_time_s = f.positive("--ts");
  cfg.relay_amplitude = f.positive("--relay");
  if (with_delay) cfg.loop_delay_samples = parse_delay_samples("--delay-samples", f.number("--delay-samples"));
  const std::string filter = f.given("--filter") ? f.text("--filter") : "tustin";
  if (filter == "tustin") {
    cfg.filter = loop_filter::tustin;
    cfg.filter_tc_s = f.non_negative("--filter-tc");
  } else if (filter == "none") {
    cfg.filter = loop_filter::none;
    cfg.filter_tc_s = 0.0;  // accepted and ignored
  } else {
    throw bad_input("--filter", "expected tustin or none, got '" + filter + "'");
  }
  return cfg;
}

nyquist_estimator estimator_flag(const relay_flag_values& f) {
  const std::string e = f.given("--estimator") ? f.text("--estimator") : "fourier";
  if (e == "df") return nyquist_estimator::describing_function;
  if (e == "fourier") return nyquist_estimator::fourier;
  throw bad_input("--estimator", "expected df or fourier, got '" + e + "'");
}

relay_settle_rule settle_rule_flag(const relay_flag_values& f) {
  relay_settle_rule rule;
  if (f.given("--max-samples")) {
    const int m = f.whole("--max-samples");
    if (m < 1) throw bad_input("--max-samples", "expected a whole number >= 1");
    rule.max_samples = static_cast<std::size_t>(m);
  }
  return rule;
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
  return "margin unreachable: a PI reaches " + shown(pm_deg) + " deg only from a plant phase in (" +
         shown(d.phase_min_rad) + ", " + shown(d.phase_max_rad) + ") rad; the identified point has " +
         shown(point.phase_rad) + " rad at " + shown(point.omega_rad_s) + " rad/s";
}

}  // namespace relayrig::tuner::cli
