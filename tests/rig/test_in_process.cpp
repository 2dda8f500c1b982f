// `rig tune --in-process` as a user runs it (issue 8, item 4): the request's
// preset and the emulated firmware simulated inside rig tune's own process,
// no bus and no other process, the same JSON document as --spawn-local. The
// over-the-bus twin of the first case is in test_cascade_over_bus.cpp
// (Seed1Table1...: the in-process table equals the spawn-local one).
#include <unistd.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "support/child_process.hpp"
#include "support/seed1_table1.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

struct tune_run {
  int exit_code = 0;
  json out;
  std::string text;
};

tune_run run_in_process(const std::vector<std::string>& args, std::chrono::seconds timeout = 60s) {
  std::vector<std::string> argv{RELAYRIG_RIG, "tune", "--in-process", "--log-level", "warn"};
  argv.insert(argv.end(), args.begin(), args.end());
  testing::child_process tune(argv);
  tune_run r;
  r.exit_code = tune.wait(timeout);
  r.text = tune.output();
  r.out = json::parse(r.text, nullptr, false);
  return r;
}

std::string shipped(const std::string& name) { return std::string(RELAYRIG_SOURCE_DIR) + "/rig/campaigns/" + name; }

// Seed 1 Table 1 (phi_m = 60 deg, tau = 80..720 us): the printed periods and
// phases, and the same table on two in-process rigs as on one (the
// first-order preset has no sensor noise: every number is the same).
TEST(InProcess, Seed1Table1GivesThePrintedTableOnOneRigAndTheSameOnTwo) {
  const tune_run one = run_in_process({"--request", shipped("seed1-table1.json")});
  const tune_run two = run_in_process({"--request", shipped("seed1-table1.json"), "--rigs", "2"});
  ASSERT_FALSE(one.out.is_discarded()) << one.text;
  ASSERT_FALSE(two.out.is_discarded()) << two.text;
  ASSERT_EQ(one.exit_code, 0) << one.out.value("error", "");
  ASSERT_EQ(two.exit_code, 0) << two.out.value("error", "");
  ASSERT_EQ(one.out["points"].size(), 5u);
  ASSERT_EQ(two.out["points"].size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) {
    const json& p = one.out["points"][i];
    EXPECT_EQ(p["period_samples"].get<double>(), testing::kSeed1Table1Periods[i]) << p.dump();
    EXPECT_NEAR(p["df"]["phase"].get<double>(), testing::kSeed1Table1Phases[i], testing::kSeed1Table1PhaseTolRad)
        << p.dump();
    EXPECT_NEAR(p["designs"][0]["achieved_phase_margin_deg"].get<double>(), 60.0, 0.5) << p.dump();
    const json& q = two.out["points"][i];
    EXPECT_EQ(q["fourier"], p["fourier"]) << i;
    EXPECT_EQ(q["designs"][0]["kp"], p["designs"][0]["kp"]) << i;
    EXPECT_EQ(q["designs"][0]["validation"], p["designs"][0]["validation"]) << i;
  }
  EXPECT_EQ(one.out["de_energised"]["acknowledged"], true);
  EXPECT_EQ(one.out["de_energised"]["inverter_off"], true);
}

// The shipped PMSM cascade, 5 x 5 per loop, with the preset's noise, offsets
// and gain errors on: every design validated by a step on the simulated rig,
// the margins on the true loops, the identified points against the truth.
TEST(InProcess, ThePmsmCascadeValidatesEveryDesignAndHitsTheRequestedMargins) {
  const tune_run run = run_in_process({"--request", shipped("pmsm-cascade.json")});
  ASSERT_FALSE(run.out.is_discarded()) << run.text;
  ASSERT_EQ(run.exit_code, 0) << run.out.value("error", "");
  const json& out = run.out;
  ASSERT_EQ(out["stages"].size(), 3u);
  for (const char* loop : {"current_d", "current_q", "speed"}) EXPECT_TRUE(out["chosen"].contains(loop)) << loop;
  int current_designs = 0, speed_designs = 0;
  double overshoot_gap_sum = 0.0;
  for (const json& s : out["stages"]) {
    const bool speed = s["loop"] == "speed";
    for (const json& p : s["points"]) {
      // Identified points against the truth (sampled loop of the firmware as it runs).
      ASSERT_TRUE(p["truth"].is_object()) << p.dump();
      EXPECT_NEAR(p["fourier"]["magnitude"].get<double>() / p["truth"]["magnitude"].get<double>(), 1.0, 0.02)
          << s["loop"] << " delay " << p["delay_samples"];
      EXPECT_NEAR(p["fourier"]["phase"].get<double>(), p["truth"]["phase"].get<double>(), 0.02)
          << s["loop"] << " delay " << p["delay_samples"];
      for (const json& d : p["designs"]) {
        if (!d.contains("kp")) continue;  // not reachable at this point
        ASSERT_TRUE(d["validation"].is_object()) << d.dump();
        // Current loops: within 1 deg on the sampled loop; the speed loop: within 2 deg on the true model.
        EXPECT_NEAR(d["achieved_phase_margin_deg"].get<double>(), d["phase_margin_deg"].get<double>(), speed ? 2.0 : 1.0)
            << s["loop"] << " delay " << p["delay_samples"];
        if (speed) {
          ++speed_designs;
          overshoot_gap_sum += std::abs(d["validation"]["overshoot_pct"].get<double>() -
                                        d["predicted"]["overshoot_pct"].get<double>());
        } else {
          ++current_designs;
        }
      }
    }
  }
  // Seed 2's designs on each stage's fitted model (two per stage in the shipped
  // request), each validated by the same step on the rig: the measured
  // overshoot against the fitted model's prediction. The current steps are
  // measured on noisy current sensors, whose noise lifts the measured peak: the
  // phase-margin designs of the same stages are measured 2-5 points above the
  // truth's prediction on average; within 3 points on average, 5 at most.
  int seed2_designs = 0;
  double seed2_gap_sum = 0.0;
  for (const json& s : out["stages"]) {
    ASSERT_TRUE(s.contains("pole_placement")) << s["loop"];
    EXPECT_EQ(s["pole_placement"].size(), 2u) << s["loop"];
    for (const json& d : s["pole_placement"]) {
      ASSERT_FALSE(d.contains("failure")) << d.dump();
      EXPECT_EQ(d["method"], "lambert_w");
      EXPECT_EQ(d["dominant"], true) << d.dump();
      ASSERT_TRUE(d["validation"].is_object()) << d.dump();
      const double gap =
          d["validation"]["overshoot_pct"].get<double>() - d["model_predicted"]["overshoot_pct"].get<double>();
      EXPECT_LT(std::abs(gap), 5.0) << s["loop"] << " " << d.dump();
      seed2_gap_sum += std::abs(gap);
      ++seed2_designs;
    }
  }
  ASSERT_EQ(seed2_designs, 6);
  EXPECT_LT(seed2_gap_sum / seed2_designs, 3.0);
  EXPECT_GE(current_designs, 25);
  EXPECT_GE(speed_designs, 25);
  // The speed steps' measured overshoot against the prediction on the true loop, on average.
  ASSERT_GT(speed_designs, 0);
  EXPECT_LT(overshoot_gap_sum / speed_designs, 3.0);
  EXPECT_EQ(out["de_energised"].dump().find("false"), std::string::npos) << out["de_energised"].dump();
}

// A relay test that trips the plant's over-current protection ends the
// campaign with the plant's reason, and the simulated drive is left off.
// 150 V at 7 samples of delay (|P| 0.27 A/V) peaks at 32.4 A on a phase, above
// the 30 A trip, even with the uncalibrated controller's vector 0.3 rad off
// phase a (cos 0.3 of it on that phase); at 1 sample (|P| 0.13 A/V) the turned
// vector's peak stays under the trip.
TEST(InProcess, ARelayThatTripsOverCurrentEndsTheCampaignWithTheReasonAndTheInverterOff) {
  const tune_run run = run_in_process(
      {"--preset", "ema-pmsm-10pp", "--loop", "current_d", "--delays", "7", "--relay-amplitude", "150"});
  ASSERT_FALSE(run.out.is_discarded()) << run.text;
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_EQ(run.out["status"], "failed");
  EXPECT_EQ(run.out["error"].get<std::string>().rfind("over_current: phase current", 0), 0u) << run.out["error"];
  EXPECT_EQ(run.out["de_energised"]["inverter_off"], true);
  EXPECT_TRUE(run.out["de_energised"].contains("plant_fault"));
}

// Relay auto-ranging: from a relay too small to oscillate cleanly against the
// current sensors' noise and offsets, short tests raise U until the d-axis
// current oscillates by the target at the longest delay; the grid then runs at
// that U, and no point's oscillation exceeds the target's band.
TEST(InProcess, RelayAutoRangingRaisesUUntilTheOscillationReachesItsTargetAndTheGridRunsAtIt) {
  const std::string request = ::testing::TempDir() + "auto-range-" + std::to_string(getpid()) + ".json";
  std::ofstream(request) << R"({"loop": "current_d", "preset": "ema-pmsm-10pp", "delays_samples": [1, 3, 5],
    "phase_margins_deg": [60], "relay_amplitude": 0.5, "relay_target_amplitude": 2.0})";
  const tune_run run = run_in_process({"--request", request});
  ASSERT_FALSE(run.out.is_discarded()) << run.text;
  ASSERT_EQ(run.exit_code, 0) << run.out.value("error", "");
  const json& ranging = run.out["stages"][0]["relay_ranging"];
  ASSERT_TRUE(ranging.is_object()) << run.out["stages"][0].dump();
  const json& tests = ranging["tests"];
  ASSERT_GE(tests.size(), 2u) << ranging.dump();
  for (std::size_t i = 1; i < tests.size(); ++i) {
    EXPECT_GT(tests[i]["relay_amplitude"].get<double>(), tests[i - 1]["relay_amplitude"].get<double>()) << ranging.dump();
    EXPECT_LE(tests[i]["relay_amplitude"].get<double>(), 4.0 * tests[i - 1]["relay_amplitude"].get<double>() + 1e-12);
  }
  const double last = tests.back()["amplitude"].get<double>();
  EXPECT_GE(last, 0.8 * 2.0) << ranging.dump();
  EXPECT_LE(last, 1.25 * 2.0) << ranging.dump();
  EXPECT_EQ(ranging["relay_amplitude"], tests.back()["relay_amplitude"]);
  // The grid at that U: the longest delay's oscillation is the ranged one (the same
  // test, longer), the shorter delays' smaller.
  const json& points = run.out["points"];
  ASSERT_EQ(points.size(), 3u);
  EXPECT_NEAR(points[2]["amplitude"].get<double>(), last, 0.05 * last);
  EXPECT_LT(points[0]["amplitude"].get<double>(), points[2]["amplitude"].get<double>());
}

// rig accept --in-process: the shipped fault suite passes with its injected
// faults acting in plant time (a current-sensor gain trips over-current, a
// silent controller trips the lockstep watchdog), and the broken firmware
// variant fails the shipped current-loop suite, as over the bus.
TEST(InProcess, AcceptanceSuitesRunInProcessWithTheirFaultsAndTheBrokenFirmwareFails) {
  const std::string suites = std::string(RELAYRIG_SOURCE_DIR) + "/rig/suites/";
  const std::string junit = ::testing::TempDir() + "in-process-" + std::to_string(getpid()) + ".xml";
  testing::child_process faults({RELAYRIG_RIG, "accept", suites + "ema-faults.json", "--in-process", "--json", "--junit", junit});
  ASSERT_EQ(faults.wait(60s), 0) << faults.output();
  const json report = json::parse(faults.output(), nullptr, false);
  ASSERT_TRUE(report.is_object()) << faults.output();
  ASSERT_EQ(report["cases"].size(), 3u);
  std::map<std::string, std::string> trips;
  for (const json& c : report["cases"]) {
    EXPECT_EQ(c["status"], "passed") << c.dump();
    trips[c["name"]] = c["measured"].value("trip", "");
  }
  EXPECT_EQ(trips["sensor-gain-over-current"], "over_current");
  EXPECT_EQ(trips["controller-silent-watchdog"], "watchdog");
  std::ifstream xml(junit);
  const std::string text((std::istreambuf_iterator<char>(xml)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("tests=\"3\""), std::string::npos) << text;
  EXPECT_NE(text.find("failures=\"0\""), std::string::npos) << text;

  testing::child_process broken({RELAYRIG_RIG, "accept", suites + "ema-current-loops.json", "--in-process",
                                 "--local-defect", "current-sensor-sign", "--json"});
  EXPECT_EQ(broken.wait(60s), 1) << broken.output();
  const json failed = json::parse(broken.output(), nullptr, false);
  ASSERT_TRUE(failed.is_object()) << broken.output();
  for (const json& c : failed["cases"]) EXPECT_EQ(c["status"], "failed") << c.dump();
  testing::child_process good({RELAYRIG_RIG, "accept", suites + "ema-current-loops.json", "--in-process"});
  EXPECT_EQ(good.wait(60s), 0) << good.output();
}

TEST(InProcess, BadFlagsExitTwoNamingTheFlagBeforeAnythingRuns) {
  struct bad_case {
    std::vector<std::string> args;
    const char* says;
  };
  const bad_case cases[] = {
      {{"--loop", "current_d"}, "--in-process: needs the plantsim preset to run"},
      {{"--preset", "ema-pmsm-10pp", "--rig-id", "bench1"}, "--in-process: runs a rig of its own"},
      {{"--preset", "no-such-preset", "--loop", "current_d"}, "preset: "},
      {{"--preset", "ema-pmsm-10pp", "--rigs", "9"}, "--rigs"},
  };
  // rig accept --in-process beside a rig on the bus: one or the other.
  testing::child_process both({"/bin/sh", "-c", std::string(RELAYRIG_RIG) + " accept " + RELAYRIG_SOURCE_DIR +
                                                    "/rig/suites/ema-faults.json --in-process --rig-id bench1 2>&1"});
  EXPECT_EQ(both.wait(20s), 2) << both.output();
  EXPECT_NE(both.output().find("--in-process: expected either --in-process or --rig-id/--rigs, got both"),
            std::string::npos)
      << both.output();
  for (const auto& c : cases) {
    std::string cmd = std::string(RELAYRIG_RIG) + " tune --in-process";
    for (const auto& a : c.args) cmd += " " + a;
    testing::child_process tune({"/bin/sh", "-c", cmd + " 2>&1"});
    EXPECT_EQ(tune.wait(20s), 2) << cmd << "\n" << tune.output();
    EXPECT_NE(tune.output().find(c.says), std::string::npos) << cmd << "\n" << tune.output();
  }
}

// Seed 1 step 5 on a single loop ("delay_search" in the request) on seed 1's
// first-order plant: the bisection over 1..20 samples for 390 Hz at 45 deg, each
// probe's bandwidth on the model fitted to the points so far, finds delay 9 in 7
// relay tests where the grid would run 20; the truth, which the search never
// reads, agrees (delay 9's design reaches 405 Hz on the true loop, delay 10's
// 371 Hz). A target no delay meets is named with the shortest delay's bandwidth.
TEST(InProcess, ASingleLoopsDelaySearchFindsTheLongestDelayMeetingTheBandwidthOrSaysWhyNone) {
  json request{{"loop", "scalar"},          {"preset", "seed1-first-order"}, {"delays_samples", {1, 20}},
               {"phase_margins_deg", {45}}, {"relay_amplitude", 5},          {"delay_search", {{"bandwidth_hz", 390}}}};
  const std::string path = ::testing::TempDir() + "delay-search-" + std::to_string(getpid()) + ".json";
  std::ofstream(path) << request.dump();
  const tune_run found = run_in_process({"--request", path});
  ASSERT_FALSE(found.out.is_discarded()) << found.text;
  ASSERT_EQ(found.exit_code, 0) << found.out.value("error", "");
  const json& search = found.out["stages"][0]["delay_search"];
  const json& chosen = found.out["chosen"]["scalar"];
  ASSERT_TRUE(chosen.is_object()) << found.out.dump();
  EXPECT_EQ(chosen["delay_samples"], 9) << search.dump();
  EXPECT_EQ(search["relay_tests"], 7);
  EXPECT_EQ(search["delays_in_range"], 20);
  EXPECT_TRUE(search["monotone"].get<bool>());
  EXPECT_GE(chosen["model_bandwidth_hz"].get<double>(), 390.0);
  ASSERT_EQ(found.out["points"].size(), 7u);
  int previous = -1;
  for (const auto& p : found.out["points"]) {
    const int m = p["delay_samples"].get<int>();
    EXPECT_GT(m, previous) << "the points are the probes in delay order";
    previous = m;
    // Ground truth, for the score only: the true loop's bandwidth of each probe's design.
    if (m == 9) {
      EXPECT_GE(p["designs"][0]["bandwidth_hz"].get<double>(), 390.0) << p.dump();
    }
    if (m == 10) {
      EXPECT_LT(p["designs"][0]["bandwidth_hz"].get<double>(), 390.0) << p.dump();
    }
    EXPECT_EQ(p["designs"][0].contains("validation"), m == 9) << "the found design alone is stepped";
  }
  request["delay_search"]["bandwidth_hz"] = 1e5;
  std::ofstream(path) << request.dump();
  const tune_run none = run_in_process({"--request", path});
  ASSERT_FALSE(none.out.is_discarded()) << none.text;
  EXPECT_EQ(none.out["status"], "finished");
  EXPECT_TRUE(none.out["chosen"].empty());
  const std::string why = none.out["not_chosen"].value("scalar", "");
  EXPECT_EQ(why.rfind("no delay meets the target 1e+05 Hz: bandwidth: the shortest delay (1 samples) already gives", 0),
            0u) << why;
  EXPECT_EQ(none.out["stages"][0]["delay_search"]["relay_tests"], 2) << "the range's ends, for a model";
}

}  // namespace
}  // namespace relayrig
