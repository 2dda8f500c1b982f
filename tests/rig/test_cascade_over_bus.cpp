// The cascade as a user runs it (issue 8, items 2-4 and 6): `rig tune --request
// F --spawn-local` as its own process starts plantsim and the emulated
// controller as two more, tunes current_d, current_q, then the speed loop with
// the chosen current_q design closed, prints one JSON document and leaves no
// process behind. Fig. 17: on dc-load the speed loop is tuned with the DC load
// machine out and in, and the gains differ by what the load adds (J, B_eq).
#include <dirent.h>
#include <signal.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>

#include "support/child_process.hpp"
#include "support/request_file.hpp"
#include "support/seed1_table1.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

using testing::write_request;

// Processes whose command line names the rig (plantsim's and rig ctrl's --rig-id).
int processes_naming(const std::string& rig_id) {
  int n = 0;
  DIR* d = opendir("/proc");
  while (dirent* e = d ? readdir(d) : nullptr) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    std::ifstream f(std::string("/proc/") + e->d_name + "/cmdline");
    std::string cmd((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    for (char& c : cmd) c = c == '\0' ? ' ' : c;
    n += cmd.find("--rig-id " + rig_id + " ") != std::string::npos;
  }
  if (d) closedir(d);
  return n;
}

struct tune_run {
  int exit_code = 0;
  json out;
};

tune_run run_tune(const std::string& request_path, std::chrono::milliseconds timeout, int rigs = 1) {
  testing::child_process tune({RELAYRIG_RIG, "tune", "--request", request_path, "--spawn-local", "--rigs",
                               std::to_string(rigs), "--lcm-url", testing::test_lcm_url()});
  tune_run r;
  r.exit_code = tune.wait(timeout);
  r.out = json::parse(tune.output(), nullptr, false);
  return r;
}

const json& stage(const json& out, const std::string& loop, bool load_connected = false) {
  for (const auto& s : out.at("stages"))
    if (s.at("loop") == loop && (loop != "speed" || s.at("load_connected") == load_connected)) return s;
  throw std::runtime_error("no stage " + loop);
}

TEST(CascadeOverBus, TunesThePmsmCurrentLoopsThenItsSpeedLoopWithTheChosenCurrentGainsInOneCommand) {
  const json request = json::parse(R"({"loop": "cascade", "preset": "ema-pmsm-10pp",
    "prepare": {"current_offsets": true, "resolver_alignment": {"current_a": 5}},
    "current": {"delays_samples": [1, 3], "phase_margins_deg": [60, 45], "relay_amplitude": 10,
                "lambert_w": [{"zeta": 1.0, "omega_n_dead_time": 0.3}]},
    "speed": {"delays_samples": [3, 4], "phase_margins_deg": [60, 45], "relay_amplitude": 2, "speed_rad_s": 50,
              "record_samples": 700, "validation_samples": 250},
    "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 25}})");
  const tune_run run = run_tune(write_request("pmsm-cascade", request), 200s);
  ASSERT_FALSE(run.out.is_discarded()) << "rig tune printed no JSON";
  ASSERT_EQ(run.exit_code, 0) << run.out.value("error", "");
  const json& out = run.out;
  ASSERT_EQ(out["status"], "finished") << out["error"];
  ASSERT_EQ(out["stages"].size(), 3u);
  EXPECT_GT(out["wall_time_s"].get<double>(), 0.0);
  // The rig it started is gone: plantsim and rig ctrl were stopped and reaped.
  const std::string rig = out["request"]["rig_id"];
  EXPECT_EQ(rig.rfind("local-", 0), 0u) << rig;
  EXPECT_EQ(processes_naming(rig), 0) << rig;

  // The preparation: the controller calibrated its current sensors with the
  // inverter off, then aligned its resolver with the chosen current gains.
  ASSERT_EQ(out["preparation"].size(), 2u) << out["preparation"].dump();
  const json& offsets = out["preparation"][0];
  ASSERT_EQ(offsets["status"], "finished") << offsets.dump();
  EXPECT_EQ(offsets["de_energised"]["inverter_off"], true);
  for (int k = 0; k < 3; ++k) {
    // What the controller subtracts is the mean of its record (the same sum),
    // and within 2 mA of the preset's offset: 0.02 A of noise over 4096
    // samples leaves 0.3 mA (1 sigma); 2 mA is more than 5 sigma.
    EXPECT_EQ(offsets["current_offsets"]["offset_a"][k], offsets["current_offsets"]["record_mean_a"][k]) << k;
    EXPECT_NEAR(offsets["current_offsets"]["offset_a"][k].get<double>(),
                offsets["current_offsets"]["truth_a"][k].get<double>(), 2e-3)
        << k;
  }
  const json& aligned = out["preparation"][1];
  ASSERT_EQ(aligned["status"], "finished") << aligned.dump();
  EXPECT_EQ(aligned["de_energised"]["inverter_off"], true);
  const json& al = aligned["resolver_alignment"];
  EXPECT_NEAR(al["offset_rad"].get<double>(), al["record_estimate_rad"].get<double>(), 1e-12);
  // The resolver is mounted 0.3 rad off; what is left: the dry friction's angle
  // asin(0.02 N m / (1.5 p psi 5 A)) = 6.7 mrad, half a 12-bit LSB (0.77 mrad)
  // of truncation, and the noise over the last quarter (0.05 mrad).
  EXPECT_EQ(al["truth_rad"], 0.3);
  EXPECT_LT(std::abs(al["error_rad"].get<double>()), 0.0075) << al.dump();
  for (const char* loop : {"current_d", "current_q", "speed"}) {
    const json& s = stage(out, loop);
    ASSERT_EQ(s["status"], "finished") << loop << ": " << s["error"];
    EXPECT_EQ(s["de_energised"]["inverter_off"], true) << loop;
    // Every design was validated by a step on the rig, and "achieved" is the
    // exact sampled loop of the firmware's PI on the truth: within the issue's
    // 1 degree for the current loops (a 0.3 % point error moves the margin by
    // about 0.2 degrees) and 2 degrees on the speed loop's true model.
    int validated = 0;
    for (const auto& p : s["points"]) {
      ASSERT_EQ(p["status"], "identified") << loop << ": " << p.dump();
      if (std::string(loop) == "speed") {
        EXPECT_NEAR(p["fourier"]["magnitude"].get<double>() / p["truth"]["magnitude"].get<double>(), 1.0, 0.02);
        EXPECT_NEAR(p["fourier"]["phase"].get<double>(), p["truth"]["phase"].get<double>(), 0.02);
      }
      for (const auto& d : p["designs"]) {
        const double tolerance_deg = std::string(loop) == "speed" ? 2.0 : 1.0;
        EXPECT_NEAR(d["achieved_phase_margin_deg"].get<double>(), d["phase_margin_deg"].get<double>(), tolerance_deg)
            << loop << ": " << d.dump();
        validated += d.contains("validation");
      }
    }
    EXPECT_EQ(validated, 4) << loop;
    // Seed 2 in the loop: a Lambert-W design on the model fitted to the current
    // loop's two points, stepped on the rig like the others; its measured
    // overshoot against the fitted model's prediction (the current sensors'
    // noise lifts a measured peak by a few points: within 5).
    if (std::string(loop) != "speed") {
      ASSERT_EQ(s["pole_placement"].size(), 1u) << loop;
      const json& lw = s["pole_placement"][0];
      ASSERT_TRUE(lw["validation"].is_object()) << lw.dump();
      EXPECT_EQ(lw["dominant"], true);
      EXPECT_NEAR(lw["validation"]["overshoot_pct"].get<double>(), lw["model_predicted"]["overshoot_pct"].get<double>(),
                  5.0)
          << loop << ": " << lw.dump();
    }
    // The chosen design is one of the stage's, by the rule, within its bound.
    ASSERT_TRUE(out["chosen"].contains(loop)) << out["chosen"].dump();
    const json& c = out["chosen"][loop];
    EXPECT_EQ(s["chosen"], c);
    EXPECT_LE(c["measured_overshoot_pct"].get<double>(), 25.0);
    bool found = false;
    for (const auto& p : s["points"])
      for (const auto& d : p["designs"])
        found = found || (d["kp"] == c["kp"] && d["ki"] == c["ki"] && p["delay_samples"] == c["delay_samples"]);
    EXPECT_TRUE(found) << c.dump();
  }
  // Seed 1 section 3.2: the speed loop ran with the chosen current_q design closed.
  const json& speed = stage(out, "speed");
  EXPECT_EQ(speed["inner_kp"], out["chosen"]["current_q"]["kp"]);
  EXPECT_EQ(speed["inner_ki"], out["chosen"]["current_q"]["ki"]);
  // SI units: the current loop's K_p in V/A on a 2 mH, 0.5 ohm machine at 80 us
  // is of order L / (a few T_s); the speed loop's in A s/rad of order J w_c / k_t.
  EXPECT_GT(out["chosen"]["current_q"]["kp"].get<double>(), 1.0);
  EXPECT_LT(out["chosen"]["speed"]["kp"].get<double>(), 1.0);
}

TEST(CascadeOverBus, Fig17TheDcLoadMachineInAndOutGivesSpeedGainsThatDifferByItsInertiaAndDamping) {
  const json request = json::parse(R"({"loop": "cascade", "preset": "dc-load",
    "current": {"delays_samples": [1], "phase_margins_deg": [60], "relay_amplitude": 10},
    "speed": [
      {"load_connected": false, "speed_rad_s": 20, "relay_amplitude": 1, "delays_samples": [3], "phase_margins_deg": [60],
       "record_samples": 700, "validation_samples": 250},
      {"load_connected": true, "speed_rad_s": 20, "relay_amplitude": 8, "relay_bias": 10, "delays_samples": [3],
       "phase_margins_deg": [60], "record_samples": 700, "validation_samples": 250}],
    "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 50}})");
  // (The bound is wide: a speed step of about 1 rad/s carries the resolver-
  // difference estimate's noise, 0.1 rad/s rms, into its peak sample; measured
  // 23-30 % against 15 % predicted with the load in. The test is about the gains.)
  const tune_run run = run_tune(write_request("pmfsm-load", request), 200s);
  ASSERT_FALSE(run.out.is_discarded()) << "rig tune printed no JSON";
  ASSERT_EQ(run.exit_code, 0) << run.out.value("error", "");
  const json& out = run.out;
  const json& out_stage = stage(out, "speed", false);
  const json& in_stage = stage(out, "speed", true);
  const json& p_out = out_stage["points"].at(0);
  const json& p_in = in_stage["points"].at(0);
  for (const json* p : {&p_out, &p_in}) {
    ASSERT_EQ((*p)["status"], "identified") << p->dump();
    // The firmware is built for the PMFSM's 7 pole pairs: the identified points
    // are the true loop's (with 10, the speed read 7/10 of the truth).
    EXPECT_NEAR((*p)["fourier"]["magnitude"].get<double>() / (*p)["truth"]["magnitude"].get<double>(), 1.0, 0.02);
    EXPECT_NEAR((*p)["fourier"]["phase"].get<double>(), (*p)["truth"]["phase"].get<double>(), 0.02);
    EXPECT_NEAR((*p)["designs"][0]["achieved_phase_margin_deg"].get<double>(), 60.0, 2.0);
  }
  // The reason is in the table: the load adds its inertia and its braking
  // k_e^2 / (R_a + R_load), and the relay ran about the current that holds w_0.
  EXPECT_GT(p_in["operating_point"]["inertia_kgm2"].get<double>(),
            10.0 * p_out["operating_point"]["inertia_kgm2"].get<double>());
  EXPECT_GT(p_in["operating_point"]["b_eq_nms"].get<double>(), 100.0 * p_out["operating_point"]["b_eq_nms"].get<double>());
  EXPECT_NEAR(p_in["operating_point"]["iq0_a_measured"].get<double>(), p_in["operating_point"]["iq0_a_true"].get<double>(),
              0.05 * p_in["operating_point"]["iq0_a_true"].get<double>());
  // Seed 1 Fig. 17: the same margin takes a far larger K_p with the load in
  // (the plant's gain at the relay's frequency is about J_in/J_out lower).
  ASSERT_TRUE(out["chosen"].contains("speed") && out["chosen"].contains("speed_load_connected")) << out["chosen"].dump();
  EXPECT_GT(out["chosen"]["speed_load_connected"]["kp"].get<double>(), 5.0 * out["chosen"]["speed"]["kp"].get<double>());
  EXPECT_EQ(processes_naming(out["request"]["rig_id"].get<std::string>()), 0);
}

// Seed 1 Table 1 (phi_m = 60 deg, tau = 80..720 us) through the shipped request
// file, on one local rig and with the delays spread over two: the same table;
// and in-process (no bus, no other process) the same table again.
TEST(CascadeOverBus, Seed1Table1ThroughSpawnLocalOnOneRigAndOnTwoGivesTheSameTable) {
  const std::string request = std::string(RELAYRIG_SOURCE_DIR) + "/rig/campaigns/seed1-table1.json";
  const tune_run one = run_tune(request, 60s, 1), two = run_tune(request, 60s, 2);
  testing::child_process local({RELAYRIG_RIG, "tune", "--request", request, "--in-process"});
  ASSERT_EQ(local.wait(30s), 0);
  const json in_process = json::parse(local.output(), nullptr, false);
  ASSERT_FALSE(one.out.is_discarded() || two.out.is_discarded() || in_process.is_discarded());
  ASSERT_EQ(in_process["points"].size(), 5u);
  ASSERT_EQ(one.exit_code, 0) << one.out.value("error", "");
  ASSERT_EQ(two.exit_code, 0) << two.out.value("error", "");
  ASSERT_EQ(one.out["points"].size(), 5u);
  ASSERT_EQ(two.out["points"].size(), 5u);
  std::set<std::string> rigs;
  for (std::size_t i = 0; i < 5; ++i) {
    const json& p = one.out["points"][i];
    const json& q = two.out["points"][i];
    EXPECT_EQ(p["period_samples"].get<double>(), testing::kSeed1Table1Periods[i]) << p.dump();
    EXPECT_NEAR(p["df"]["phase"].get<double>(), testing::kSeed1Table1Phases[i], testing::kSeed1Table1PhaseTolRad)
        << p.dump();
    // Every Fourier design's margin on the exact sampled loop of the firmware's PI.
    EXPECT_NEAR(p["designs"][0]["achieved_phase_margin_deg"].get<double>(), 60.0, 0.5) << p.dump();
    // Two rigs, the same table: same delays, same seeds, the same plant and firmware.
    EXPECT_EQ(q["delay_samples"], p["delay_samples"]);
    EXPECT_EQ(q["index"], p["index"]);
    EXPECT_EQ(q["fourier"], p["fourier"]) << i;
    EXPECT_EQ(q["designs"][0]["kp"], p["designs"][0]["kp"]) << i;
    rigs.insert(q["rig_id"].get<std::string>());
    // In-process: the same plant and firmware code, the same seeds; this plant has no
    // sensor noise, so every number is the same as over the bus, the step tests' too.
    const json& r = in_process["points"][i];
    EXPECT_EQ(r["period_samples"], p["period_samples"]) << i;
    EXPECT_EQ(r["df"], p["df"]) << i;
    EXPECT_EQ(r["fourier"], p["fourier"]) << i;
    EXPECT_EQ(r["designs"], p["designs"]) << i;
  }
  EXPECT_EQ(rigs.size(), 2u) << "the delays were spread over both rigs";
  EXPECT_EQ(two.out["de_energised"]["inverter_off"], true);
  EXPECT_EQ(two.out["de_energised"]["rigs"].size(), 2u);
  for (const auto& r : rigs) EXPECT_EQ(processes_naming(r), 0) << r;
}

// The pid of the process whose command line runs `program` with --rig-id `rig_id`; 0 if none.
pid_t pid_of(const std::string& program, const std::string& rig_id) {
  DIR* d = opendir("/proc");
  pid_t found = 0;
  while (dirent* e = d ? readdir(d) : nullptr) {
    if (e->d_name[0] < '0' || e->d_name[0] > '9') continue;
    std::ifstream f(std::string("/proc/") + e->d_name + "/cmdline");
    std::string cmd((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    for (char& c : cmd) c = c == '\0' ? ' ' : c;
    if (cmd.find(program) != std::string::npos && cmd.find("--rig-id " + rig_id + " ") != std::string::npos)
      found = static_cast<pid_t>(std::stol(e->d_name));
  }
  if (d) closedir(d);
  return found;
}

// A controller that dies mid-cascade ends it at once with the reason, and the
// local rig's plant is stopped too: nothing is left behind.
TEST(CascadeOverBus, AControllerKilledMidCascadeEndsItWithTheReasonAndLeavesNoProcess) {
  const json request = json::parse(R"({"loop": "cascade", "preset": "ema-pmsm-10pp",
    "current": {"delays_samples": [5], "phase_margins_deg": [60], "relay_amplitude": 10, "record_samples": 1000000},
    "speed": {"delays_samples": [3], "relay_amplitude": 2, "speed_rad_s": 50}})");
  testing::child_process tune({RELAYRIG_RIG, "tune", "--request", write_request("killed-ctrl", request), "--spawn-local",
                               "--lcm-url", testing::test_lcm_url()});
  // The local rig's id is local-<rig tune's pid>-0; its controller runs once the rig is up.
  const std::string rig = "local-" + std::to_string(tune.pid()) + "-0";
  pid_t ctrl = 0;
  for (int i = 0; i < 100 && !ctrl; ++i) {
    std::this_thread::sleep_for(50ms);
    ctrl = pid_of("rig ctrl", rig);
  }
  ASSERT_NE(ctrl, 0) << "no rig ctrl for " << rig;
  std::this_thread::sleep_for(3s);  // the relay test of current_d under way (its record outlasts the test)
  ASSERT_EQ(kill(ctrl, SIGKILL), 0);
  // The plant's lockstep watchdog (25 x 20 ms) or the campaign's silence check ends it within seconds.
  EXPECT_EQ(tune.wait(30s), 1);
  const json out = json::parse(tune.output(), nullptr, false);
  ASSERT_TRUE(out.is_object()) << tune.output();
  EXPECT_EQ(out["status"], "failed") << out.dump();
  const std::string error = out["error"];
  EXPECT_EQ(error.rfind("current_d: ", 0), 0u) << error;
  EXPECT_TRUE(error.find("watchdog") != std::string::npos || error.find("silent") != std::string::npos) << error;
  EXPECT_EQ(out["stages"].size(), 1u);
  EXPECT_EQ(processes_naming(rig), 0) << rig;
}

// Relay auto-ranging over LCM: a cascade whose current stages start from 1 V and
// whose speed stage starts from 0.1 A, each raised until its oscillation reaches
// its target (2 A; 5 rad/s) at the stage's longest delay.
TEST(CascadeOverBus, RelayAutoRangingFindsEachStagesAmplitudeOverTheBus) {
  const json request = json::parse(R"({"loop": "cascade", "preset": "ema-pmsm-10pp",
    "current": {"delays_samples": [1, 3], "phase_margins_deg": [60], "relay_amplitude": 1, "relay_target_amplitude": 2},
    "speed": {"delays_samples": [3, 4], "phase_margins_deg": [60], "relay_amplitude": 0.1, "relay_target_amplitude": 5,
              "speed_rad_s": 50, "record_samples": 700, "validation_samples": 250},
    "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 50}})");
  // (The rule's bound is loose: this case is about the ranging, and a speed design
  // of 60 deg, 20 % predicted, measured 25 % with the resolver's noise in its peak.)
  const tune_run run = run_tune(write_request("auto-range", request), 120s);
  ASSERT_FALSE(run.out.is_discarded()) << "rig tune printed no JSON";
  ASSERT_EQ(run.exit_code, 0) << run.out.value("error", "");
  for (const char* loop : {"current_d", "current_q", "speed"}) {
    const json& s = stage(run.out, loop);
    const json& r = s["relay_ranging"];
    ASSERT_TRUE(r.is_object()) << loop;
    const double target = r["target_amplitude"].get<double>();
    const double a = r["tests"].back()["amplitude"].get<double>();
    EXPECT_GE(a, 0.8 * target) << loop << ": " << r.dump();
    EXPECT_LE(a, 1.25 * target) << loop << ": " << r.dump();
    EXPECT_GT(r["relay_amplitude"].get<double>(), r["tests"][0]["relay_amplitude"].get<double>()) << loop;
  }
}

// Seed 1 step 5 as the cascade's delay_search rule, through the shipped request:
// each stage (current_d, current_q, then speed with the found current_q design) bisects over the delays of its range, the bandwidth of a
// probe's design taken on the model fitted to the points identified so far (never
// the truth), in fewer relay tests than the range's grid; it chooses the longest
// delay whose bandwidth on the final model still meets the target, and in-process
// (the same plant and firmware, no bus) the same delay.
TEST(CascadeOverBus, TheDelaySearchRuleChoosesTheLongestDelayMeetingTheBandwidthInFewerRelayTestsThanTheGrid) {
  const std::string request = std::string(RELAYRIG_SOURCE_DIR) + "/rig/campaigns/pmsm-delay-search.json";
  const tune_run run = run_tune(request, 120s);
  testing::child_process local({RELAYRIG_RIG, "tune", "--request", request, "--in-process"});
  ASSERT_EQ(local.wait(60s), 0) << local.output();
  const json in_process = json::parse(local.output(), nullptr, false);
  ASSERT_FALSE(run.out.is_discarded()) << "rig tune printed no JSON";
  ASSERT_EQ(run.exit_code, 0) << run.out.value("error", "");
  for (const char* loop : {"current_d", "current_q", "speed"}) {
    const json& s = stage(run.out, loop);
    ASSERT_EQ(s["status"], "finished") << loop << ": " << s["error"];
    EXPECT_EQ(s["de_energised"]["inverter_off"], true) << loop;
    ASSERT_EQ(s["select"]["rule"], "delay_search");
    const json& search = s["delay_search"];
    ASSERT_TRUE(search.is_object()) << s.dump();
    const double target_hz = search["target_bandwidth_hz"].get<double>();
    EXPECT_DOUBLE_EQ(target_hz, s["select"]["bandwidth_hz"].get<double>());
    // Fewer relay tests than the grid over the range would run; one point per test.
    const int tests = search["relay_tests"].get<int>();
    EXPECT_LT(tests, search["delays_in_range"].get<int>()) << search.dump();
    ASSERT_EQ(s["points"].size(), static_cast<std::size_t>(tests));
    ASSERT_EQ(search["probes"].size(), static_cast<std::size_t>(tests));
    // The range's ends were identified first, so that a model existed at the first decision.
    const json& probes = search["probes"];
    EXPECT_EQ(probes.front()["delay_samples"], search["min_delay_samples"]);
    EXPECT_EQ(probes.back()["delay_samples"], search["max_delay_samples"]);
    EXPECT_EQ(probes.front()["point_index"], 0);
    EXPECT_EQ(probes.back()["point_index"], 1);
    // The points are the probes in delay order, each with its one design at the stage's margin.
    int validated = 0;
    for (std::size_t i = 0; i < s["points"].size(); ++i) {
      const json& p = s["points"][i];
      ASSERT_EQ(p["status"], "identified") << loop << ": " << p.dump();
      EXPECT_EQ(p["delay_samples"], probes[i]["delay_samples"]);
      EXPECT_EQ(p["index"], probes[i]["point_index"]);
      ASSERT_EQ(p["designs"].size(), 1u);
      validated += p["designs"][0].contains("validation");
    }
    // The chosen: the search's delay, the longest probed whose design's bandwidth on
    // the final model meets the target; the next longer delay was probed and misses it
    // (bisection ends on adjacent delays), and the bandwidth fell with the delay.
    EXPECT_TRUE(search["monotone"].get<bool>()) << search.dump();
    const json& chosen = s["chosen"];
    ASSERT_TRUE(chosen.is_object()) << run.out["not_chosen"].dump();
    const int m = chosen["delay_samples"].get<int>();
    EXPECT_EQ(search["delay_samples"], m);
    bool next_probed = m == search["max_delay_samples"].get<int>();
    for (const auto& p : probes) {
      const int d = p["delay_samples"].get<int>();
      if (d == m) {
        EXPECT_GE(p["bandwidth_hz"].get<double>(), target_hz) << p.dump();
        EXPECT_NEAR(p["bandwidth_hz"].get<double>(), chosen["model_bandwidth_hz"].get<double>(), 1e-9 * target_hz);
      }
      if (d > m) {
        EXPECT_LT(p["bandwidth_hz"].get<double>(), target_hz) << p.dump();
      }
      next_probed = next_probed || d == m + 1;
    }
    EXPECT_TRUE(next_probed) << search.dump();
    char target_text[32];
    std::snprintf(target_text, sizeof target_text, "the target %.4g Hz", target_hz);
    EXPECT_NE(chosen["reason"].get<std::string>().find(target_text), std::string::npos) << chosen["reason"];
    // The found design alone was stepped on the rig.
    EXPECT_EQ(validated, 1) << loop;
    EXPECT_TRUE(chosen.contains("measured_overshoot_pct")) << chosen.dump();
    // In-process: the same choice.
    ASSERT_FALSE(in_process.is_discarded());
    EXPECT_EQ(stage(in_process, loop)["chosen"]["delay_samples"], m) << loop;
  }
  EXPECT_EQ(processes_naming(run.out["request"]["rig_id"].get<std::string>()), 0);
}

TEST(CascadeOverBus, BadFlagsAndRequestsExitTwoNamingTheFieldBeforeAnythingStarts) {
  const std::string cascade = write_request("bad-cascade", json::parse(R"({"loop": "cascade", "preset": "ema-pmsm-10pp",
    "current": {}, "speed": {"speed_rad_s": 50}})"));
  const std::string no_preset = write_request("no-preset", json::parse(R"({"loop": "current_d"})"));
  const std::string bad_field =
      write_request("bad-field", json::parse(R"({"loop": "cascade", "current": {"relay_amplitude": -1}, "speed": {}})"));
  struct bad_case {
    std::string args;
    const char* says;
  };
  const bad_case cases[] = {
      {"--request " + cascade + " --spawn-local --delays 1,3", "--delays: a cascade sets it per stage"},
      {"--request " + cascade + " --spawn-local --rig-id bench1", "--spawn-local: runs a rig of its own"},
      {"--request " + no_preset + " --spawn-local", "--spawn-local: needs the plantsim preset to run"},
      {"--request " + bad_field + " --spawn-local --preset ema-pmsm-10pp", "current.relay_amplitude: expected a value"},
      {"--request " + no_preset + " --spawn-local --preset no-such-preset", "preset: plantsim has no preset"},
      {"--request " + no_preset + " --rig-id bench1 --rigs 2", "--rigs: spreads the delays over local rigs"},
  };
  for (const auto& c : cases) {
    testing::child_process tune({"/bin/sh", "-c", std::string(RELAYRIG_RIG) + " tune " + c.args + " 2>&1"});
    EXPECT_EQ(tune.wait(20s), 2) << c.args << "\n" << tune.output();
    EXPECT_NE(tune.output().find(c.says), std::string::npos) << c.args << "\n" << tune.output();
  }
}

}  // namespace
}  // namespace relayrig
