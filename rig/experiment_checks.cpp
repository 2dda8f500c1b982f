#include "rig/experiment_checks.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace relayrig::rig {
namespace {

std::string text(double x, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << x;
  return s.str();
}

}  // namespace

std::string sensors_of_controller_state(const std::string& state) {
  if (state.rfind("stepping phase", 0) == 0) return "phase";
  if (state.rfind("stepping scalar", 0) == 0) return "scalar";
  return {};
}

double relay_output_limit(const campaign_request& r, const plant_facts& p) {
  if (r.loop == "speed") return r.current_limit_a;
  if (r.loop == "scalar") return r.voltage_limit_v;
  double limit = r.voltage_limit_v;
  if (p.dc_link_v > 0.0) limit = std::min(limit, p.dc_link_v / std::numbers::sqrt3);
  return limit;
}

std::string refusal_on_plant(const campaign_request& r, const plant_facts& p) {
  const std::string plant = "rig '" + r.rig_id + "'" + (p.preset.empty() ? "" : " (" + p.preset + ")");
  if (r.loop == "scalar" && p.drive())
    return "loop: \"scalar\" needs a single-channel plant, but " + plant + " is a " +
           (p.machine.empty() ? std::string("drive") : p.machine + " drive") +
           ": expected current_d, current_q or speed, got \"scalar\"";
  if (r.loop != "scalar" && p.single_channel())
    return "loop: \"" + r.loop + "\" needs a drive, but " + plant +
           " is a single-channel plant: expected \"scalar\", got \"" + r.loop + "\"";
  if (!r.preset.empty() && !p.preset.empty() && r.preset != p.preset)
    return "preset: the request is for \"" + r.preset + "\", but " + plant + " runs another: expected \"" + p.preset +
           "\", got \"" + r.preset + "\"";
  const bool current_loop = r.loop == "current_d" || r.loop == "current_q";
  if (current_loop && p.dc_link_v > 0.0) {
    const double linear_v = p.dc_link_v / std::numbers::sqrt3;
    const double peak = r.relay_amplitude + std::abs(r.relay_bias);
    if (peak > linear_v)
      return "relay_amplitude: expected relay_amplitude + |relay_bias| <= " + text(linear_v) + " V, the inverter's "
             "linear range V_dc/sqrt(3) on the " + text(p.dc_link_v) + " V link of " + plant +
             " (above it the relay is clipped and the point does not describe the plant), got " +
             text(r.relay_amplitude, 17) + (r.relay_bias != 0.0 ? " + |" + text(r.relay_bias, 17) + "|" : "");
  }
  return {};
}

nlohmann::json saturation_check::to_json() const {
  return {{"saturated", saturated()},
          {"max_clamp_rel", max_clamp_rel},
          {"output_first_harmonic_share", output_first_harmonic_share},
          {"half_period_asymmetry", half_period_asymmetry},
          {"output_offset_rel", output_offset_rel},
          {"findings", findings}};
}

saturation_check check_relay_saturation(const tuner::relay_record& rec, const tuner::relay_analysis& an,
                                        double relay_bias) {
  saturation_check c;
  const std::size_t first = an.first_sample, end = std::min(an.first_sample + an.span_samples, rec.plant_output.size());
  const double u = an.relay_amplitude > 0.0 ? an.relay_amplitude : 1.0;
  // Commanded (the relay's output) against applied (the plant input the
  // controller commanded after its limits). A clip inside the inverter itself
  // (a leg at its rail) is not in the record: the first-harmonic share and the
  // symmetry below are what shows it.
  if (rec.plant_input.size() == rec.relay_output.size())
    for (std::size_t i = first; i < end; ++i)
      c.max_clamp_rel = std::max(c.max_clamp_rel, std::abs(rec.relay_output[i] - rec.plant_input[i]) / u);
  c.output_first_harmonic_share = an.quality.output_first_harmonic_share;
  if (an.period_samples > 0.0)
    c.half_period_asymmetry = std::abs(an.half_period_high_samples - an.half_period_low_samples) / an.period_samples;
  if (end > first) {
    const auto [lo, hi] = std::minmax_element(rec.plant_output.begin() + static_cast<std::ptrdiff_t>(first),
                                              rec.plant_output.begin() + static_cast<std::ptrdiff_t>(end));
    if (*hi > *lo) c.output_offset_rel = std::abs(*hi + *lo) / (*hi - *lo);
  }
  if (c.max_clamp_rel > kMaxClampRel)
    c.findings.push_back("applied input differs from the commanded relay output by up to " +
                         text(100.0 * c.max_clamp_rel, 3) + " % of U (the controller clamped it)");
  if (c.output_first_harmonic_share < kMinOutputFirstHarmonicShare)
    c.findings.push_back("output_first_harmonic_share " + text(c.output_first_harmonic_share, 3) + " < " +
                         text(kMinOutputFirstHarmonicShare, 3));
  if (relay_bias == 0.0 && c.half_period_asymmetry > kMaxHalfPeriodAsymmetry)
    c.findings.push_back("half periods differ by " + text(100.0 * c.half_period_asymmetry, 3) +
                         " % of the period without a bias");
  if (relay_bias == 0.0 && c.output_offset_rel > kMaxOutputOffsetRel)
    c.findings.push_back("output oscillates off centre by " + text(100.0 * c.output_offset_rel, 3) +
                         " % of its amplitude without a bias");
  return c;
}

}  // namespace relayrig::rig
