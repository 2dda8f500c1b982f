#pragma once
// What a cross-process lockstep run must show, from the JSON summaries of plantsim and of the board
// (fw-udp): the criteria of tests/rig/test_plant_lockstep.cpp.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/child_process.hpp"

namespace relayrig::testing {

using nlohmann::json;

inline json parse(const testing::child_process& p) {
  json j = json::parse(p.output(), nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << p.output();
  return j;
}

// No step lost, integrated twice or out of order (tests/rig/test_plant_lockstep.cpp's criteria).
inline void expect_clean_lockstep(const json& plant, const json& board, int steps) {
  EXPECT_EQ(plant.value("steps", -1), steps);
  EXPECT_EQ(plant.value("lost_answers", -1), 0);
  EXPECT_EQ(plant.value("reordered_answers", -1), 0);
  EXPECT_EQ(plant.value("watchdog_trips", -1), 0);
  EXPECT_EQ(plant.value("faults", -1), 0);
  EXPECT_EQ(plant.value("rejected_commands", -1), 0);
  EXPECT_EQ(plant.value("bus_rejected_messages", -1), 0);  // every answer decoded by liblcm's side
  EXPECT_LE(plant.value("duplicate_answers", 0), plant.value("retransmits", 0));
  EXPECT_GE(plant.value("answers_accepted", 0), steps - 1);
  EXPECT_LE(plant.value("answers_accepted", 0), steps);
  // The board computed every published step exactly once (the plant publishes one past its last).
  EXPECT_GE(board.value("steps", -1), steps);
  EXPECT_LE(board.value("steps", -1), steps + 1);
  EXPECT_LE(board.value("ahead", 0), plant.value("retransmits", 0));
}

}  // namespace relayrig::testing
