// The real LCM UDP multicast provider between two processes (run by ./rig.sh
// test inside a private network namespace with only loopback, ttl=0).
#include <gtest/gtest.h>

#include <chrono>
#include <vector>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "support/child_process.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
using testing::child_process;

// Waits (bounded) until a peer of `role` on `rig` has sent a heartbeat.
bool wait_for_peer(bus::lcm_bus& lcm, bus::heartbeat_monitor& mon, const std::string& rig, const std::string& role,
                   std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    lcm.wait(10ms);
    for (const auto& [key, p] : mon.peers())
      if (p.rig_id == rig && p.role == role) return true;
  }
  return false;
}

TEST(TwoProcessBus, SubscriberReceivesEveryMessageInOrderAndCountsBadOnes) {
  const std::string rig = testing::unique_rig_id("pubsub");
  bus::lcm_bus lcm(testing::test_lcm_url());
  std::vector<std::int64_t> steps;
  lcm.subscribe<scalar_sensors_t>(bus::channel(rig, bus::channel_name::kScalarSensors),
                                  [&](const scalar_sensors_t& s, const bus::message_info&) {
                                    steps.push_back(s.step);
                                    EXPECT_DOUBLE_EQ(s.y, 0.5 * static_cast<double>(s.step));
                                  });
  // 200 good + 5 bad messages fit the subscription's queue (256, bus/lcm_bus.cpp): LCM drops beyond
  // it when the handling thread is starved (a load of 20 on two cores lost 123 of 500), which is
  // LCM's documented rule, not the bus under test.
  child_process peer({RELAYRIG_BUS_TEST_PEER, "publish", testing::test_lcm_url(), rig, "200"});
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < deadline && lcm.total_rejections().total() < 5) lcm.wait(20ms);
  EXPECT_EQ(peer.wait(5s), 0);
  ASSERT_EQ(steps.size(), 200u);
  for (std::size_t i = 0; i < steps.size(); ++i) ASSERT_EQ(steps[i], static_cast<std::int64_t>(i));
  const auto rejected = lcm.total_rejections();
  EXPECT_EQ(rejected.malformed, 3);
  EXPECT_EQ(rejected.foreign_fingerprint, 2);
  std::string channel, kind;
  EXPECT_EQ(lcm.take_rejections(&channel, &kind).total(), 5);
  EXPECT_EQ(channel, bus::channel(rig, bus::channel_name::kScalarSensors));
  EXPECT_EQ(kind, "foreign fingerprint");
}

// One exchange per step with one in flight (no converter delay): the plant waits
// for the answer to the step it just published.
// This process as the plant end, bus_test_peer as the controller end.
class TwoProcessLockstep : public ::testing::Test {
 protected:
  static constexpr int kSteps = 10000;
  void SetUp() override {
    ASSERT_TRUE(wait_for_peer(lcm, monitor, rig, "ctrl", 10s)) << "controller process did not come up";
  }
  const std::string rig = testing::unique_rig_id("lockstep");
  bus::lcm_bus lcm{testing::test_lcm_url()};
  bus::heartbeat_monitor monitor{lcm};
  bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t> plant{
      lcm, bus::channel(rig, bus::channel_name::kScalarSensors), bus::channel(rig, bus::channel_name::kScalarActuation),
      bus::lockstep_config{50ms, 40}};
  child_process peer{{RELAYRIG_BUS_TEST_PEER, "echo-controller", testing::test_lcm_url(), rig, std::to_string(kSteps)}};
};

TEST_F(TwoProcessLockstep, TenThousandExchangesWithoutLossOrReordering) {

  int wrong_answers = 0;
  for (int k = 0; k < kSteps; ++k) {
    scalar_sensors_t s{};
    s.step = k;
    s.utime = k * 80;
    s.y = 0.001 * k;
    ASSERT_TRUE(plant.publish(s));
    scalar_actuation_t a{};
    ASSERT_EQ(plant.wait_for_answer(k, a), bus::wait_status::answered) << "watchdog at step " << k;
    if (a.answers_step != k || a.u != 2.0 * s.y + 1.0) ++wrong_answers;
  }
  EXPECT_EQ(wrong_answers, 0);
  EXPECT_EQ(plant.stats().answers, kSteps);  // every step answered exactly once
  EXPECT_EQ(plant.stats().unexpected, 0);
  EXPECT_EQ(plant.stats().stale, 0);
  // A retransmit can only follow a timeout; each timeout is recovered (answers == steps).
  EXPECT_LE(plant.stats().retransmits, plant.stats().timeouts * 2);
  EXPECT_EQ(peer.wait(10s), 0);
  EXPECT_NE(peer.output().find("\"steps\":10000"), std::string::npos) << peer.output();
  RecordProperty("timeouts", static_cast<int>(plant.stats().timeouts));
}

// Two in flight, as with the converter delay: sensors k+1 are published before
// the answer to k is needed.
TEST_F(TwoProcessLockstep, TwoStepsInFlightKeepOrder) {
  int wrong = 0;
  for (int k = 0; k <= kSteps; ++k) {
    if (k < kSteps) {
      scalar_sensors_t s{};
      s.step = k;
      s.y = 0.001 * k;
      ASSERT_TRUE(plant.publish(s));
    }
    if (k >= 1) {
      scalar_actuation_t a{};
      ASSERT_EQ(plant.wait_for_answer(k - 1, a), bus::wait_status::answered);
      if (a.answers_step != k - 1 || a.u != 2.0 * (0.001 * (k - 1)) + 1.0) ++wrong;
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(plant.stats().answers, kSteps);
  EXPECT_EQ(plant.stats().unexpected, 0);
  EXPECT_EQ(peer.wait(10s), 0);
}

TEST(LockstepWatchdog, SilentControllerTripsTheWatchdogWithinItsBound) {
  const std::string rig = testing::unique_rig_id("silent");
  bus::lcm_bus lcm(testing::test_lcm_url());
  bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t> plant(
      lcm, bus::channel(rig, bus::channel_name::kScalarSensors), bus::channel(rig, bus::channel_name::kScalarActuation),
      bus::lockstep_config{5ms, 4});
  scalar_sensors_t s{};
  s.step = 0;
  plant.publish(s);
  scalar_actuation_t a{};
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(plant.wait_for_answer(0, a), bus::wait_status::watchdog);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);  // bounded: 4 x 5 ms plus scheduling
  EXPECT_EQ(plant.stats().timeouts, 4);
  EXPECT_EQ(plant.stats().retransmits, 3);  // re-published after each timeout but the last
}

}  // namespace
}  // namespace relayrig
