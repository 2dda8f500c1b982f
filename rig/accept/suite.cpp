#include "rig/accept/suite.hpp"

#include <fstream>
#include <limits>
#include <set>

#include "bus/contract.hpp"
#include "bus/json_fields.hpp"
#include "bus/scenario_json.hpp"

namespace relayrig::rig::accept {
namespace {

using json = nlohmann::json;
using namespace bus::json_fields;

// The fields of each object, one list: the parser's only_keys and known_fields()
// (which a test holds docs/accept.md's schema to) both read it.
const std::map<std::string, std::vector<std::string>>& fields() {
  static const std::map<std::string, std::vector<std::string>> f = {
      {"suite", {"suite", "preset", "description", "cases"}},
      {"case",
       {"name", "loop", "gains", "current_gains", "tune", "step", "faults", "load_connected", "load_resistance_ohm",
        "load_torque_nm", "load_torque_steps", "seed", "limits", "expect"}},
      {"gains", {"kp", "ki"}},
      {"step", {"amplitude", "duration_s", "speed_rad_s", "hold_s"}},
      {"limits", {"current_limit_a", "voltage_limit_v"}},
      {"expect",
       {"overshoot_pct_max", "rise_time_s_max", "settling_time_s_max", "steady_error_max", "trip", "trip_within_s"}},
      {"load_torque_step", {"at_s", "torque_nm"}},
  };
  return f;
}

void only_fields(const json& j, const std::string& path, const char* object) {
  if (!j.is_object()) refuse(path, "an object", j);
  const auto& known = fields().at(object);
  for (const auto& [key, value] : j.items()) {
    bool ok = false;
    for (const auto& k : known) ok = ok || key == k;
    if (!ok) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw bus::scenario_json_error(path + "." + key + ": unknown field (expected one of " + list + ")");
    }
  }
}

std::string text(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

// A finite number in [lo, hi] (lo excluded when lo_open).
double number_in(const json& j, const std::string& field, double lo, double hi, bool lo_open, const char* unit) {
  const double v = finite_number(j, field);
  if ((lo_open ? v <= lo : v < lo) || v > hi)
    refuse(field, std::string("a value in ") + (lo_open ? "(" : "[") + text(lo) + ", " + text(hi) + "]" + unit, j);
  return v;
}

// 1-64 characters of [A-Za-z0-9_.-]: safe in a JUnit name, a file name and the store.
std::string identifier(const json& j, const std::string& field) {
  if (!j.is_string()) refuse(field, "a name of 1-64 characters of [A-Za-z0-9_.-]", j);
  const std::string s = j.get<std::string>();
  bool ok = !s.empty() && s.size() <= 64;
  for (const char c : s)
    ok = ok && ((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' ||
                c == '-');
  if (!ok) refuse(field, "a name of 1-64 characters of [A-Za-z0-9_.-]", j);
  return s;
}

pi_gains_spec gains_of(const json& j, const std::string& path) {
  only_fields(j, path, "gains");
  if (!j.contains("kp")) refuse(path + ".kp", "a proportional gain K_p >= 0", json(nullptr));
  if (!j.contains("ki")) refuse(path + ".ki", "an integral gain K_i >= 0", json(nullptr));
  return {number_in(j.at("kp"), path + ".kp", 0.0, 1e6, false, ""),
          number_in(j.at("ki"), path + ".ki", 0.0, 1e9, false, "")};
}

std::optional<double> limit(const json& e, const std::string& path, const char* key, double hi, const char* unit) {
  if (!e.contains(key)) return std::nullopt;
  return number_in(e.at(key), path + "." + key, 0.0, hi, false, unit);
}

expectation expectation_of(const json& e, const std::string& path) {
  only_fields(e, path, "expect");
  expectation x;
  x.overshoot_pct_max = limit(e, path, "overshoot_pct_max", 1e4, " %");
  x.rise_time_s_max = limit(e, path, "rise_time_s_max", 1e4, " s");
  x.settling_time_s_max = limit(e, path, "settling_time_s_max", 1e4, " s");
  x.steady_error_max = limit(e, path, "steady_error_max", 1e6, " (the loop's unit)");
  if (e.contains("trip")) {
    const json& t = e.at("trip");
    bool found = false;
    for (const trip_kind k : {trip_kind::none, trip_kind::over_current, trip_kind::over_speed, trip_kind::over_voltage,
                              trip_kind::under_voltage, trip_kind::watchdog})
      if (t.is_string() && t.get<std::string>() == trip_name(k)) x.trip = k, found = true;
    if (!found) refuse(path + ".trip", "none, over_current, over_speed, over_voltage, under_voltage or watchdog", t);
  }
  if (e.contains("trip_within_s")) {
    if (x.trip == trip_kind::none)
      refuse(path + ".trip_within_s", "no trip_within_s without an expected trip (\"trip\" other than none)",
             e.at("trip_within_s"));
    x.trip_within_s = number_in(e.at("trip_within_s"), path + ".trip_within_s", 0.0, 1e4, true, " s");
  }
  return x;
}

suite_case case_of(const json& c, const std::string& path) {
  only_fields(c, path, "case");
  suite_case k;
  if (!c.contains("name")) refuse(path + ".name", "a name of 1-64 characters of [A-Za-z0-9_.-]", json(nullptr));
  k.name = identifier(c.at("name"), path + ".name");
  if (!c.contains("loop")) refuse(path + ".loop", "current_d, current_q, speed or scalar", json(nullptr));
  const json& loop = c.at("loop");
  if (!(loop == "current_d" || loop == "current_q" || loop == "speed" || loop == "scalar"))
    refuse(path + ".loop", "current_d, current_q, speed or scalar", loop);
  k.loop = loop.get<std::string>();
  const bool speed = k.loop == "speed";

  // The gains: given, or a campaign's (exactly one of the two).
  if (c.contains("gains") == c.contains("tune"))
    refuse(path + ".gains", "exactly one of \"gains\" {kp, ki} and \"tune\" {a campaign request}",
           c.contains("gains") ? c.at("gains") : json(nullptr));
  if (c.contains("gains")) k.gains = gains_of(c.at("gains"), path + ".gains");
  if (c.contains("tune")) {
    json t = c.at("tune");
    if (!t.is_object()) refuse(path + ".tune", "a campaign request (an object, docs/accept.md)", t);
    if (t.contains("rig_id")) refuse(path + ".tune.rig_id", "no rig_id (the rig the case runs on is used)", t.at("rig_id"));
    if (t.contains("loop") && t.at("loop") != loop) refuse(path + ".tune.loop", "the case's loop " + loop.dump(), t.at("loop"));
    t["loop"] = k.loop;
    k.tune_json = t;
    json with_rig = t;
    with_rig["rig_id"] = "suite";
    try {
      k.tune = campaign_request::from_json(with_rig);
    } catch (const std::invalid_argument& e) {
      throw bus::scenario_json_error(path + ".tune." + e.what());
    }
  }
  if (c.contains("current_gains")) {
    if (!speed) refuse(path + ".current_gains", "no current_gains on loop " + loop.dump() + " (speed loop only)", c.at("current_gains"));
    k.current_gains = gains_of(c.at("current_gains"), path + ".current_gains");
  }
  if (speed && k.gains && !k.current_gains)
    refuse(path + ".current_gains", "the current loop's gains {kp, ki} beneath the speed loop", json(nullptr));

  if (!c.contains("step")) refuse(path + ".step", "an object {amplitude, duration_s}", json(nullptr));
  const json& st = c.at("step");
  const std::string sp = path + ".step";
  only_fields(st, sp, "step");
  if (!st.contains("amplitude")) refuse(sp + ".amplitude", "a non-zero step in the loop's unit", json(nullptr));
  k.step.amplitude = number_in(st.at("amplitude"), sp + ".amplitude", -1e4, 1e4, false, "");
  if (k.step.amplitude == 0.0) refuse(sp + ".amplitude", "a non-zero step in the loop's unit", st.at("amplitude"));
  if (!st.contains("duration_s")) refuse(sp + ".duration_s", "a duration in (0, 10] s", json(nullptr));
  k.step.duration_s = number_in(st.at("duration_s"), sp + ".duration_s", 0.0, 10.0, true, " s");
  for (const char* key : {"speed_rad_s", "hold_s"})
    if (st.contains(key) && !speed)
      refuse(sp + "." + key, "no " + std::string(key) + " on loop " + loop.dump() + " (speed loop only)", st.at(key));
  if (st.contains("speed_rad_s")) k.step.speed_rad_s = number_in(st.at("speed_rad_s"), sp + ".speed_rad_s", -1e4, 1e4, false, " rad/s");
  if (st.contains("hold_s")) k.step.hold_s = number_in(st.at("hold_s"), sp + ".hold_s", 0.0, 60.0, true, " s");

  // The bench: the scenario's fields and faults (bus/scenario_json.hpp), load-torque steps as faults.
  json scenario = json::object();
  for (const char* key : {"load_connected", "load_resistance_ohm", "load_torque_nm", "seed", "faults"})
    if (c.contains(key)) scenario[key] = c.at(key);
  json faults = c.contains("faults") ? c.at("faults") : json::array();
  if (!faults.is_array()) refuse(path + ".faults", "an array of at most 16 faults", faults);
  if (c.contains("load_torque_steps")) {
    const json& steps = c.at("load_torque_steps");
    if (!steps.is_array()) refuse(path + ".load_torque_steps", "an array of {at_s, torque_nm}", steps);
    for (std::size_t i = 0; i < steps.size(); ++i) {
      const std::string lp = path + ".load_torque_steps[" + std::to_string(i) + "]";
      only_fields(steps[i], lp, "load_torque_step");
      if (!steps[i].contains("torque_nm")) refuse(lp + ".torque_nm", "a torque step in [-1000, 1000] N m", json(nullptr));
      const double torque = number_in(steps[i].at("torque_nm"), lp + ".torque_nm", -1000.0, 1000.0, false, " N m");
      const double at = steps[i].contains("at_s") ? number_in(steps[i].at("at_s"), lp + ".at_s", 0.0, 1e6, false, " s") : 0.0;
      faults.push_back({{"kind", "load_torque_step"}, {"value", torque}, {"at_s", at}});
    }
  }
  scenario["faults"] = faults;
  k.scenario = bus::scenario_from_json(scenario, path);
  k.scenario.reset = 1;
  k.scenario.rotor_locked = k.loop == "current_d" || k.loop == "current_q" ? 1 : 0;
  k.faults = faults;

  if (c.contains("limits")) {
    const json& l = c.at("limits");
    only_fields(l, path + ".limits", "limits");
    if (l.contains("current_limit_a"))
      k.current_limit_a = number_in(l.at("current_limit_a"), path + ".limits.current_limit_a", 0.0, 1e4, true, " A");
    if (l.contains("voltage_limit_v"))
      k.voltage_limit_v = number_in(l.at("voltage_limit_v"), path + ".limits.voltage_limit_v", 0.0, 1e5, true, " V");
  }
  if (!c.contains("expect")) refuse(path + ".expect", "an object of criteria (expect)", json(nullptr));
  k.expect = expectation_of(c.at("expect"), path + ".expect");
  return k;
}

}  // namespace

const char* trip_name(trip_kind t) {
  switch (t) {
    case trip_kind::none: return "none";
    case trip_kind::over_current: return "over_current";
    case trip_kind::over_speed: return "over_speed";
    case trip_kind::over_voltage: return "over_voltage";
    case trip_kind::under_voltage: return "under_voltage";
    case trip_kind::watchdog: return "watchdog";
  }
  return "none";
}

std::optional<trip_kind> trip_of_fault_flags(std::int32_t flags) {
  if (flags == 0) return trip_kind::none;
  if (flags & bus::kFaultOverCurrent) return trip_kind::over_current;
  if (flags & bus::kFaultOverSpeed) return trip_kind::over_speed;
  if (flags & bus::kFaultOverVoltage) return trip_kind::over_voltage;
  if (flags & bus::kFaultUnderVoltage) return trip_kind::under_voltage;
  if (flags & bus::kFaultWatchdog) return trip_kind::watchdog;
  return std::nullopt;
}

suite parse_suite(const json& j) {
  only_fields(j, "suite", "suite");
  suite s;
  if (!j.contains("suite")) refuse("suite.suite", "the suite's name, 1-64 characters of [A-Za-z0-9_.-]", json(nullptr));
  s.name = identifier(j.at("suite"), "suite.suite");
  if (!j.contains("preset") || !j.at("preset").is_string() || j.at("preset").get<std::string>().empty())
    refuse("suite.preset", "the plantsim preset the suite is written for (a name)", j.value("preset", json(nullptr)));
  s.preset = j.at("preset").get<std::string>();
  if (j.contains("description")) {
    if (!j.at("description").is_string()) refuse("suite.description", "a string", j.at("description"));
    s.description = j.at("description").get<std::string>();
  }
  if (!j.contains("cases") || !j.at("cases").is_array() || j.at("cases").empty() || j.at("cases").size() > 10000)
    refuse("suite.cases", "an array of 1..10000 cases", j.value("cases", json(nullptr)));
  std::set<std::string> names;
  const json& cases = j.at("cases");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const std::string path = "cases[" + std::to_string(i) + "]";
    suite_case c = case_of(cases[i], path);
    if (!names.insert(c.name).second) refuse(path + ".name", "a name no other case has", cases[i].at("name"));
    s.cases.push_back(std::move(c));
  }
  return s;
}

suite load_suite(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": expected a readable suite file, got none");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    // "[json.exception.parse_error.101] parse error at line 1, column 11: ..." without its tag.
    std::string why = e.what();
    if (const auto tag = why.find("] "); why.rfind("[json.exception.", 0) == 0 && tag != std::string::npos) why.erase(0, tag + 2);
    throw std::invalid_argument(path + ": expected a JSON document (docs/accept.md), got invalid JSON: " + why);
  }
  try {
    return parse_suite(j);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}

std::map<std::string, std::vector<std::string>> known_fields() { return fields(); }

std::vector<std::size_t> shard_cases(std::size_t n, int index, int count) {
  std::vector<std::size_t> out;
  if (count < 1 || index < 1 || index > count) return out;
  for (std::size_t i = 0; i < n; ++i)
    if (i % static_cast<std::size_t>(count) == static_cast<std::size_t>(index - 1)) out.push_back(i);
  return out;
}

}  // namespace relayrig::rig::accept
