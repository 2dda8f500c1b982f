#include "bus/scenario_json.hpp"

#include <cmath>
#include <initializer_list>
#include <limits>

#include <nlohmann/json.hpp>

#include "bus/json_fields.hpp"
#include "bus/scenario_faults.hpp"

namespace relayrig::bus {
namespace {

using json = nlohmann::json;
using F = scenario_fault_t;
using namespace json_fields;

}  // namespace

scenario_fault_t fault_from_json(const json& j, const std::string& path) {
  only_keys(j, path, {"kind", "signal", "value", "at_s", "when"});
  scenario_fault_t f{};
  const std::string kind_field = path + ".kind";
  if (!j.contains("kind")) throw scenario_json_error(kind_field + ": missing (expected e.g. \"sensor_gain\")");
  const json& kind = j.at("kind");
  const int k = kind.is_string() ? fault_kind_of(kind.get<std::string>()) : -1;
  if (k < 0)
    refuse(kind_field,
           "one of sensor_offset, sensor_gain, sensor_stuck, sensor_noise, message_drop, message_duplicate, "
           "message_latency, controller_silent, open_phase, dc_link_step, load_torque_step",
           kind);
  f.kind = static_cast<std::int8_t>(k);
  const bool takes_signal = is_sensor_fault(f.kind) || f.kind == F::KIND_OPEN_PHASE;
  const bool takes_value = f.kind != F::KIND_CONTROLLER_SILENT && f.kind != F::KIND_OPEN_PHASE;
  if (j.contains("signal")) {
    const json& signal = j.at("signal");
    const int s = signal.is_string() ? fault_signal_of(signal.get<std::string>()) : -1;
    if (s < 0) refuse(path + ".signal", "one of ia, ib, ic, currents, angle, vdc", signal);
    f.signal = static_cast<std::int8_t>(s);
  } else if (takes_signal) {
    throw scenario_json_error(path + ".signal: missing (" + kind.get<std::string>() + " needs one of " +
                              (f.kind == F::KIND_OPEN_PHASE ? "ia, ib, ic" : "ia, ib, ic, currents, angle, vdc") + ")");
  }
  if (j.contains("value")) f.value = finite_number(j.at("value"), path + ".value");
  else if (takes_value) throw scenario_json_error(path + ".value: missing (" + kind.get<std::string>() + " needs one)");
  if (j.contains("at_s")) f.at_s = finite_number(j.at("at_s"), path + ".at_s");
  if (j.contains("when")) {
    const json& when = j.at("when");
    const std::string wpath = path + ".when";
    only_keys(when, wpath, {"speed_above_rad_s", "current_above_a"});
    if (when.size() != 1) refuse(wpath, "one condition, speed_above_rad_s or current_above_a", when);
    if (when.contains("speed_above_rad_s")) {
      f.when = F::WHEN_SPEED_ABOVE;
      f.threshold = finite_number(when.at("speed_above_rad_s"), wpath + ".speed_above_rad_s");
    } else {
      f.when = F::WHEN_CURRENT_ABOVE;
      f.threshold = finite_number(when.at("current_above_a"), wpath + ".current_above_a");
    }
  }
  // Ranges and fit of signal to kind: the contract's own check, with the JSON field names.
  if (std::string r = fault_refusal(f, 0); !r.empty()) {
    // "faults[0].threshold: ..." -> "<path>.when.<condition>: ...", "faults[0].value: ..." -> "<path>.value: ..."
    std::string field = r.substr(r.find('.') + 1, r.find(':') - r.find('.') - 1);
    if (field == "threshold") field = f.when == F::WHEN_SPEED_ABOVE ? "when.speed_above_rad_s" : "when.current_above_a";
    throw scenario_json_error(path + "." + field + r.substr(r.find(':')));
  }
  return f;
}

void set_faults_from_json(scenario_t& s, const json& faults, const std::string& path) {
  if (!faults.is_array()) refuse(path, "an array of faults", faults);
  if (faults.size() > static_cast<std::size_t>(kMaxScenarioFaults))
    throw scenario_json_error(path + ": expected at most " + std::to_string(kMaxScenarioFaults) + " faults, got " +
                              std::to_string(faults.size()));
  scenario_t out = s;
  out.num_faults = static_cast<std::int8_t>(faults.size());
  for (int i = 0; i < kMaxScenarioFaults; ++i) out.faults[i] = scenario_fault_t{};
  for (std::size_t i = 0; i < faults.size(); ++i)
    out.faults[i] = fault_from_json(faults[i], path + "[" + std::to_string(i) + "]");
  s = out;  // nothing changes on a refusal
}

scenario_t scenario_from_json(const json& j, const std::string& path) {
  only_keys(j, path,
            {"reset", "load_connected", "load_resistance_ohm", "load_torque_nm", "rotor_locked", "mode",
             "lockstep_timeout_us", "watchdog_timeouts", "seed", "faults"});
  scenario_t s{};
  s.reset = 1;
  s.load_resistance_ohm = 10.0;
  s.mode = scenario_t::MODE_LOCKSTEP;
  s.lockstep_timeout_us = 20000;
  s.watchdog_timeouts = 25;
  s.seed = 1;
  const auto key = [&](const char* k) { return path + "." + k; };
  if (j.contains("reset")) s.reset = boolean(j.at("reset"), key("reset")) ? 1 : 0;
  if (j.contains("load_connected")) s.load_connected = boolean(j.at("load_connected"), key("load_connected")) ? 1 : 0;
  if (j.contains("rotor_locked")) s.rotor_locked = boolean(j.at("rotor_locked"), key("rotor_locked")) ? 1 : 0;
  if (j.contains("load_resistance_ohm")) {
    s.load_resistance_ohm = finite_number(j.at("load_resistance_ohm"), key("load_resistance_ohm"));
    if (s.load_resistance_ohm <= 0) refuse(key("load_resistance_ohm"), "a resistance > 0 ohm", j.at("load_resistance_ohm"));
  }
  if (j.contains("load_torque_nm")) s.load_torque_nm = finite_number(j.at("load_torque_nm"), key("load_torque_nm"));
  if (j.contains("mode")) {
    const json& m = j.at("mode");
    if (m == "lockstep") s.mode = scenario_t::MODE_LOCKSTEP;
    else if (m == "realtime") s.mode = scenario_t::MODE_REALTIME;
    else refuse(key("mode"), "\"lockstep\" or \"realtime\"", m);
  }
  constexpr std::int64_t kInt32Max = std::numeric_limits<std::int32_t>::max();
  if (j.contains("lockstep_timeout_us"))
    s.lockstep_timeout_us = static_cast<std::int32_t>(integer(j.at("lockstep_timeout_us"), key("lockstep_timeout_us"), 1, kInt32Max));
  if (j.contains("watchdog_timeouts"))
    s.watchdog_timeouts = static_cast<std::int32_t>(integer(j.at("watchdog_timeouts"), key("watchdog_timeouts"), 1, kInt32Max));
  if (j.contains("seed"))
    s.seed = integer(j.at("seed"), key("seed"), 0, std::numeric_limits<std::int64_t>::max());
  if (j.contains("faults")) set_faults_from_json(s, j.at("faults"), key("faults"));
  return s;
}

json fault_to_json(const scenario_fault_t& f) {
  json j = {{"kind", fault_kind_name(f.kind) ? fault_kind_name(f.kind) : "?"}};
  if (f.signal != F::SIGNAL_NONE) j["signal"] = fault_signal_name(f.signal) ? fault_signal_name(f.signal) : "?";
  if (f.kind != F::KIND_CONTROLLER_SILENT && f.kind != F::KIND_OPEN_PHASE) j["value"] = f.value;
  j["at_s"] = f.at_s;
  if (f.when == F::WHEN_SPEED_ABOVE) j["when"] = {{"speed_above_rad_s", f.threshold}};
  if (f.when == F::WHEN_CURRENT_ABOVE) j["when"] = {{"current_above_a", f.threshold}};
  return j;
}

}  // namespace relayrig::bus
