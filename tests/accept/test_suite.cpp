// The suite parser: docs/accept.md's example and schema against it (both ways,
// object by object), the shipped suites, and bad suites refused naming the field.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "bus/scenario_json.hpp"
#include "rig/accept/suite.hpp"

namespace relayrig::rig::accept {
namespace {

using json = nlohmann::json;

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The ```json block after `<!-- marker -->` in docs/accept.md.
json doc_block(const std::string& marker) {
  const std::string doc = read(std::string(RELAYRIG_SOURCE_DIR) + "/docs/accept.md");
  const auto at = doc.find("<!-- " + marker + " -->");
  EXPECT_NE(at, std::string::npos) << marker;
  const auto open = doc.find("```json\n", at);
  const auto close = doc.find("\n```", open + 8);
  return json::parse(doc.substr(open + 8, close - open - 8));
}

json minimal_case() {
  return {{"name", "c"}, {"loop", "current_d"}, {"gains", {{"kp", 4.0}, {"ki", 1000.0}}},
          {"step", {{"amplitude", 2.0}, {"duration_s", 0.02}}}, {"expect", json::object()}};
}
json minimal_suite() { return {{"suite", "s"}, {"preset", "ema-pmsm-10pp"}, {"cases", {minimal_case()}}}; }

// The message of a refused suite ("" if it was accepted).
std::string refusal(const json& j) {
  try {
    parse_suite(j);
  } catch (const bus::scenario_json_error& e) {
    return e.what();
  }
  return "";
}

TEST(SuiteParser, TheDocsExampleParsesWithEveryKindOfCase) {
  const suite s = parse_suite(doc_block("example"));
  ASSERT_EQ(s.cases.size(), 4u);
  EXPECT_EQ(s.cases[0].gains->kp, 4.0);
  ASSERT_TRUE(s.cases[1].tune.has_value());
  EXPECT_EQ(s.cases[1].tune->loop, "current_q");  // the case's loop, given to its campaign
  EXPECT_EQ(s.cases[2].scenario.num_faults, 1);
  EXPECT_EQ(s.cases[2].scenario.faults[0].kind, int{scenario_fault_t::KIND_SENSOR_GAIN});
  EXPECT_EQ(s.cases[2].expect.trip, trip_kind::over_current);
  EXPECT_EQ(s.cases[2].current_limit_a, 25.0);
  // The speed case: its load-torque step becomes an injected fault after the others.
  const suite_case& speed = s.cases[3];
  EXPECT_EQ(speed.step.speed_rad_s, 50.0);
  ASSERT_EQ(speed.scenario.num_faults, 1);
  EXPECT_EQ(speed.scenario.faults[0].kind, int{scenario_fault_t::KIND_LOAD_TORQUE_STEP});
  EXPECT_DOUBLE_EQ(speed.scenario.faults[0].value, 0.2);
  EXPECT_DOUBLE_EQ(speed.scenario.faults[0].at_s, 0.6);
  EXPECT_EQ(speed.scenario.load_connected, 1);
  EXPECT_EQ(speed.scenario.rotor_locked, 0);
  EXPECT_EQ(s.cases[0].scenario.rotor_locked, 1);  // current loops: rotor locked
  EXPECT_EQ(s.cases[0].scenario.reset, 1);         // every case from rest
}

TEST(SuiteParser, TheSchemasPropertiesAreExactlyWhatTheParserAccepts) {
  const json schema = doc_block("schema");
  const auto known = known_fields();
  auto properties = [&](const std::string& object) {
    const json& node = object == "suite" ? schema : schema.at("$defs").at(object);
    EXPECT_EQ(node.value("additionalProperties", true), false) << object;
    std::set<std::string> out;
    for (const auto& [key, value] : node.at("properties").items()) out.insert(key);
    return out;
  };
  for (const auto& [object, fields] : known)
    EXPECT_EQ(properties(object), std::set<std::string>(fields.begin(), fields.end())) << object;
  // Every object of the schema with properties is one the parser knows (the
  // fault's are bus/scenario_json.hpp's, checked below by a fault using them all).
  for (const auto& [name, node] : schema.at("$defs").items())
    if (node.contains("properties") && name != "fault") {
      EXPECT_TRUE(known.count(name)) << name;
    }
  json c = minimal_case();
  c["faults"] = {{{"kind", "sensor_gain"}, {"signal", "ia"}, {"value", 0.5}, {"at_s", 0.1}, {"when", {{"current_above_a", 5}}}}};
  json j = minimal_suite();
  j["cases"] = {c};
  std::set<std::string> used;
  for (const auto& [key, v] : c["faults"][0].items()) used.insert(key);
  EXPECT_EQ(properties("fault"), used);
  EXPECT_EQ(refusal(j), "");
}

TEST(SuiteParser, TheShippedSuitesParse) {
  int count = 0;
  for (const auto& f : std::filesystem::directory_iterator(std::string(RELAYRIG_SOURCE_DIR) + "/rig/suites")) {
    if (f.path().extension() != ".json") continue;
    const suite s = load_suite(f.path().string());
    EXPECT_FALSE(s.cases.empty()) << f.path();
    EXPECT_EQ(f.path().stem().string(), s.name) << "a shipped suite's file is named after it";
    ++count;
  }
  EXPECT_GE(count, 3);
}

TEST(SuiteParser, AnUnknownFieldIsRefusedByItsPath) {
  json j = minimal_suite();
  j["cases"][0]["expect"]["overshoot_max"] = 25;
  EXPECT_EQ(refusal(j).rfind("cases[0].expect.overshoot_max: unknown field (expected one of overshoot_pct_max", 0), 0u)
      << refusal(j);
  j = minimal_suite();
  j["colour"] = "red";
  EXPECT_EQ(refusal(j).rfind("suite.colour: unknown field", 0), 0u) << refusal(j);
  j = minimal_suite();
  j["cases"][0]["faults"] = {{{"kind", "sensor_gain"}, {"signal", "currents"}, {"value", 0.5}, {"at", 0}}};
  EXPECT_EQ(refusal(j).rfind("cases[0].faults[0].at: unknown field", 0), 0u) << refusal(j);
}

TEST(SuiteParser, AWrongTypeIsRefusedWithTheValueGiven) {
  json j = minimal_suite();
  j["cases"][0]["expect"]["overshoot_pct_max"] = "25";
  EXPECT_EQ(refusal(j), "cases[0].expect.overshoot_pct_max: expected a number, got \"25\"");
  j = minimal_suite();
  j["cases"][0]["loop"] = "current-d";
  EXPECT_EQ(refusal(j), "cases[0].loop: expected current_d, current_q, speed or scalar, got \"current-d\"");
  j = minimal_suite();
  j["cases"][0]["expect"]["trip"] = "overcurrent";
  EXPECT_EQ(refusal(j).rfind("cases[0].expect.trip: expected none, over_current", 0), 0u) << refusal(j);
  j = minimal_suite();
  j["cases"][0]["gains"]["kp"] = -1.0;
  EXPECT_EQ(refusal(j), "cases[0].gains.kp: expected a value in [0, 1e+06], got -1.0");
}

TEST(SuiteParser, NanLikeValuesAreRefusedNamingTheField) {
  // JSON has no NaN: a writer that emits one as a string, or a number beyond a
  // double (which nlohmann parses to infinity), is refused all the same.
  json j = minimal_suite();
  j["cases"][0]["step"]["amplitude"] = "NaN";
  EXPECT_EQ(refusal(j), "cases[0].step.amplitude: expected a number, got \"NaN\"");
  const std::string path = ::testing::TempDir() + "/overflow.json";
  std::ofstream(path) << R"({"suite":"s","preset":"p","cases":[{"name":"c","loop":"current_d",
      "gains":{"kp":1e999,"ki":1},"step":{"amplitude":1,"duration_s":0.01},"expect":{}}]})";
  try {
    load_suite(path);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), path + ": expected a JSON document (docs/accept.md), got invalid JSON: number "
                                            "overflow parsing '1e999'");
  }
  j = minimal_suite();
  j["cases"][0]["step"]["duration_s"] = nullptr;
  EXPECT_EQ(refusal(j), "cases[0].step.duration_s: expected a number, got null");
}

TEST(SuiteParser, InconsistentCasesAreRefused) {
  json j = minimal_suite();
  j["cases"].push_back(minimal_case());
  EXPECT_EQ(refusal(j), "cases[1].name: expected a name no other case has, got \"c\"");
  j = minimal_suite();
  j["cases"][0]["tune"] = {{"delays_samples", {3}}};
  EXPECT_EQ(refusal(j).rfind("cases[0].gains: expected exactly one of", 0), 0u) << refusal(j);
  j = minimal_suite();
  j["cases"][0]["expect"] = {{"trip_within_s", 0.01}};
  EXPECT_EQ(refusal(j).rfind("cases[0].expect.trip_within_s: expected no trip_within_s without an expected trip", 0), 0u);
  j = minimal_suite();
  j["cases"][0]["loop"] = "speed";
  EXPECT_EQ(refusal(j).rfind("cases[0].current_gains: expected the current loop's gains", 0), 0u) << refusal(j);
  j = minimal_suite();
  j["cases"][0]["step"]["speed_rad_s"] = 50;
  EXPECT_EQ(refusal(j).rfind("cases[0].step.speed_rad_s: expected no speed_rad_s on loop \"current_d\"", 0), 0u);
  j = minimal_suite();
  j["cases"][0].erase("gains");
  j["cases"][0]["tune"] = {{"delays_samples", {3}}, {"relay_amplitude", -1}};
  EXPECT_EQ(refusal(j).rfind("cases[0].tune.relay_amplitude: expected a value in (0", 0), 0u) << refusal(j);
  j = minimal_suite();
  j["cases"][0]["faults"] = {{{"kind", "sensor_gain"}, {"signal", "currents"}, {"value", 50}}};
  EXPECT_EQ(refusal(j).rfind("cases[0].faults[0].value: expected a value in [-10, 10]", 0), 0u) << refusal(j);
}

TEST(SuiteParser, AFileThatIsNotJsonIsRefusedNamingIt) {
  const std::string path = ::testing::TempDir() + "/not-json.json";
  std::ofstream(path) << "{\"suite\": ";
  try {
    load_suite(path);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": expected a JSON document (docs/accept.md), got invalid JSON: parse error", 0), 0u)
        << e.what();
  }
}

TEST(Shards, ShardsOneToNTogetherTakeEveryCaseExactlyOnce) {
  for (const int n : {1, 2, 3, 7}) {
    std::multiset<std::size_t> all;
    for (int i = 1; i <= n; ++i)
      for (const auto k : shard_cases(10, i, n)) {
        EXPECT_EQ(static_cast<int>(k % static_cast<std::size_t>(n)), i - 1);
        all.insert(k);
      }
    EXPECT_EQ(all.size(), 10u);
    for (std::size_t k = 0; k < 10; ++k) EXPECT_EQ(all.count(k), 1u) << "n " << n << " case " << k;
  }
  EXPECT_TRUE(shard_cases(10, 3, 2).empty());
}

TEST(Trips, FaultBitsNameTheFirstProtection) {
  EXPECT_EQ(trip_of_fault_flags(0), trip_kind::none);
  EXPECT_EQ(trip_of_fault_flags(1 << 0), trip_kind::over_current);
  EXPECT_EQ(trip_of_fault_flags((1 << 3) | (1 << 0)), trip_kind::over_current);
  EXPECT_EQ(trip_of_fault_flags(1 << 3), trip_kind::watchdog);
  EXPECT_EQ(trip_of_fault_flags(1 << 5), trip_kind::under_voltage);
  EXPECT_FALSE(trip_of_fault_flags(1 << 4).has_value());  // a bad command is none of the expected trips
}

}  // namespace
}  // namespace relayrig::rig::accept
