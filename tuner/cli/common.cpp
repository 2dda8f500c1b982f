#include "tuner/cli/common.hpp"

#include <fmt/core.h>

#include <cmath>

namespace relayrig::tuner::cli {

void add_plant_flags(CLI::App& command, plant_flags& f) {
  command.add_option("--k", f.k, "P(s) = K/(s+P): gain K [unit/s]")->check(finite_number());
  command.add_option("--p", f.p, "P(s) = K/(s+P): pole P >= 0 [1/s]")->check(non_negative_number());
  command.add_option("--km", f.km, "P(s) = KM/(TM s+1): static gain KM")->check(finite_number());
  command.add_option("--tm", f.tm, "P(s) = KM/(TM s+1): time constant TM > 0 [s]")->check(positive_number());
  command.add_option("--dead-time", f.dead_time_s, "dead time H >= 0 multiplying by e^{-Hs} [s]")
      ->check(non_negative_number())
      ->capture_default_str();
}

first_order_plant plant_flags::plant(bool dead_time_required) const {
  const bool kp_form = k || p;
  const bool km_form = km || tm;
  if (kp_form && km_form) throw usage_error("--k/--p and --km/--tm", "give one plant form, not both");
  if (dead_time_required && dead_time_s == 0.0)
    throw usage_error("--dead-time", "expected a dead time > 0 for this design");
  if (kp_form) {
    if (!k) throw usage_error("--k", "required with --p");
    if (!p) throw usage_error("--p", "required with --k");
    if (*k == 0.0) throw usage_error("--k", "expected a non-zero gain");
    return {*k, *p, dead_time_s};
  }
  if (km_form) {
    if (!km) throw usage_error("--km", "required with --tm");
    if (!tm) throw usage_error("--tm", "required with --km");
    if (*km == 0.0) throw usage_error("--km", "expected a non-zero gain");
    return first_order_plant::from_gain_and_time_constant(*km, *tm, dead_time_s);
  }
  throw usage_error("plant", "give --k K --p P or --km KM --tm TM");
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
  fmt::print("{}\n", object.dump(2));
}

}  // namespace relayrig::tuner::cli
