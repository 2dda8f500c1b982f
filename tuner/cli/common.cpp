#include "tuner/cli/common.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

namespace relayrig::tuner::cli {

void add_plant_flags(CLI::App& command, plant_flags& f) {
  command.add_option("--k", f.k, "P(s) = K/(s+P): gain K [unit/s]");
  command.add_option("--p", f.p, "P(s) = K/(s+P): pole P >= 0 [1/s]");
  command.add_option("--km", f.km, "P(s) = KM/(TM s+1): static gain KM");
  command.add_option("--tm", f.tm, "P(s) = KM/(TM s+1): time constant TM > 0 [s]");
  command.add_option("--dead-time", f.dead_time_s, "dead time H >= 0 multiplying by e^{-Hs} [s]");
}

first_order_plant plant_flags::plant(bool dead_time_required) const {
  const bool kp_form = k || p;
  const bool km_form = km || tm;
  if (kp_form && km_form)
    throw bad_input("--k/--p and --km/--tm", "give one plant form, not both");
  require_non_negative("--dead-time", dead_time_s);
  if (dead_time_required && dead_time_s == 0.0)
    throw bad_input("--dead-time", "expected a dead time > 0 for this design");
  if (kp_form) {
    if (!k) throw bad_input("--k", "required with --p");
    if (!p) throw bad_input("--p", "required with --k");
    require_finite("--k", *k);
    if (*k == 0.0) throw bad_input("--k", "expected a non-zero gain");
    require_non_negative("--p", *p);
    return {*k, *p, dead_time_s};
  }
  if (km_form) {
    if (!km) throw bad_input("--km", "required with --tm");
    if (!tm) throw bad_input("--tm", "required with --km");
    require_finite("--km", *km);
    if (*km == 0.0) throw bad_input("--km", "expected a non-zero gain");
    require_positive("--tm", *tm);
    return first_order_plant::from_gain_and_time_constant(*km, *tm, dead_time_s);
  }
  throw bad_input("plant", "give --k K --p P or --km KM --tm TM");
}

nlohmann::json number_or_null(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}
nlohmann::json number_or_null(const std::optional<double>& value) {
  return value ? number_or_null(*value) : nlohmann::json(nullptr);
}

void print_json(const nlohmann::json& object) {
  // nlohmann::json prints the shortest text that reads back to the same double,
  // i.e. full precision, and non-finite numbers as null.
  std::fputs(object.dump(2).c_str(), stdout);
  std::fputc('\n', stdout);
}

static std::string text(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

double require_finite(const std::string& flag, double x) {
  if (!std::isfinite(x)) throw bad_input(flag, "expected a finite number, got " + text(x));
  return x;
}
double require_positive(const std::string& flag, double x) {
  require_finite(flag, x);
  if (!(x > 0.0)) throw bad_input(flag, "expected a value > 0, got " + text(x));
  return x;
}
double require_non_negative(const std::string& flag, double x) {
  require_finite(flag, x);
  if (x < 0.0) throw bad_input(flag, "expected a value >= 0, got " + text(x));
  return x;
}

}  // namespace relayrig::tuner::cli
