// Scenarios and injected faults from JSON (bus/scenario_json.hpp), the form
// rig accept's suite files use: what is accepted, and every refusal naming the
// field by its path, the value and what was expected.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>

#include "bus/scenario_faults.hpp"
#include "bus/scenario_json.hpp"

namespace relayrig::bus {
namespace {

using json = nlohmann::json;
using F = scenario_fault_t;

TEST(ScenarioJson, TheIssuesExampleFaultBecomesASensorGainOnAllCurrents) {
  const auto f = fault_from_json(json::parse(R"({"kind": "sensor_gain", "signal": "currents", "value": 0.5, "at_s": 0.0})"));
  EXPECT_EQ(f.kind, +F::KIND_SENSOR_GAIN);
  EXPECT_EQ(f.signal, +F::SIGNAL_CURRENTS);
  EXPECT_EQ(f.value, 0.5);
  EXPECT_EQ(f.at_s, 0.0);
  EXPECT_EQ(f.when, +F::WHEN_ARMED);
  EXPECT_EQ(fault_refusal(f, 0), "");
}

TEST(ScenarioJson, ConditionsAndKindsWithoutAValue) {
  const auto a = fault_from_json(json::parse(R"({"kind": "controller_silent", "at_s": 0.2, "when": {"speed_above_rad_s": 150}})"));
  EXPECT_EQ(a.kind, +F::KIND_CONTROLLER_SILENT);
  EXPECT_EQ(a.signal, +F::SIGNAL_NONE);
  EXPECT_EQ(a.at_s, 0.2);
  EXPECT_EQ(a.when, +F::WHEN_SPEED_ABOVE);
  EXPECT_EQ(a.threshold, 150);
  const auto b = fault_from_json(json::parse(R"({"kind": "open_phase", "signal": "ib", "when": {"current_above_a": 12.5}})"));
  EXPECT_EQ(b.kind, +F::KIND_OPEN_PHASE);
  EXPECT_EQ(b.signal, +F::SIGNAL_IB);
  EXPECT_EQ(b.when, +F::WHEN_CURRENT_ABOVE);
  EXPECT_EQ(b.threshold, 12.5);
}

TEST(ScenarioJson, EveryKindRoundTripsThroughItsJsonForm) {
  const char* faults = R"([
    {"kind": "sensor_offset", "signal": "ia", "value": 0.3, "at_s": 0.01},
    {"kind": "sensor_gain", "signal": "currents", "value": 0.5, "at_s": 0},
    {"kind": "sensor_stuck", "signal": "angle", "value": 1.0, "at_s": 0},
    {"kind": "sensor_noise", "signal": "vdc", "value": 2.0, "at_s": 0},
    {"kind": "message_drop", "value": 0.1, "at_s": 0},
    {"kind": "message_duplicate", "value": 0.2, "at_s": 0},
    {"kind": "message_latency", "value": 3, "at_s": 0},
    {"kind": "controller_silent", "at_s": 0.5},
    {"kind": "open_phase", "signal": "ic", "at_s": 0, "when": {"current_above_a": 5}},
    {"kind": "dc_link_step", "value": -40, "at_s": 0.1},
    {"kind": "load_torque_step", "value": 1.5, "at_s": 0, "when": {"speed_above_rad_s": 100}}])";
  scenario_t s{};
  set_faults_from_json(s, json::parse(faults));
  ASSERT_EQ(s.num_faults, 11);
  EXPECT_EQ(scenario_faults_refusal(s), "");
  json back = json::array();
  for (int i = 0; i < s.num_faults; ++i) {
    EXPECT_EQ(s.faults[i].kind, i + 1);
    back.push_back(fault_to_json(s.faults[i]));
  }
  EXPECT_EQ(back, json::parse(faults));
}

TEST(ScenarioJson, AScenarioHasTheCampaignsRestAsDefaults) {
  const scenario_t s = scenario_from_json(json::object());
  EXPECT_EQ(s.reset, 1);
  EXPECT_EQ(s.load_connected, 0);
  EXPECT_EQ(s.load_resistance_ohm, 10.0);
  EXPECT_EQ(s.rotor_locked, 0);
  EXPECT_EQ(s.mode, +scenario_t::MODE_LOCKSTEP);
  EXPECT_EQ(s.lockstep_timeout_us, 20000);
  EXPECT_EQ(s.watchdog_timeouts, 25);
  EXPECT_EQ(s.seed, 1);
  EXPECT_EQ(s.num_faults, 0);
  const scenario_t t = scenario_from_json(json::parse(
      R"({"rotor_locked": true, "seed": 7, "mode": "realtime", "faults": [{"kind": "message_latency", "value": 2}]})"));
  EXPECT_EQ(t.rotor_locked, 1);
  EXPECT_EQ(t.seed, 7);
  EXPECT_EQ(t.mode, +scenario_t::MODE_REALTIME);
  EXPECT_EQ(t.num_faults, 1);
}

std::string refusal_of_fault(const char* text, const std::string& path = "faults[0]") {
  try {
    fault_from_json(json::parse(text), path);
  } catch (const scenario_json_error& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ScenarioJson, BadFaultsAreRefusedByTheirFieldsPath) {
  const std::pair<const char*, const char*> cases[] = {
      {R"({"kind": "sensor_drift", "signal": "ia", "value": 1})",
       "faults[0].kind: expected one of sensor_offset, sensor_gain, sensor_stuck, sensor_noise, message_drop, "
       "message_duplicate, message_latency, controller_silent, open_phase, dc_link_step, load_torque_step, got \"sensor_drift\""},
      {R"({"kind": 2, "signal": "ia", "value": 1})", "faults[0].kind: expected one of"},
      {R"({"signal": "ia", "value": 1})", "faults[0].kind: missing"},
      {R"({"kind": "sensor_gain", "signal": "ia", "value": 1, "valu": 2})",
       "faults[0].valu: unknown field (expected one of kind, signal, value, at_s, when)"},
      {R"({"kind": "sensor_gain", "value": 0.5})", "faults[0].signal: missing (sensor_gain needs one of"},
      {R"({"kind": "sensor_gain", "signal": "speed", "value": 0.5})",
       "faults[0].signal: expected one of ia, ib, ic, currents, angle, vdc, got \"speed\""},
      {R"({"kind": "message_drop", "signal": "ia", "value": 0.5})",
       "faults[0].signal: expected none for message_drop, got 'ia'"},
      {R"({"kind": "open_phase", "signal": "angle"})", "faults[0].signal: expected ia, ib or ic"},
      {R"({"kind": "sensor_gain", "signal": "ia"})", "faults[0].value: missing (sensor_gain needs one)"},
      {R"({"kind": "sensor_gain", "signal": "ia", "value": "half"})", "faults[0].value: expected a number, got \"half\""},
      {R"({"kind": "message_drop", "value": 1.5})",
       "faults[0].value: expected a probability in [0, 1] for message_drop, got 1.5"},
      {R"({"kind": "message_latency", "value": 0.5})", "faults[0].value: expected a whole number of control periods"},
      {R"({"kind": "controller_silent", "value": 3})", "faults[0].value: expected 0 (the kind takes no value)"},
      {R"({"kind": "controller_silent", "at_s": -1})", "faults[0].at_s: expected a time in [0, 1e6] s, got -1"},
      {R"({"kind": "controller_silent", "at_s": "soon"})", "faults[0].at_s: expected a number, got \"soon\""},
      {R"({"kind": "controller_silent", "when": {"speed_above_rad_s": 1, "current_above_a": 2}})",
       "faults[0].when: expected one condition"},
      {R"({"kind": "controller_silent", "when": {"speed_below_rad_s": 1}})",
       "faults[0].when.speed_below_rad_s: unknown field (expected one of speed_above_rad_s, current_above_a)"},
      {R"({"kind": "controller_silent", "when": {"current_above_a": -3}})",
       "faults[0].when.current_above_a: expected a current in [0, 1e4] A, got -3"},
      {R"(["sensor_gain"])", "faults[0]: expected an object, got [\"sensor_gain\"]"},
  };
  for (const auto& [text, expected] : cases) {
    const std::string r = refusal_of_fault(text);
    EXPECT_EQ(r.rfind(expected, 0), 0u) << text << "\n  gave: " << r;
  }
  EXPECT_EQ(refusal_of_fault(R"({"kind": "message_drop", "value": 2})", "cases[2].faults[1]"),
            "cases[2].faults[1].value: expected a probability in [0, 1] for message_drop, got 2");
}

TEST(ScenarioJson, BadScenariosAreRefusedAndLeaveTheScenarioAsItWas) {
  scenario_t s{};
  s.num_faults = 1;
  s.faults[0].kind = F::KIND_CONTROLLER_SILENT;
  json seventeen = json::array();
  for (int i = 0; i < 17; ++i) seventeen.push_back({{"kind", "controller_silent"}});
  EXPECT_THROW(
      {
        try {
          set_faults_from_json(s, seventeen);
        } catch (const scenario_json_error& e) {
          EXPECT_STREQ(e.what(), "faults: expected at most 16 faults, got 17");
          throw;
        }
      },
      scenario_json_error);
  EXPECT_THROW(set_faults_from_json(s, json::parse(R"([{"kind": "controller_silent"}, {"kind": "x"}])")),
               scenario_json_error);
  EXPECT_EQ(s.num_faults, 1);  // unchanged by either refusal
  EXPECT_EQ(s.faults[0].kind, +F::KIND_CONTROLLER_SILENT);
  const std::pair<const char*, const char*> cases[] = {
      {R"({"rotor_lock": true})", "scenario.rotor_lock: unknown field"},
      {R"({"mode": "fast"})", "scenario.mode: expected \"lockstep\" or \"realtime\", got \"fast\""},
      {R"({"reset": 1})", "scenario.reset: expected true or false, got 1"},
      {R"({"load_resistance_ohm": 0})", "scenario.load_resistance_ohm: expected a resistance > 0 ohm, got 0"},
      {R"({"lockstep_timeout_us": 0})", "scenario.lockstep_timeout_us: expected an integer in [1, 2147483647], got 0"},
      {R"({"seed": -4})", "scenario.seed: expected an integer in [0, "},
      {R"({"faults": {"kind": "controller_silent"}})", "scenario.faults: expected an array of faults"},
      {R"({"faults": [{"kind": "message_drop", "value": -0.5}]})", "scenario.faults[0].value: expected a probability"},
  };
  for (const auto& [text, expected] : cases) {
    std::string r = "(accepted)";
    try {
      scenario_from_json(json::parse(text));
    } catch (const scenario_json_error& e) {
      r = e.what();
    }
    EXPECT_EQ(r.rfind(expected, 0), 0u) << text << "\n  gave: " << r;
  }
}

}  // namespace
}  // namespace relayrig::bus
