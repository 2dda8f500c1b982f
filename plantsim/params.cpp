#include "plantsim/params.hpp"

#include <cmath>
#include <numbers>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

namespace relayrig::plantsim {
namespace {

std::string show(const nlohmann::json& v) { return v.dump(); }

/// Reads flat keys from one JSON object, remembering which keys were used so
/// that a misspelt key (which would otherwise silently fall back to a default)
/// is reported.
class field_reader {
 public:
  field_reader(const nlohmann::json& j, std::string where) : j_(j), where_(std::move(where)) {
    if (!j_.is_object()) fail("", "a JSON object of flat keys", show(j_));
  }

  [[noreturn]] void fail(const std::string& field, const std::string& expected, const std::string& value) const {
    std::ostringstream os;
    os << where_ << ": " << field << (field.empty() ? "" : ": ") << "expected " << expected;
    if (!value.empty()) os << ", got " << value;
    throw preset_error(os.str());
  }

  bool has(const std::string& key) const { return j_.contains(key); }

  double number(const std::string& key, const char* constraint, const double* fallback) {
    used_.insert(key);
    if (!j_.contains(key)) {
      if (fallback) return *fallback;
      fail(key, std::string("a number ") + constraint + " (the field is missing)", "");
    }
    const auto& v = j_.at(key);
    if (!v.is_number()) fail(key, std::string("a number ") + constraint, show(v));
    const double x = v.get<double>();
    // nlohmann parses 1e999 as inf: a non-finite value is never a parameter.
    if (!std::isfinite(x)) fail(key, std::string("a finite number ") + constraint, "a non-finite value");
    return x;
  }

  double positive(const std::string& key, const double* fallback = nullptr) {
    const double x = number(key, "> 0", fallback);
    if (!(x > 0)) fail(key, "a number > 0", show(j_.value(key, nlohmann::json(x))));
    return x;
  }
  double positive_or(const std::string& key, double fallback) { return positive(key, &fallback); }

  double non_negative(const std::string& key, const double* fallback = nullptr) {
    const double x = number(key, ">= 0", fallback);
    if (x < 0) fail(key, "a number >= 0", show(j_.value(key, nlohmann::json(x))));
    return x;
  }
  double non_negative_or(const std::string& key, double fallback) { return non_negative(key, &fallback); }

  double finite_or(const std::string& key, double fallback) { return number(key, "", &fallback); }

  int integer(const std::string& key, int lo, int hi, const int* fallback = nullptr) {
    used_.insert(key);
    std::ostringstream range;
    range << "an integer in [" << lo << ", " << hi << "]";
    if (!j_.contains(key)) {
      if (fallback) return *fallback;
      fail(key, range.str() + " (the field is missing)", "");
    }
    const auto& v = j_.at(key);
    if (!v.is_number_integer() && !(v.is_number_float() && std::isfinite(v.get<double>()) &&
                                     std::floor(v.get<double>()) == v.get<double>()))
      fail(key, range.str(), show(v));
    const double x = v.get<double>();
    if (x < lo || x > hi) fail(key, range.str(), show(v));
    return static_cast<int>(x);
  }
  int integer_or(const std::string& key, int lo, int hi, int fallback) { return integer(key, lo, hi, &fallback); }

  bool boolean_or(const std::string& key, bool fallback) {
    used_.insert(key);
    if (!j_.contains(key)) return fallback;
    const auto& v = j_.at(key);
    if (!v.is_boolean()) fail(key, "true or false", show(v));
    return v.get<bool>();
  }

  std::string text_or(const std::string& key, const std::string& fallback) {
    used_.insert(key);
    if (!j_.contains(key)) return fallback;
    const auto& v = j_.at(key);
    if (!v.is_string()) fail(key, "a string", show(v));
    return v.get<std::string>();
  }

  std::array<double, 3> triple_or(const std::string& key, double bound) {
    used_.insert(key);
    std::array<double, 3> out{};
    if (!j_.contains(key)) return out;
    const auto& v = j_.at(key);
    std::ostringstream what;
    what << "an array of 3 finite numbers with magnitude < " << bound;
    if (!v.is_array() || v.size() != 3) fail(key, what.str(), show(v));
    for (std::size_t i = 0; i < 3; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()) || std::abs(v[i].get<double>()) >= bound)
        fail(key, what.str(), show(v));
      out[i] = v[i].get<double>();
    }
    return out;
  }

  void reject_unknown() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!used_.count(it.key())) fail(it.key(), "a known preset key (see docs/plantsim.md)", "an unknown key");
  }

 private:
  const nlohmann::json& j_;
  std::string where_;
  std::set<std::string> used_;
};

void read_first_order(field_reader& r, plant_config& c) {
  c.first_order.k = r.positive("k");
  c.first_order.p = r.positive("p");
  c.first_order.dead_time_s = r.non_negative_or("dead_time_s", 0.0);
  // The dead-time line holds whole periods plus one fraction (first_order.hpp).
  if (c.first_order.dead_time_s > 1000 * c.sample_time_s)
    r.fail("dead_time_s", "at most 1000 sample periods", std::to_string(c.first_order.dead_time_s));
  c.inverter.converter_delay_steps = 0;
}

void read_machine(field_reader& r, plant_config& c) {
  auto& m = c.motor;
  m.rs_ohm = r.positive("rs_ohm");
  m.ld_h = r.positive("ld_h");
  m.lq_h = r.positive("lq_h");
  m.flux_wb = r.positive("flux_wb");
  m.pole_pairs = r.integer("pole_pairs", 1, 100);
  m.inertia_kgm2 = r.positive("inertia_kgm2");
  m.friction_nms = r.non_negative("friction_nms");
  m.coulomb_friction_nm = r.non_negative_or("coulomb_friction_nm", 0.0);
  m.coulomb_band_rad_s = r.positive_or("coulomb_band_rad_s", 0.05);
  m.flux_h5_wb = r.finite_or("flux_h5_wb", 0.0);
  m.flux_h7_wb = r.finite_or("flux_h7_wb", 0.0);
  m.cogging_torque_nm = r.non_negative_or("cogging_torque_nm", 0.0);
  m.cogging_order_per_rev = r.integer_or("cogging_order_per_rev", 0, 10000, 0);
  m.cogging_phase_rad = r.finite_or("cogging_phase_rad", 0.0);
  if (m.cogging_torque_nm > 0 && m.cogging_order_per_rev == 0)
    r.fail("cogging_order_per_rev", "an integer >= 1 when cogging_torque_nm > 0", "0");
  if (std::abs(m.flux_h5_wb) + std::abs(m.flux_h7_wb) >= m.flux_wb)
    r.fail("flux_h5_wb", "harmonics smaller in sum than flux_wb", std::to_string(m.flux_h5_wb));

  auto& inv = c.inverter;
  inv.dc_link_v = r.positive("dc_link_v");
  inv.converter_delay_steps = r.integer_or("converter_delay_steps", 0, 1, 1);
  inv.dead_time_s = r.non_negative_or("dead_time_s", 0.0);
  if (inv.dead_time_s >= 0.25 * c.sample_time_s)
    r.fail("dead_time_s", "less than a quarter of sample_time_s", std::to_string(inv.dead_time_s));
  inv.dead_time_band_a = r.positive_or("dead_time_band_a", 0.05);
  inv.dc_link_capacitor = r.boolean_or("dc_link_capacitor", false);
  if (inv.dc_link_capacitor) {
    inv.capacitance_f = r.positive("capacitance_f");
    inv.source_resistance_ohm = r.positive("source_resistance_ohm");
    inv.brake_on_v = r.positive("brake_on_v");
    inv.brake_off_v = r.positive("brake_off_v");
    inv.brake_resistance_ohm = r.positive("brake_resistance_ohm");
    if (!(inv.brake_off_v < inv.brake_on_v))
      r.fail("brake_off_v", "less than brake_on_v (hysteresis)", std::to_string(inv.brake_off_v));
    if (!(inv.brake_off_v > inv.dc_link_v))
      r.fail("brake_off_v", "above dc_link_v (the chopper must not fight the rectifier)",
             std::to_string(inv.brake_off_v));
  }

  auto& s = c.sensors;
  s.current_gain_error = r.triple_or("current_gain_error", 0.5);
  s.current_offset_a = r.triple_or("current_offset_a", 1e6);
  s.current_noise_a = r.non_negative_or("current_noise_a", 0.0);
  s.current_full_scale_a = r.positive("current_full_scale_a");
  s.adc_bits = r.integer_or("adc_bits", 1, 24, 12);
  s.resolver_bits = r.integer_or("resolver_bits", 1, 24, 12);
  s.resolver_noise_rad = r.non_negative_or("resolver_noise_rad", 0.0);
  s.resolver_offset_rad = r.finite_or("resolver_offset_rad", 0.0);
  if (std::abs(s.resolver_offset_rad) > std::numbers::pi)
    r.fail("resolver_offset_rad", "an electrical angle in [-pi, pi]", std::to_string(s.resolver_offset_rad));
  s.dc_link_noise_v = r.non_negative_or("dc_link_noise_v", 0.0);

  auto& pr = c.protection;
  pr.over_current_a = r.positive("over_current_a");
  pr.over_speed_rad_s = r.positive("over_speed_rad_s");
  pr.over_voltage_v = r.positive("over_voltage_v");
  if (!(pr.over_voltage_v > inv.dc_link_v))
    r.fail("over_voltage_v", "above dc_link_v", std::to_string(pr.over_voltage_v));
  pr.under_voltage_v = r.non_negative_or("under_voltage_v", 0.0);
  if (!(pr.under_voltage_v < inv.dc_link_v))
    r.fail("under_voltage_v", "below dc_link_v", std::to_string(pr.under_voltage_v));
  if (inv.dc_link_capacitor && !(inv.brake_on_v < pr.over_voltage_v))
    r.fail("brake_on_v", "below over_voltage_v (the chopper acts before the trip)", std::to_string(inv.brake_on_v));
  if (pr.over_current_a >= s.current_full_scale_a * 2)
    r.fail("over_current_a", "below twice current_full_scale_a", std::to_string(pr.over_current_a));

  auto& l = c.load;
  l.present = r.has("load_ra_ohm") || r.has("load_la_h") || r.has("load_ke_vs_rad") || r.has("load_inertia_kgm2") ||
              r.has("load_resistance_ohm");
  if (l.present) {
    l.ra_ohm = r.positive("load_ra_ohm");
    l.la_h = r.positive("load_la_h");
    l.ke_vs_rad = r.positive("load_ke_vs_rad");
    l.inertia_kgm2 = r.positive("load_inertia_kgm2");
    l.friction_nms = r.non_negative_or("load_friction_nms", 0.0);
    l.resistance_ohm = r.positive("load_resistance_ohm");
    l.connected_at_start = r.boolean_or("load_connected", false);
    const std::string coupling = r.text_or("load_coupling", "rigid");
    if (coupling == "rigid") {
      l.coupling = coupling_kind::rigid;
    } else if (coupling == "compliant") {
      l.coupling = coupling_kind::compliant;
      l.stiffness_nm_rad = r.positive("load_stiffness_nm_rad");
      l.damping_nms_rad = r.non_negative_or("load_damping_nms_rad", 0.0);
    } else {
      r.fail("load_coupling", "\"rigid\" or \"compliant\"", "\"" + coupling + "\"");
    }
    const std::string clutch = r.text_or("load_clutch", "momentum");
    if (clutch == "momentum") l.clutch = clutch_kind::momentum;
    else if (clutch == "equal-speed") l.clutch = clutch_kind::equal_speed;
    else r.fail("load_clutch", "\"momentum\" or \"equal-speed\"", "\"" + clutch + "\"");
    l.clutch_speed_tolerance_rad_s = r.positive_or("load_clutch_speed_tolerance_rad_s", 0.5);
    l.max_speed_rad_s = r.non_negative_or("load_max_speed_rad_s", 0.0);
  }
}

}  // namespace

const char* to_string(machine_kind k) {
  switch (k) {
    case machine_kind::pmsm: return "pmsm";
    case machine_kind::pmfsm: return "pmfsm";
    case machine_kind::first_order: return "first-order";
  }
  return "?";
}

plant_config parse_preset(const nlohmann::json& j, const std::string& name) {
  field_reader r(j, name);
  plant_config c;
  c.name = name;
  const std::string machine = r.text_or("machine", "");
  if (machine == "pmsm") c.machine = machine_kind::pmsm;
  else if (machine == "pmfsm") c.machine = machine_kind::pmfsm;
  else if (machine == "first-order") c.machine = machine_kind::first_order;
  else r.fail("machine", "\"pmsm\", \"pmfsm\" or \"first-order\"", machine.empty() ? "" : "\"" + machine + "\"");
  c.description = r.text_or("description", "");
  c.source = r.text_or("source", "");
  c.sample_time_s = r.positive_or("sample_time_s", 80e-6);
  if (c.sample_time_s > 0.1) r.fail("sample_time_s", "at most 0.1 s", std::to_string(c.sample_time_s));
  if (c.machine == machine_kind::first_order) {
    read_first_order(r, c);
    c.substeps = 1;
  } else {
    c.substeps = r.integer_or("substeps", 1, 1000, 4);
    read_machine(r, c);
  }
  r.reject_unknown();
  c.parameters_json = j.dump();
  return c;
}

}  // namespace relayrig::plantsim
