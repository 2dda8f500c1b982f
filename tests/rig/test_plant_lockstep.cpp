// plantsim and the emulated controller as two processes on the real UDP
// multicast bus, in lockstep for 100,000 steps: no step lost, duplicated or
// reordered, for a drive preset (converter delay: two steps in flight) and for
// the first-order plant (one in flight). Throughput is measured by
// scripts/bench.sh, not asserted here.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/child_process.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;

nlohmann::json run_lockstep(const std::string& preset, int steps) {
  const std::string rig = testing::unique_rig_id("ls-" + preset.substr(0, 8));
  const std::string url = testing::test_lcm_url();
  testing::child_process ctrl({RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--idle-exit", "2"});
  testing::child_process plant({RELAYRIG_PLANTSIM, "run", "--preset", preset, "--rig-id", rig, "--mode", "lockstep",
                                "--lcm-url", url, "--steps", std::to_string(steps)});
  const int rc = plant.wait(120s);
  EXPECT_EQ(rc, 0) << plant.output();
  EXPECT_EQ(ctrl.wait(10s), 0);
  auto summary = nlohmann::json::parse(plant.output(), nullptr, false);
  EXPECT_FALSE(summary.is_discarded()) << plant.output();
  return summary;
}

void expect_clean(const nlohmann::json& s, int steps) {
  EXPECT_EQ(s.value("steps", -1), steps);
  EXPECT_EQ(s.value("lost_answers", -1), 0);
  EXPECT_EQ(s.value("duplicate_answers", -1), 0);
  EXPECT_EQ(s.value("reordered_answers", -1), 0);
  EXPECT_EQ(s.value("watchdog_trips", -1), 0);
  EXPECT_EQ(s.value("faults", -1), 0);
  EXPECT_EQ(s.value("rejected_commands", -1), 0);
  // Every step integrated with the controller's answer, none with a held one.
  EXPECT_GE(s.value("answers_accepted", 0), steps - 1);
  EXPECT_EQ(s.value("late_commands", -1), 0);
}

TEST(PlantLockstep, DrivePresetRunsHundredThousandStepsWithTwoInFlightAndNothingLost) {
  const auto s = run_lockstep("ema-pmsm-10pp", 100000);
  EXPECT_EQ(s.value("converter_delay_steps", -1), 1);
  expect_clean(s, 100000);
}

TEST(PlantLockstep, FirstOrderPlantRunsHundredThousandStepsWithOneInFlightAndNothingLost) {
  const auto s = run_lockstep("seed1-first-order", 100000);
  EXPECT_EQ(s.value("converter_delay_steps", -1), 0);
  expect_clean(s, 100000);
}

}  // namespace
}  // namespace relayrig
