// The board's end of the contract (fw_link.h): the lockstep rules of docs/lcm-contract.md as
// bus/lockstep.hpp's controller end applies them, commands and acknowledgements, and every bad
// message counted and dropped without stepping the firmware.
#include <gtest/gtest.h>

#include <string>

#include "link_test_support.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

using testing::bytes;
using testing::cpp_encoded;

// A firmware that records what it was asked: steps in order, and commands.
struct fake_firmware {
  std::vector<std::int64_t> phase_steps, scalar_steps;
  std::vector<std::int64_t> commands;
  static void step_phase(void* self, const relayrig_phase_sensors_t* in, relayrig_phase_actuation_t* out) {
    static_cast<fake_firmware*>(self)->phase_steps.push_back(in->step);
    out->utime = in->utime;
    out->command_kind = 1;
    out->phase_voltage_v[0] = 0.5 * in->phase_current_a[0];
    out->inverter_enable = 1;
  }
  static void step_scalar(void* self, const relayrig_scalar_sensors_t* in, relayrig_scalar_actuation_t* out) {
    static_cast<fake_firmware*>(self)->scalar_steps.push_back(in->step);
    out->utime = in->utime;
    out->u = -2.0 * in->y;
    out->enable = 1;
  }
  static void command(void* self, const relayrig_ctrl_command_t* c) {
    static_cast<fake_firmware*>(self)->commands.push_back(c->request_id);
  }
};

class FwLink : public ::testing::Test {
 protected:
  void SetUp() override { init(0); }
  void init(int skip_gaps) {
    const rrlink_firmware fw{&firmware, &fake_firmware::step_phase, &fake_firmware::step_scalar,
                             &fake_firmware::command};
    ASSERT_EQ(rrlink_fw_init(&link, "b1", fw, &testing::capture_transport::transmit, &out, skip_gaps), 0);
  }
  void sensors(std::int64_t step, int retransmit = 0) {
    phase_sensors_t s = testing::sample<phase_sensors_t>();
    s.step = step;
    s.utime = step * 80;
    s.retransmit = static_cast<std::int8_t>(retransmit);
    s.phase_current_a[0] = static_cast<double>(step);
    receive(RRLINK_PORT_SENSORS, cpp_encoded(s));
  }
  void receive(rrlink_port port, const bytes& payload) { rrlink_fw_receive(&link, port, payload.data(), payload.size()); }
  std::vector<std::int64_t> answered_steps() const {
    std::vector<std::int64_t> r;
    for (const auto& m : out.on(RRLINK_PORT_ACTUATION)) {
      phase_actuation_t a;
      EXPECT_EQ(a.decode(m.payload.data(), 0, static_cast<int>(m.payload.size())), static_cast<int>(m.payload.size()));
      r.push_back(a.answers_step);
    }
    return r;
  }
  fake_firmware firmware;
  testing::capture_transport out;
  rrlink_fw link{};
};

TEST_F(FwLink, StepsOncePerStepInOrderAndAnswersCarryTheStep) {
  for (int k = 100; k < 110; ++k) sensors(k);
  EXPECT_EQ(firmware.phase_steps, (std::vector<std::int64_t>{100, 101, 102, 103, 104, 105, 106, 107, 108, 109}));
  EXPECT_EQ(answered_steps(), firmware.phase_steps);
  phase_actuation_t a;
  const bytes last = out.on(RRLINK_PORT_ACTUATION).back().payload;
  ASSERT_GT(a.decode(last.data(), 0, static_cast<int>(last.size())), 0);
  EXPECT_DOUBLE_EQ(a.phase_voltage_v[0], 0.5 * 109);  // the firmware's own answer
  EXPECT_EQ(a.utime, 109 * 80);
  EXPECT_EQ(link.phase.stats.steps, 10);
  EXPECT_EQ(link.phase.stats.sessions, 1);
}

TEST_F(FwLink, RetransmittedSensorsGetTheCachedAnswerWithoutASecondStep) {
  for (int k = 0; k < 5; ++k) sensors(k);
  const auto first = out.on(RRLINK_PORT_ACTUATION)[2].payload;
  sensors(2, 1);
  sensors(4, 1);
  EXPECT_EQ(firmware.phase_steps.size(), 5u);
  EXPECT_EQ(answered_steps(), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 2, 4}));
  EXPECT_EQ(out.on(RRLINK_PORT_ACTUATION)[5].payload, first);  // byte-identical
  EXPECT_EQ(link.phase.stats.resent, 2);
}

TEST_F(FwLink, SensorsAheadOfTheNextStepWaitForTheRetransmit) {
  sensors(0);
  sensors(2);  // step 1 was lost on the way
  sensors(3);
  EXPECT_EQ(firmware.phase_steps, (std::vector<std::int64_t>{0}));
  EXPECT_EQ(link.phase.stats.ahead, 2);
  sensors(1, 1);
  sensors(2, 1);
  EXPECT_EQ(firmware.phase_steps, (std::vector<std::int64_t>{0, 1, 2}));
}

TEST_F(FwLink, ARealtimePlantsGapIsSkippedToTheNewest) {
  init(1);
  sensors(0);
  sensors(5);
  EXPECT_EQ(firmware.phase_steps, (std::vector<std::int64_t>{0, 5}));
  EXPECT_EQ(link.phase.stats.skipped, 4);
}

TEST_F(FwLink, APlantThatRestartsLowerStartsANewSession) {
  for (int k = 1000; k < 1020; ++k) sensors(k);
  sensors(3);
  sensors(4);
  EXPECT_EQ(link.phase.stats.sessions, 2);
  EXPECT_EQ(firmware.phase_steps.back(), 4);
  // Within the window but never answered (the session began later): stale, not stepped.
  sensors(1);
  EXPECT_EQ(link.phase.stats.stale, 1);
  EXPECT_EQ(firmware.phase_steps.size(), 22u);
}

TEST_F(FwLink, ScalarPairRunsItsOwnLockstep) {
  for (int k = 0; k < 3; ++k) {
    scalar_sensors_t s = testing::sample<scalar_sensors_t>();
    s.step = k;
    s.y = 0.25 * k;
    receive(RRLINK_PORT_SENSORS1, cpp_encoded(s));
  }
  EXPECT_EQ(firmware.scalar_steps, (std::vector<std::int64_t>{0, 1, 2}));
  const auto answers = out.on(RRLINK_PORT_ACTUATION1);
  ASSERT_EQ(answers.size(), 3u);
  scalar_actuation_t a;
  ASSERT_GT(a.decode(answers[2].payload.data(), 0, static_cast<int>(answers[2].payload.size())), 0);
  EXPECT_EQ(a.answers_step, 2);
  EXPECT_DOUBLE_EQ(a.u, -1.0);
  EXPECT_TRUE(firmware.phase_steps.empty());
}

TEST_F(FwLink, BadSensorMessagesAreCountedAndNeverStepTheFirmware) {
  bytes good = cpp_encoded(testing::sample<phase_sensors_t>());
  receive(RRLINK_PORT_SENSORS, bytes(good.begin(), good.end() - 1));  // truncated payload
  bytes longer = good;
  longer.push_back(0);
  receive(RRLINK_PORT_SENSORS, longer);                               // trailing garbage
  receive(RRLINK_PORT_SENSORS, bytes(good.begin(), good.begin() + 5));  // shorter than a fingerprint
  EXPECT_EQ(link.counters.malformed, 3u);
  receive(RRLINK_PORT_SENSORS, cpp_encoded(testing::sample<scalar_sensors_t>()));  // wrong fingerprint
  bytes flipped = good;
  flipped[0] ^= 0x40;
  receive(RRLINK_PORT_SENSORS, flipped);
  EXPECT_EQ(link.counters.foreign_fingerprint, 2u);
  phase_sensors_t negative = testing::sample<phase_sensors_t>();
  negative.step = -3;  // would index the answer cache below its start
  receive(RRLINK_PORT_SENSORS, cpp_encoded(negative));
  EXPECT_EQ(link.counters.malformed, 4u);
  rrlink_fw_receive(&link, static_cast<rrlink_port>(42), good.data(), good.size());
  EXPECT_EQ(link.counters.unknown_ports, 1u);
  EXPECT_TRUE(firmware.phase_steps.empty());
  EXPECT_TRUE(out.sent.empty());
  sensors(7);  // and the link still works
  EXPECT_EQ(firmware.phase_steps.size(), 1u);
}

TEST_F(FwLink, OwnMessagesEchoedByTheBusAreIgnored) {
  receive(RRLINK_PORT_ACTUATION, cpp_encoded(testing::sample<phase_actuation_t>()));
  receive(RRLINK_PORT_HEARTBEAT, cpp_encoded(testing::sample<heartbeat_t>()));
  EXPECT_EQ(link.counters.other_channels, 2u);
  EXPECT_EQ(rrlink_counters_errors(&link.counters), 0u);
}

TEST_F(FwLink, DatagramsForThisRigReachTheFirmware) {
  rrlink_channels ch{};
  ASSERT_EQ(rrlink_channels_init(&ch, "b1"), 0);
  const bytes d = testing::datagram("RIG.b1.SENSORS", cpp_encoded(testing::sample<phase_sensors_t>()));
  rrlink_fw_receive_datagram(&link, &ch, d.data(), d.size());
  const bytes other = testing::datagram("RIG.b2.SENSORS", cpp_encoded(testing::sample<phase_sensors_t>()));
  rrlink_fw_receive_datagram(&link, &ch, other.data(), other.size());
  bytes bad = d;
  bad[0] = 'X';
  rrlink_fw_receive_datagram(&link, &ch, bad.data(), bad.size());
  EXPECT_EQ(firmware.phase_steps, (std::vector<std::int64_t>{1200}));
  EXPECT_EQ(link.counters.other_channels, 1u);
  EXPECT_EQ(link.counters.bad_magic, 1u);
}

TEST_F(FwLink, CommandsReachTheFirmwareAndAcknowledgementsDecodeInCpp) {
  receive(RRLINK_PORT_CTRL_CMD, cpp_encoded(testing::sample<ctrl_command_t>()));
  bytes cut = cpp_encoded(testing::sample<ctrl_command_t>());
  cut.pop_back();
  receive(RRLINK_PORT_CTRL_CMD, cut);
  EXPECT_EQ(firmware.commands, (std::vector<std::int64_t>{17}));
  EXPECT_EQ(link.counters.malformed, 1u);

  relayrig_ctrl_ack_t ack{};
  ack.request_id = 17;
  ack.accepted = 0;
  const std::string reason = "relay_amplitude: expected a value > 0, got -1 " + std::string(300, 'x');
  ack.reason = const_cast<char*>(reason.c_str());
  ASSERT_EQ(rrlink_fw_send_ack(&link, &ack), 0);
  ack.reason = nullptr;  // accepted: no reason
  ack.accepted = 1;
  ASSERT_EQ(rrlink_fw_send_ack(&link, &ack), 0);
  const auto acks = out.on(RRLINK_PORT_CTRL_ACK);
  ASSERT_EQ(acks.size(), 2u);
  ctrl_ack_t refused, accepted;
  ASSERT_EQ(refused.decode(acks[0].payload.data(), 0, static_cast<int>(acks[0].payload.size())),
            static_cast<int>(acks[0].payload.size()));
  EXPECT_EQ(refused.reason, reason.substr(0, RRLINK_MAX_REASON));  // cut at the link's limit
  ASSERT_GT(accepted.decode(acks[1].payload.data(), 0, static_cast<int>(acks[1].payload.size())), 0);
  EXPECT_EQ(accepted.reason, "");
  EXPECT_EQ(accepted.accepted, 1);
  EXPECT_EQ(link.acks, 2u);
}

TEST_F(FwLink, RecordBlocksDecodeInCpp) {
  relayrig_test_record_t r{};
  r.request_id = 9;
  r.first_step = 640;
  r.count = 64;
  for (int i = 0; i < 64; ++i) r.loop_output[i] = 0.5 * i;
  ASSERT_EQ(rrlink_fw_send_record(&link, &r), 0);
  const auto blocks = out.on(RRLINK_PORT_RECORD);
  ASSERT_EQ(blocks.size(), 1u);
  test_record_t b;
  ASSERT_EQ(b.decode(blocks[0].payload.data(), 0, static_cast<int>(blocks[0].payload.size())), 2145);  // contract 6: + bus_auth_t (52 bytes)
  EXPECT_EQ(b.first_step, 640);
  EXPECT_DOUBLE_EQ(b.loop_output[63], 31.5);
}

TEST_F(FwLink, ATransportThatRefusesIsCounted) {
  const rrlink_firmware fw{&firmware, &fake_firmware::step_phase, nullptr, nullptr};
  ASSERT_EQ(rrlink_fw_init(&link, "b1", fw, [](void*, rrlink_port, const std::uint8_t*, std::size_t) { return -1; },
                           nullptr, 0),
            0);
  sensors(0);
  EXPECT_EQ(link.counters.transmit_failures, 1u);
  EXPECT_EQ(firmware.phase_steps.size(), 1u);
  // A board without a scalar loop or commands counts those messages as not its own.
  receive(RRLINK_PORT_CTRL_CMD, cpp_encoded(testing::sample<ctrl_command_t>()));
  EXPECT_EQ(link.counters.other_channels, 1u);
}

TEST(FwLinkInit, RefusesAnInvalidRigId) {
  rrlink_fw link{};
  EXPECT_EQ(rrlink_fw_init(&link, "no spaces", rrlink_firmware{}, nullptr, nullptr, 0), -1);
}

}  // namespace
}  // namespace relayrig
