// plantsim and the emulated controller as two processes on the real UDP
// multicast bus, in lockstep for 100,000 steps: no step lost, duplicated or
// reordered, for a drive preset (converter delay: two steps in flight) and for
// the first-order plant (one in flight); and in realtime, with each way `rig
// ctrl --realtime` waits for the sensors (--rt-poll). Throughput and timing are
// measured by scripts/bench.sh, not asserted here.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/child_process.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;

struct lockstep_run {
  nlohmann::json plant;       // plantsim's summary
  nlohmann::json controller;  // rig ctrl's summary
};

lockstep_run run_lockstep(const std::string& preset, int steps) {
  const std::string rig = testing::unique_rig_id("ls-" + preset.substr(0, 8));
  const std::string url = testing::test_lcm_url();
  testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--idle-exit", "2"});
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", preset, "--rig-id", rig, "--mode", "lockstep",
                                "--lcm-url", url, "--steps", std::to_string(steps)});
  EXPECT_EQ(plant.wait(120s), 0) << plant.output();
  EXPECT_EQ(ctrl.wait(10s), 0);
  lockstep_run r{nlohmann::json::parse(plant.output(), nullptr, false),
                 nlohmann::json::parse(ctrl.output(), nullptr, false)};
  EXPECT_FALSE(r.plant.is_discarded()) << plant.output();
  EXPECT_FALSE(r.controller.is_discarded()) << ctrl.output();
  return r;
}

// No step lost, integrated twice or out of order. A scheduler stall may make the
// plant time out and retransmit; the late original answer then arrives as a
// duplicate, which the plant drops: so duplicate answers are allowed exactly as
// far as retransmits explain them, and none of them may be integrated.
void expect_clean(const lockstep_run& r, int steps) {
  const auto& s = r.plant;
  EXPECT_EQ(s.value("steps", -1), steps);
  EXPECT_EQ(s.value("lost_answers", -1), 0);
  EXPECT_EQ(s.value("reordered_answers", -1), 0);
  EXPECT_EQ(s.value("watchdog_trips", -1), 0);
  EXPECT_EQ(s.value("faults", -1), 0);
  EXPECT_EQ(s.value("rejected_commands", -1), 0);
  EXPECT_LE(s.value("duplicate_answers", 0), s.value("retransmits", 0));
  // Every step integrated with the controller's own answer, never a held one.
  EXPECT_GE(s.value("answers_accepted", 0), steps - 1);
  EXPECT_LE(s.value("answers_accepted", 0), steps);
  EXPECT_EQ(s.value("late_commands", -1), 0);
  // The controller computed every published step exactly once (the plant
  // publishes the sensors of the step after its last, too).
  const auto ctrl_steps = r.controller.value("steps", -1);
  EXPECT_GE(ctrl_steps, steps);
  EXPECT_LE(ctrl_steps, steps + 1);
  // A gap the controller saw (a datagram dropped by a starved receiver) was filled by a retransmit.
  EXPECT_LE(r.controller.value("ahead", 0), s.value("retransmits", 0));
}

TEST(PlantLockstep, DrivePresetRunsHundredThousandStepsWithTwoInFlightAndNothingLost) {
  const auto r = run_lockstep("ema-pmsm-10pp", 100000);
  EXPECT_EQ(r.plant.value("converter_delay_steps", -1), 1);
  expect_clean(r, 100000);
}

TEST(PlantLockstep, FirstOrderPlantRunsHundredThousandStepsWithOneInFlightAndNothingLost) {
  const auto r = run_lockstep("seed1-first-order", 100000);
  EXPECT_EQ(r.plant.value("converter_delay_steps", -1), 0);
  expect_clean(r, 100000);
}

// A realtime plant (1 s at 80 us) against `rig ctrl --realtime --rt-poll MODE`:
// `block` waits in ppoll, woken by the plant's send (the default, for a
// controller on the plant's CPU); `spin` busy-polls from just before the
// sensors are due (for a controller on a CPU of its own). SCHED_OTHER and no
// pinning, as every test's realtime processes (docs/realtime.md, "Defaults"):
// what a loaded host costs is the run's verdict, not asserted; a tenth of the
// periods answered is required (as for fw-udp, FwUdpOverBus), where a
// controller that never woke for its sensors answers none.
class PlantRealtime : public ::testing::TestWithParam<std::string> {};

TEST_P(PlantRealtime, RigCtrlAnswersTheSensorsOnTheRealtimePort) {
  constexpr int kSteps = 12500;
  const std::string poll = GetParam();
  const std::string rig = testing::unique_rig_id("rt-" + poll);
  const std::string url = testing::test_lcm_url();
  testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--realtime", "--rt-poll",
                               poll, "--rt-priority", "0", "--rt-cpu", "-1", "--idle-exit", "1"});
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode",
                                "realtime", "--lcm-url", url, "--steps", std::to_string(kSteps), "--rt-priority", "0",
                                "--rt-cpu", "-1"});
  ASSERT_EQ(plant.wait(60s), 0) << plant.output();
  ASSERT_EQ(ctrl.wait(10s), 0) << ctrl.output();
  const auto p = nlohmann::json::parse(plant.output(), nullptr, false);
  const auto c = nlohmann::json::parse(ctrl.output(), nullptr, false);
  ASSERT_FALSE(p.is_discarded()) << plant.output();
  ASSERT_FALSE(c.is_discarded()) << ctrl.output();
  EXPECT_EQ(c["realtime_setup"].value("poll", ""), poll);
  EXPECT_EQ(c.value("transport", ""), "udp");
  EXPECT_GT(p.value("answers_accepted", 0), kSteps / 10) << p.dump();
  EXPECT_GT(c.value("steps", 0), kSteps / 10) << c.dump();
  EXPECT_EQ(p.value("faults", -1), 0) << p.dump();
  ASSERT_TRUE(p.contains("realtime")) << p.dump();
  RecordProperty("verdict", p["realtime"].dump());
}

INSTANTIATE_TEST_SUITE_P(Poll, PlantRealtime, ::testing::Values("block", "spin"));

}  // namespace
}  // namespace relayrig
