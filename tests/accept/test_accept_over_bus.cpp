// rig accept and rig history as a CI job runs them: separate processes over the
// real UDP multicast bus with plantsim and rig ctrl (started by rig accept
// --spawn-local, or by the test as a bench would have them), on a suite the
// shipped ones do not contain (tests/accept/suites/ci-demo.json) and on the
// shipped current-loop suite with the correct and a broken firmware.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "support/child_process.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

const std::string kDemoSuite = std::string(RELAYRIG_SOURCE_DIR) + "/tests/accept/suites/ci-demo.json";
const std::string kShippedSuite = std::string(RELAYRIG_SOURCE_DIR) + "/rig/suites/ema-current-loops.json";

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// An XML attribute's value on the first element that has it.
std::string attribute(const std::string& xml, const std::string& element, const std::string& name) {
  const auto at = xml.find("<" + element + " ");
  if (at == std::string::npos) return "";
  const auto key = xml.find(" " + name + "=\"", at);
  const auto start = key + name.size() + 3;
  return xml.substr(start, xml.find('"', start) - start);
}

// What the JUnit file carries for a reason of ours (no &, <, " or ' in them: only >).
std::string xml_attr_escaped(std::string s) {
  for (std::size_t at = s.find('>'); at != std::string::npos; at = s.find('>', at + 4)) s.replace(at, 1, "&gt;");
  return s;
}

struct accept_run {
  int exit_code = 0;
  json report;
};

// rig accept with `args`, --json; its stdout parsed.
accept_run rig_accept(std::vector<std::string> args) {
  std::vector<std::string> argv{RELAYRIG_RIG, "accept"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.push_back("--json");
  argv.push_back("--lcm-url");
  argv.push_back(testing::test_lcm_url());
  testing::child_process p(argv);
  accept_run r;
  r.exit_code = p.wait(100s);
  r.report = json::parse(p.output(), nullptr, false);
  return r;
}

std::map<std::string, json> by_name(const json& report) {
  std::map<std::string, json> out;
  for (const auto& c : report.at("cases")) out[c.at("name").get<std::string>()] = c;
  return out;
}

TEST(AcceptOverBus, TheDemoSuitesCasesPassFailAndTripAsExpectedAndTheJunitCountsMatch) {
  const std::string junit = ::testing::TempDir() + "/ci-demo-" + std::to_string(getpid()) + ".xml";
  const accept_run r = rig_accept({kDemoSuite, "--spawn-local", "--local-rigs", "2", "--junit", junit});
  ASSERT_FALSE(r.report.is_discarded());
  EXPECT_EQ(r.exit_code, 1) << r.report.dump(2);  // the mistuned case fails
  auto cases = by_name(r.report);
  ASSERT_EQ(cases.size(), 4u) << r.report.dump(2);
  EXPECT_EQ(cases["d-well-tuned"]["status"], "passed") << cases["d-well-tuned"].dump(2);
  EXPECT_EQ(cases["d-mistuned"]["status"], "failed");
  const std::string why = cases["d-mistuned"]["reason"].get<std::string>();
  EXPECT_EQ(why.rfind("overshoot ", 0), 0u) << why;
  EXPECT_NE(why.find(" % > 25 %"), std::string::npos) << why;
  // The gain fault: the controller drives twice the current it reads into a 30 A protection.
  const json& trip = cases["d-gain-fault-trips"];
  EXPECT_EQ(trip["status"], "passed") << trip.dump(2);
  EXPECT_EQ(trip["measured"]["trip"], "over_current");
  ASSERT_TRUE(trip["measured"]["trip_time_s"].is_number()) << trip.dump(2);
  EXPECT_GT(trip["measured"]["trip_time_s"].get<double>(), 0.0);
  EXPECT_LE(trip["measured"]["trip_time_s"].get<double>(), 0.01);
  EXPECT_NE(trip["injected_faults"].get<std::string>().find("sensor_gain currents 0.5"), std::string::npos) << trip.dump(2);
  EXPECT_EQ(cases["q-silent-controller"]["status"], "passed") << cases["q-silent-controller"].dump(2);
  EXPECT_EQ(cases["q-silent-controller"]["measured"]["trip"], "watchdog");
  // Every case ended with the drive de-energised, confirmed.
  for (const auto& [name, c] : cases) {
    EXPECT_EQ(c["de_energised"]["acknowledged"], true) << name;
    EXPECT_EQ(c["de_energised"]["inverter_off"], true) << name;
  }
  EXPECT_EQ(r.report["counts"], json({{"tests", 4}, {"passed", 3}, {"failed", 1}, {"errors", 0}}));

  const std::string xml = read(junit);
  EXPECT_EQ(attribute(xml, "testsuites", "tests"), "4") << xml;
  EXPECT_EQ(attribute(xml, "testsuites", "failures"), "1");
  EXPECT_EQ(attribute(xml, "testsuites", "errors"), "0");
  EXPECT_EQ(attribute(xml, "failure", "message"), xml_attr_escaped(why)) << xml;
}

TEST(AcceptOverBus, ShardsOneAndTwoOfTwoTogetherRunEveryCaseExactlyOnce) {
  const accept_run one = rig_accept({kDemoSuite, "--spawn-local", "--shard", "1/2"});
  const accept_run two = rig_accept({kDemoSuite, "--spawn-local", "--shard", "2/2"});
  std::multiset<std::string> names;
  std::set<std::size_t> indices;
  for (const auto* r : {&one, &two}) {
    ASSERT_FALSE(r->report.is_discarded());
    for (const auto& c : r->report["cases"]) names.insert(c["name"].get<std::string>()), indices.insert(c["index"].get<std::size_t>());
  }
  EXPECT_EQ(names, (std::multiset<std::string>{"d-well-tuned", "d-mistuned", "d-gain-fault-trips", "q-silent-controller"}));
  EXPECT_EQ(indices, (std::set<std::size_t>{0, 1, 2, 3}));
  // Shard 1 has cases 0 and 2 (both pass), shard 2 cases 1 and 3 (the mistuned one fails).
  EXPECT_EQ(one.exit_code, 0) << one.report.dump(2);
  EXPECT_EQ(two.exit_code, 1) << two.report.dump(2);
}

TEST(AcceptOverBus, TheBrokenFirmwareFailsTheShippedSuiteTheCorrectPassesAndHistoryShowsBoth) {
  // A bench: one plant, its controller "flashed" with the correct firmware, then the broken one.
  const std::string rig = testing::unique_rig_id("accept");
  const std::string url = testing::test_lcm_url();
  const std::string store = ::testing::TempDir() + "/accept-history-" + std::to_string(getpid()) + ".sqlite";
  std::remove(store.c_str());
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "lockstep", "--lcm-url", url});
  accept_run good, bad;
  {
    testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url});
    good = rig_accept({kShippedSuite, "--rig-id", rig, "--store", store});
    ctrl.terminate();
    ctrl.wait(5s);
  }
  {
    testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--defect", "current-sensor-sign"});
    bad = rig_accept({kShippedSuite, "--rig-id", rig, "--store", store});
    ctrl.terminate();
    ctrl.wait(5s);
  }
  ASSERT_FALSE(good.report.is_discarded());
  ASSERT_FALSE(bad.report.is_discarded());
  EXPECT_EQ(good.exit_code, 0) << good.report.dump(2);
  EXPECT_EQ(bad.exit_code, 1) << bad.report.dump(2);
  const std::string good_id = good.report["firmware_id"].get<std::string>();
  const std::string bad_id = bad.report["firmware_id"].get<std::string>();
  EXPECT_EQ(bad_id, good_id + "+defect-current-sensor-sign");
  // The unsaturated steps run away into the over-current protection; the
  // saturated one (8 V: at most 16 A through 0.5 ohm) cannot reach it and never settles.
  for (const auto& c : bad.report["cases"]) EXPECT_EQ(c["status"], "failed") << c.dump(2);
  const auto bad_cases = by_name(bad.report);
  EXPECT_EQ(bad_cases.at("d-step-5a")["measured"]["trip"], "over_current");
  EXPECT_EQ(bad_cases.at("q-step-5a")["measured"]["trip"], "over_current");

  testing::child_process history({RELAYRIG_RIG, "history", "ema-current-loops", "--store", store, "--json"});
  ASSERT_EQ(history.wait(20s), 0);
  const json h = json::parse(history.output());
  ASSERT_EQ(h["firmware_ids"].size(), 2u) << h.dump(2);
  EXPECT_EQ(h["firmware_ids"][0]["firmware_id"], good_id);
  EXPECT_EQ(h["firmware_ids"][1]["firmware_id"], bad_id);
  ASSERT_EQ(h["regressions"].size(), good.report["cases"].size()) << h.dump(2);
  for (const auto& reg : h["regressions"]) {
    EXPECT_EQ(reg["from"], good_id);
    EXPECT_EQ(reg["to"], bad_id);
    if (reg["case"] == "d-step-5a") {
      EXPECT_EQ(reg["metrics"]["trip"], json({"none", "over_current"})) << reg.dump(2);
    }
  }
  testing::child_process table({RELAYRIG_RIG, "history", kShippedSuite, "--store", store});
  ASSERT_EQ(table.wait(20s), 0);
  EXPECT_NE(table.output().find("d-step-5a: passed on " + good_id + ", failed on " + bad_id), std::string::npos)
      << table.output();
}

TEST(AcceptOverBus, ATunedCaseRunsItsCampaignAndStepsWithTheGainsItChose) {
  const accept_run r =
      rig_accept({std::string(RELAYRIG_SOURCE_DIR) + "/rig/suites/ema-tuned-current-loop.json", "--spawn-local"});
  ASSERT_FALSE(r.report.is_discarded());
  EXPECT_EQ(r.exit_code, 0) << r.report.dump(2);
  const json& c = r.report["cases"].at(0);
  // The design of seed 1's method for 60 deg, scored on the plant's true sampled
  // loop: the Fourier estimate is exact for a sampled linear plant, so the margin
  // is met to the sensor noise's effect on the point (measured 60.07 deg).
  ASSERT_TRUE(c["measured"]["achieved_phase_margin_deg"].is_number()) << c.dump(2);
  EXPECT_NEAR(c["measured"]["achieved_phase_margin_deg"].get<double>(), 60.0, 1.0);
  EXPECT_GT(c["gains"]["kp"].get<double>(), 0.0);
  EXPECT_GT(c["gains"]["ki"].get<double>(), 0.0);
  EXPECT_TRUE(c["measured"]["bandwidth_hz"].is_number());
}

// stderr and stdout of a command, and its exit code.
std::pair<int, std::string> run_merged(const std::string& command) {
  testing::child_process p({"/bin/sh", "-c", command + " 2>&1"});
  const int code = p.wait(30s);
  return {code, p.output()};
}

TEST(AcceptOverBus, ABadSuiteExitsTwoNamingTheFieldBeforeAnythingStarts) {
  const std::string dir = ::testing::TempDir();
  struct bad_case {
    const char* file;
    const char* text;
    const char* named;
  } cases[] = {
      {"unknown.json",
       R"({"suite":"s","preset":"ema-pmsm-10pp","cases":[{"name":"c","loop":"current_d","gains":{"kp":4,"ki":1000},
           "step":{"amplitude":2,"duration_s":0.02},"expect":{"overshot_pct_max":25}}]})",
       "cases[0].expect.overshot_pct_max: unknown field"},
      {"type.json",
       R"({"suite":"s","preset":"ema-pmsm-10pp","cases":[{"name":"c","loop":"current_d","gains":{"kp":"4","ki":1000},
           "step":{"amplitude":2,"duration_s":0.02},"expect":{}}]})",
       "cases[0].gains.kp: expected a number, got \"4\""},
      {"nan.json",
       R"({"suite":"s","preset":"ema-pmsm-10pp","cases":[{"name":"c","loop":"current_d","gains":{"kp":4,"ki":1000},
           "step":{"amplitude":"NaN","duration_s":0.02},"expect":{}}]})",
       "cases[0].step.amplitude: expected a number, got \"NaN\""},
  };
  for (const auto& c : cases) {
    const std::string path = dir + "/" + std::to_string(getpid()) + "-" + c.file;
    std::ofstream(path) << c.text;
    const auto [code, out] = run_merged(std::string(RELAYRIG_RIG) + " accept " + path + " --spawn-local --lcm-url '" +
                                        testing::test_lcm_url() + "'");
    EXPECT_EQ(code, 2) << out;
    EXPECT_NE(out.find("error: " + path + ": " + c.named), std::string::npos) << out;
    EXPECT_EQ(out.find("rig accept s:"), std::string::npos) << "nothing ran: " << out;
  }
  const auto [shard_code, shard_out] = run_merged(std::string(RELAYRIG_RIG) + " accept " + kDemoSuite + " --rig-id x --shard 3/2");
  EXPECT_EQ(shard_code, 2);
  EXPECT_NE(shard_out.find("error: --shard: expected I/N with 1 <= I <= N"), std::string::npos) << shard_out;
  const auto [defect_code, defect_out] = run_merged(std::string(RELAYRIG_RIG) + " ctrl --rig-id x --defect bogus");
  EXPECT_EQ(defect_code, 2);
  EXPECT_NE(defect_out.find("error: --defect: expected one of none, current-sensor-sign, no-anti-windup, got 'bogus'"),
            std::string::npos)
      << defect_out;
}

}  // namespace
}  // namespace relayrig
