// The serial bridge's translation (bridge.h): a rig's sensors and commands from the bus onto the
// line, the board's answers, acknowledgements, records and heartbeats from the line onto the bus;
// nothing else crosses, and every bad datagram or frame is counted.
#include <gtest/gtest.h>

#include "firmware/link/bridge.h"
#include "link_test_support.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

using testing::bytes;
using testing::cpp_encoded;

class Bridge : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(rrlink_bridge_init(&bridge, "b1", &testing::byte_sink::write, &bus, &testing::byte_sink::write, &line),
              0);
  }
  void from_bus(const std::string& channel, const bytes& payload) {
    const bytes d = testing::datagram(channel, payload);
    rrlink_bridge_from_bus(&bridge, d.data(), d.size());
  }
  void from_line(const bytes& wire) { rrlink_bridge_from_line(&bridge, wire.data(), wire.size()); }
  testing::byte_sink bus, line;
  rrlink_bridge bridge{};
};

TEST_F(Bridge, SensorsAndCommandsGoToTheLineAsFramesOfTheSamePayload) {
  const bytes sensors = cpp_encoded(testing::sample<phase_sensors_t>());
  const bytes command = cpp_encoded(testing::sample<ctrl_command_t>());
  from_bus("RIG.b1.SENSORS", sensors);
  from_bus("RIG.b1.CTRL_CMD", command);
  EXPECT_EQ(line.all(), [&] {
    bytes b = testing::serial_frame(RRLINK_PORT_SENSORS, sensors);
    const bytes c = testing::serial_frame(RRLINK_PORT_CTRL_CMD, command);
    b.insert(b.end(), c.begin(), c.end());
    return b;
  }());
  EXPECT_EQ(bridge.to_line[RRLINK_PORT_SENSORS], 1u);
  EXPECT_EQ(bridge.to_line[RRLINK_PORT_CTRL_CMD], 1u);
  EXPECT_TRUE(bus.writes.empty());
}

TEST_F(Bridge, TheBoardsAnswersGoToTheBusOnTheirChannels) {
  const bytes answer = cpp_encoded(testing::sample<phase_actuation_t>());
  const bytes ack = cpp_encoded(testing::sample<ctrl_ack_t>());
  const bytes record = cpp_encoded(testing::sample<test_record_t>());
  bytes wire = testing::serial_frame(RRLINK_PORT_ACTUATION, answer);
  for (const auto& f : {testing::serial_frame(RRLINK_PORT_CTRL_ACK, ack), testing::serial_frame(RRLINK_PORT_RECORD, record)})
    wire.insert(wire.end(), f.begin(), f.end());
  for (std::size_t i = 0; i < wire.size(); i += 7)  // in UART-sized pieces
    from_line(bytes(wire.begin() + static_cast<long>(i), wire.begin() + static_cast<long>(std::min(wire.size(), i + 7))));
  ASSERT_EQ(bus.writes.size(), 3u);
  const std::pair<std::string, bytes> expected[] = {
      {"RIG.b1.ACTUATION", answer}, {"RIG.b1.CTRL_ACK", ack}, {"RIG.b1.RECORD", record}};
  for (int i = 0; i < 3; ++i) {
    rrlink_lcm_message m{};
    const auto& d = bus.writes[static_cast<std::size_t>(i)];
    ASSERT_EQ(rrlink_lcm_parse(d.data(), d.size(), &m), RRLINK_LCM_OK);
    EXPECT_EQ(std::string(m.channel, m.channel_length), expected[i].first);
    EXPECT_EQ(bytes(m.payload, m.payload + m.payload_size), expected[i].second);
    EXPECT_EQ(m.sequence, static_cast<std::uint32_t>(i));  // the bridge's own rolling sequence
  }
  ctrl_ack_t decoded;
  EXPECT_EQ(decoded.decode(ack.data(), 0, static_cast<int>(ack.size())), static_cast<int>(ack.size()));
}

TEST_F(Bridge, NothingElseCrosses) {
  from_bus("RIG.b1.ACTUATION", cpp_encoded(testing::sample<phase_actuation_t>()));  // the board's own, echoed
  from_bus("RIG.b2.SENSORS", cpp_encoded(testing::sample<phase_sensors_t>()));      // another rig
  from_bus("RIG.b1.PLANT_STATUS", {1, 2, 3, 4, 5, 6, 7, 8, 9});                     // not the board's
  EXPECT_TRUE(line.writes.empty());
  EXPECT_EQ(bridge.bus_counters.other_channels, 3u);
  from_line(testing::serial_frame(RRLINK_PORT_SENSORS, cpp_encoded(testing::sample<phase_sensors_t>())));
  EXPECT_EQ(bridge.line_counters.unknown_ports, 1u);  // a board never sends sensors
  EXPECT_TRUE(bus.writes.empty());
}

TEST_F(Bridge, ForeignAndBadInputIsCountedOnEachSide) {
  from_bus("RIG.b1.SENSORS", cpp_encoded(testing::sample<scalar_sensors_t>()));  // wrong type on SENSORS
  from_bus("RIG.b1.SENSORS", {1, 2, 3});                                          // shorter than a fingerprint
  bytes junk = {'X', 'X', 'X', 'X', 0, 0, 0, 0};
  rrlink_bridge_from_bus(&bridge, junk.data(), junk.size());
  EXPECT_EQ(bridge.bus_counters.foreign_fingerprint, 1u);
  EXPECT_EQ(bridge.bus_counters.malformed, 1u);
  EXPECT_EQ(bridge.bus_counters.bad_magic, 1u);
  EXPECT_TRUE(line.writes.empty());

  bytes corrupted = testing::serial_frame(RRLINK_PORT_ACTUATION, cpp_encoded(testing::sample<phase_actuation_t>()));
  corrupted[10] ^= 0x10;
  from_line(corrupted);
  from_line(testing::serial_frame(RRLINK_PORT_ACTUATION, cpp_encoded(testing::sample<scalar_actuation_t>())));
  EXPECT_EQ(bridge.line_counters.crc_errors + bridge.line_counters.cobs_errors, 1u);
  EXPECT_EQ(bridge.line_counters.foreign_fingerprint, 1u);
  EXPECT_TRUE(bus.writes.empty());
}

TEST(BridgeInit, RefusesAnInvalidRigId) {
  rrlink_bridge b{};
  EXPECT_EQ(rrlink_bridge_init(&b, "", nullptr, nullptr, nullptr, nullptr), -1);
}

}  // namespace
}  // namespace relayrig
