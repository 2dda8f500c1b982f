// The retransmit rule of docs/lcm-contract.md, in one process over memq://:
// a plant that times out re-publishes the unanswered sensors flagged as
// retransmissions; a controller that sees a step it already answered re-sends
// its cached answer without stepping again, and never steps out of order.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <vector>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
const std::string kSensors = bus::channel("unit", bus::channel_name::kScalarSensors);
const std::string kActuation = bus::channel("unit", bus::channel_name::kScalarActuation);

scalar_sensors_t sensors_at(std::int64_t k) {
  scalar_sensors_t s{};
  s.step = k;
  s.utime = k * 80;
  s.y = 0.25 * static_cast<double>(k);
  return s;
}

struct counting_controller {
  std::vector<std::int64_t>* stepped;
  void operator()(const scalar_sensors_t& s, scalar_actuation_t& a) const {
    stepped->push_back(s.step);
    a.u = -s.y;
  }
};

TEST(LockstepController, RetransmittedStepIsAnsweredFromTheCacheWithoutStepping) {
  bus::lcm_bus lcm("memq://");
  std::vector<std::int64_t> stepped;
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, counting_controller> ctrl(
      lcm, kSensors, kActuation, counting_controller{&stepped});
  std::vector<scalar_actuation_t> answers;
  lcm.subscribe<scalar_actuation_t>(kActuation,
                                    [&](const scalar_actuation_t& a, const bus::message_info&) { answers.push_back(a); });
  auto s0 = sensors_at(0);
  lcm.publish(kSensors, s0);
  s0.retransmit = 1;
  lcm.publish(kSensors, s0);
  for (int i = 0; i < 10; ++i) lcm.wait(1ms);

  EXPECT_EQ(stepped, std::vector<std::int64_t>{0});
  ASSERT_EQ(answers.size(), 2u);
  EXPECT_EQ(answers[0].answers_step, 0);
  EXPECT_EQ(answers[1].answers_step, 0);
  EXPECT_EQ(answers[0].u, answers[1].u);
  EXPECT_EQ(ctrl.stats().resent, 1);
  EXPECT_EQ(ctrl.stats().steps, 1);
}

TEST(LockstepController, StepAheadOfTheNextExpectedIsIgnoredUntilTheGapIsFilled) {
  bus::lcm_bus lcm("memq://");
  std::vector<std::int64_t> stepped;
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, counting_controller> ctrl(
      lcm, kSensors, kActuation, counting_controller{&stepped});
  for (std::int64_t k : {0, 2, 1, 2, 3}) lcm.publish(kSensors, sensors_at(k));
  for (int i = 0; i < 20; ++i) lcm.wait(1ms);
  EXPECT_EQ(stepped, (std::vector<std::int64_t>{0, 1, 2, 3}));  // strictly in order, each once
  EXPECT_EQ(ctrl.stats().ahead, 1);
}

TEST(LockstepController, NegativeStepIsIgnoredAndCountedBeforeAndAfterContact) {
  // A step below 0 is no step: before the fix it indexed the answer cache out of bounds.
  bus::lcm_bus lcm("memq://");
  std::vector<std::int64_t> stepped;
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, counting_controller> ctrl(
      lcm, kSensors, kActuation, counting_controller{&stepped});
  for (std::int64_t k : {-1LL, 0LL, 1LL, -9LL, -1000000000000LL, 2LL})
    lcm.publish(kSensors, sensors_at(k));
  for (int i = 0; i < 20; ++i) lcm.wait(1ms);
  EXPECT_EQ(stepped, (std::vector<std::int64_t>{0, 1, 2}));
  EXPECT_EQ(ctrl.stats().stale, 3);
  EXPECT_EQ(ctrl.stats().sessions, 1);
}

TEST(LockstepController, RealtimePlantGapIsSkippedToTheNewestStep) {
  bus::lcm_bus lcm("memq://");
  std::vector<std::int64_t> stepped;
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, counting_controller> ctrl(
      lcm, kSensors, kActuation, counting_controller{&stepped});
  ctrl.set_gap_policy(bus::gap_policy::skip_to_newest);
  for (std::int64_t k : {0, 1, 4, 5, 3}) lcm.publish(kSensors, sensors_at(k));
  for (int i = 0; i < 20; ++i) lcm.wait(1ms);
  EXPECT_EQ(stepped, (std::vector<std::int64_t>{0, 1, 4, 5}));  // 2 and 3 lost: never computed late
  EXPECT_EQ(ctrl.stats().skipped, 2);
  EXPECT_EQ(ctrl.stats().stale, 1);  // 3 arrived after 4 and 5
}

TEST(LockstepPlant, ConfigChangeTakesEffectAtTheNextWait) {
  bus::lcm_bus lcm("memq://");
  bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t> plant(lcm, kSensors, kActuation,
                                                                       bus::lockstep_config{50ms, 100});
  plant.set_config(bus::lockstep_config{1ms, 3});
  plant.publish(sensors_at(0));
  scalar_actuation_t a{};
  EXPECT_EQ(plant.wait_for_answer(0, a), bus::wait_status::watchdog);
  EXPECT_EQ(plant.stats().timeouts, 3);
}

TEST(LockstepController, PlantRestartFromALowerStepStartsANewSession) {
  bus::lcm_bus lcm("memq://");
  std::vector<std::int64_t> stepped;
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, counting_controller> ctrl(
      lcm, kSensors, kActuation, counting_controller{&stepped});
  for (std::int64_t k = 100; k < 120; ++k) lcm.publish(kSensors, sensors_at(k));
  lcm.publish(kSensors, sensors_at(0));
  for (int i = 0; i < 40; ++i) lcm.wait(1ms);
  ASSERT_EQ(stepped.size(), 21u);
  EXPECT_EQ(stepped.back(), 0);
  EXPECT_EQ(ctrl.stats().sessions, 2);
}

TEST(LockstepPlant, TimeoutRepublishesTheUnansweredStepFlaggedAsRetransmit) {
  bus::lcm_bus lcm("memq://");
  bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t> plant(lcm, kSensors, kActuation,
                                                                       bus::lockstep_config{2ms, 10});
  // A lossy controller: the first copy of every step is "lost".
  std::vector<int> seen_retransmit_flags;
  lcm.subscribe<scalar_sensors_t>(kSensors, [&](const scalar_sensors_t& s, const bus::message_info&) {
    seen_retransmit_flags.push_back(s.retransmit);
    if (s.retransmit == 0) return;
    scalar_actuation_t a{};
    a.answers_step = s.step;
    a.u = 7.0;
    lcm.publish(kActuation, a);
  });
  plant.publish(sensors_at(0));
  scalar_actuation_t a{};
  ASSERT_EQ(plant.wait_for_answer(0, a), bus::wait_status::answered);
  EXPECT_EQ(a.u, 7.0);
  EXPECT_EQ(plant.stats().timeouts, 1);
  EXPECT_EQ(plant.stats().retransmits, 1);
  EXPECT_EQ(seen_retransmit_flags, (std::vector<int>{0, 1}));
}

TEST(LockstepPlant, DuplicateStaleAndUnexpectedAnswersAreCountedNotUsed) {
  bus::lcm_bus lcm("memq://");
  bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t> plant(lcm, kSensors, kActuation,
                                                                       bus::lockstep_config{2ms, 3});
  for (std::int64_t k = 0; k < 20; ++k) plant.publish(sensors_at(k));
  auto answer = [&](std::int64_t k, double u) {
    scalar_actuation_t a{};
    a.answers_step = k;
    a.u = u;
    lcm.publish(kActuation, a);
  };
  answer(19, 1.0);
  answer(19, 2.0);   // duplicate: the first answer stays
  answer(3, 3.0);    // older than the window of 8
  answer(25, 4.0);   // never published
  for (int i = 0; i < 10; ++i) lcm.wait(1ms);
  scalar_actuation_t a{};
  ASSERT_EQ(plant.wait_for_answer(19, a), bus::wait_status::answered);
  EXPECT_EQ(a.u, 1.0);
  EXPECT_EQ(plant.stats().duplicates, 1);
  EXPECT_EQ(plant.stats().stale, 1);
  EXPECT_EQ(plant.stats().unexpected, 1);
  EXPECT_EQ(plant.wait_for_answer(18, a), bus::wait_status::watchdog);  // 18 was never answered
}

TEST(LcmBus, UnusableUrlIsAnErrorNamingTheUrl) {
  try {
    bus::lcm_bus lcm("nosuchprovider://x");
    FAIL() << "expected bus_error";
  } catch (const bus::bus_error& e) {
    EXPECT_NE(std::string(e.what()).find("nosuchprovider://x"), std::string::npos) << e.what();
  }
}

TEST(Contract, ChannelNamesCarryTheRigIdAndRejectUnsafeIds) {
  EXPECT_EQ(bus::channel("bench-1", bus::channel_name::kSensors), "RIG.bench-1.SENSORS");
  EXPECT_EQ(bus::rig_id_of_channel("RIG.bench-1.SENSORS"), "bench-1");
  EXPECT_EQ(bus::rig_id_of_channel("OTHER.x"), "");
  EXPECT_THROW(bus::channel("a.b", bus::channel_name::kSensors), std::invalid_argument);
  EXPECT_THROW(bus::channel("", bus::channel_name::kSensors), std::invalid_argument);
  EXPECT_THROW(bus::channel(std::string(33, 'x'), bus::channel_name::kSensors), std::invalid_argument);
}

}  // namespace
}  // namespace relayrig
