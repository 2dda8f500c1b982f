// LCM's UDP small-message datagram as the link frames and parses it (lcm_udp.h), and every bad
// datagram counted and dropped, never delivered.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "link_test_support.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

using testing::bytes;
using testing::datagram;

TEST(LcmDatagram, LayoutIsMagicSequenceChannelNulPayload) {
  const bytes payload = {0xDE, 0xAD, 0x00, 0xBE, 0xEF};
  const bytes d = datagram("RIG.b1.SENSORS", payload, 0x01020304);
  const bytes expected_head = {0x4c, 0x43, 0x30, 0x32, 0x01, 0x02, 0x03, 0x04};
  ASSERT_EQ(d.size(), 8u + 14u + 1u + payload.size());
  EXPECT_EQ(bytes(d.begin(), d.begin() + 8), expected_head);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(d.data() + 8)), "RIG.b1.SENSORS");
  EXPECT_EQ(bytes(d.end() - 5, d.end()), payload);

  rrlink_lcm_message m{};
  ASSERT_EQ(rrlink_lcm_parse(d.data(), d.size(), &m), RRLINK_LCM_OK);
  EXPECT_EQ(m.sequence, 0x01020304u);
  EXPECT_EQ(std::string(m.channel, m.channel_length), "RIG.b1.SENSORS");
  EXPECT_EQ(bytes(m.payload, m.payload + m.payload_size), payload);
}

TEST(LcmDatagram, SixtyThreeCharacterChannelIsTheLongestAccepted) {
  const std::string longest(63, 'C');
  const bytes d = datagram(longest, {1, 2, 3});
  rrlink_lcm_message m{};
  ASSERT_EQ(rrlink_lcm_parse(d.data(), d.size(), &m), RRLINK_LCM_OK);
  EXPECT_EQ(m.channel_length, 63u);
  bytes out(200);
  const std::string too_long(64, 'C');
  EXPECT_EQ(rrlink_lcm_frame(out.data(), out.size(), 0, too_long.data(), too_long.size(), nullptr, 0), 0u);
  EXPECT_EQ(rrlink_lcm_frame(out.data(), out.size(), 0, "", 0, nullptr, 0), 0u);
  EXPECT_EQ(rrlink_lcm_frame(out.data(), 10, 0, "RIG.b1.X", 8, out.data(), 4), 0u);  // does not fit
}

bytes from_hex(const std::string& hex) {
  bytes b;
  for (std::size_t i = 0; i + 1 < hex.size();) {
    if (hex[i] == ' ' || hex[i] == '\n') {
      ++i;
      continue;
    }
    b.push_back(static_cast<std::uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
    i += 2;
  }
  return b;
}

// docs/real-dsp.md's worked example: the sensors of step 1200 of rig bench1, as a datagram and as a
// serial frame, byte for byte.
relayrig_phase_sensors_t worked_example() {
  relayrig_phase_sensors_t s{};
  s.utime = 96000;  // [us] 1200 x 80 us
  s.step = 1200;
  s.phase_current_a[0] = 1.25;
  s.phase_current_a[1] = -0.5;
  s.phase_current_a[2] = -0.75;
  s.rotor_angle_rad = 2.0943951023931953;  // 2 pi / 3
  s.dc_link_v = 270.0;
  return s;
}

TEST(LcmDatagram, TheWorkedExampleOfTheFirmwareGuideIsWhatTheLinkSends) {
  const relayrig_phase_sensors_t s = worked_example();
  bytes payload(69);
  ASSERT_EQ(relayrig_phase_sensors_t_encode(payload.data(), 0, 69, &s), 69);
  EXPECT_EQ(testing::datagram("RIG.bench1.SENSORS", payload, 1200), from_hex(R"(
    4c 43 30 32 00 00 04 b0 52 49 47 2e 62 65 6e 63
    68 31 2e 53 45 4e 53 4f 52 53 00 ce 36 7d cc 74
    fb fb 52 00 00 00 00 00 01 77 00 00 00 00 00 00
    00 04 b0 00 3f f4 00 00 00 00 00 00 bf e0 00 00
    00 00 00 00 bf e8 00 00 00 00 00 00 40 00 c1 52
    38 2d 73 65 40 70 e0 00 00 00 00 00 00 00 00 00)"));
  EXPECT_EQ(testing::serial_frame(RRLINK_PORT_SENSORS, payload), from_hex(R"(
    00 0a 01 ce 36 7d cc 74 fb fb 52 01 01 01 01 03
    01 77 01 01 01 01 01 01 03 04 b0 03 3f f4 01 01
    01 01 01 03 bf e0 01 01 01 01 01 03 bf e8 01 01
    01 01 01 02 40 0a c1 52 38 2d 73 65 40 70 e0 01
    01 01 01 01 01 01 01 03 09 50 00)"));
  // And the C++ side of the rig reads it as those values.
  phase_sensors_t cpp;
  ASSERT_EQ(cpp.decode(payload.data(), 0, 69), 69);
  EXPECT_EQ(cpp.step, 1200);
  EXPECT_DOUBLE_EQ(cpp.rotor_angle_rad, 2.0943951023931953);
}

class BadDatagram : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_EQ(rrlink_channels_init(&ch, "b1"), 0); }
  rrlink_port accept(const bytes& d) {
    const std::uint8_t* p = nullptr;
    std::size_t n = 0;
    return rrlink_lcm_accept(&ch, &counters, d.data(), d.size(), &p, &n);
  }
  bytes good() { return datagram("RIG.b1.SENSORS", testing::cpp_encoded(testing::sample<phase_sensors_t>())); }
  rrlink_channels ch{};
  rrlink_counters counters{};
};

TEST_F(BadDatagram, WrongMagicIsCountedAndDropped) {
  bytes d = good();
  d[3] = '1';  // "LC01"
  EXPECT_EQ(accept(d), RRLINK_PORT_NONE);
  EXPECT_EQ(counters.bad_magic, 1u);
  EXPECT_EQ(rrlink_counters_errors(&counters), 1u);
}

TEST_F(BadDatagram, FragmentOfALargeMessageIsRefusedAndCounted) {
  bytes d = good();
  d[3] = '3';  // "LC03"
  EXPECT_EQ(accept(d), RRLINK_PORT_NONE);
  EXPECT_EQ(counters.fragments_refused, 1u);
}

TEST_F(BadDatagram, OversizedChannelNameIsCountedAndDropped) {
  bytes d = {0x4c, 0x43, 0x30, 0x32, 0, 0, 0, 1};
  d.insert(d.end(), 200, 'A');  // no NUL in the first 64 bytes
  d.push_back(0);
  EXPECT_EQ(accept(d), RRLINK_PORT_NONE);
  EXPECT_EQ(counters.channel_too_long, 1u);
}

TEST_F(BadDatagram, ChannelNameRunningOffTheEndIsCountedAndDropped) {
  bytes d = {0x4c, 0x43, 0x30, 0x32, 0, 0, 0, 1, 'R', 'I', 'G'};
  EXPECT_EQ(accept(d), RRLINK_PORT_NONE);
  EXPECT_EQ(counters.channel_unterminated, 1u);
}

TEST_F(BadDatagram, EveryLengthShorterThanTheHeaderIsCounted) {
  const bytes d = good();
  for (std::size_t n = 0; n < 8; ++n) EXPECT_EQ(accept(bytes(d.begin(), d.begin() + static_cast<long>(n))), RRLINK_PORT_NONE);
  EXPECT_EQ(counters.truncated_header, 8u);
}

TEST_F(BadDatagram, AnotherRigsChannelIsNotAnError) {
  EXPECT_EQ(accept(datagram("RIG.b2.SENSORS", {1, 2, 3})), RRLINK_PORT_NONE);
  EXPECT_EQ(counters.other_channels, 1u);
  EXPECT_EQ(rrlink_counters_errors(&counters), 0u);
  EXPECT_EQ(accept(good()), RRLINK_PORT_SENSORS);
}

TEST_F(BadDatagram, EveryTruncationOfAGoodDatagramIsCountedNeverDelivered) {
  // Cut anywhere: a header, channel or payload cut is counted by the parser or by the board's
  // decode (fw_link tests); never a crash, never a read past the end (the sanitizer build runs this).
  const bytes d = good();
  for (std::size_t n = 0; n < d.size(); ++n) {
    rrlink_counters c{};
    const std::uint8_t* p = nullptr;
    std::size_t size = 0;
    const bytes cut(d.begin(), d.begin() + static_cast<long>(n));
    const rrlink_port port = rrlink_lcm_accept(&ch, &c, cut.data(), cut.size(), &p, &size);
    if (port != RRLINK_PORT_NONE) {
      EXPECT_LT(size, d.size());  // only a payload cut parses: the board's decode refuses it
    } else {
      EXPECT_EQ(rrlink_counters_errors(&c) + c.other_channels, 1u) << n;
    }
  }
}

}  // namespace
}  // namespace relayrig
