// The real-time channels' own transport (bus/udp_bus.hpp) is LCM on the wire:
// liblcm hears what it sends and it hears what liblcm sends, over the real udpm
// provider (the test runs in the private network namespace). Bad datagrams on
// the group are counted by kind and never reach a handler. Each test uses a
// port of its own, so that its traffic (junk included) reaches no other test.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "bus/codec.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/udp_bus.hpp"
#include "firmware/link/posix_io.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "support/crafted_datagrams.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

// Waits (bounded: 2 s) until `done()`, dispatching on both ends.
template <class Done>
bool pump(bus::lcm_bus& lcm, bus::udp_bus& udp, Done done) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (!done() && std::chrono::steady_clock::now() < give_up) {
    lcm.wait(std::chrono::milliseconds(1));
    udp.wait(std::chrono::milliseconds(1));
  }
  return done();
}

TEST(UdpBus, LiblcmHearsItsDatagramsAndItHearsLiblcms) {
  const std::string url = "udpm://239.255.76.67:7684?ttl=0";
  bus::lcm_bus lcm(url);
  bus::udp_bus udp(url);
  const auto sensors = testing::sample<phase_sensors_t>();
  const auto actuation = testing::sample<phase_actuation_t>();

  int lcm_heard = 0;
  lcm.subscribe<phase_sensors_t>("RIG.udp1.SENSORS", [&](const phase_sensors_t& s, const bus::message_info& info) {
    EXPECT_STREQ(info.channel, "RIG.udp1.SENSORS");
    EXPECT_EQ(s.step, sensors.step);
    EXPECT_EQ(s.phase_current_a[2], sensors.phase_current_a[2]);
    EXPECT_EQ(s.fault_flags, sensors.fault_flags);
    ++lcm_heard;
  });
  int udp_heard = 0;
  udp.subscribe<phase_actuation_t>("RIG.udp1.ACTUATION",
                                   [&](const phase_actuation_t& a, const bus::message_info& info) {
                                     EXPECT_STREQ(info.channel, "RIG.udp1.ACTUATION");
                                     EXPECT_EQ(a.answers_step, actuation.answers_step);
                                     EXPECT_EQ(a.duty[1], actuation.duty[1]);
                                     EXPECT_GT(info.recv_utime, 0);
                                     ++udp_heard;
                                   });

  std::array<std::uint8_t, 512> buf{};
  const int n = bus::encode(sensors, buf);
  ASSERT_GT(n, 0);
  ASSERT_TRUE(udp.publish_raw("RIG.udp1.SENSORS", buf.data(), n));
  EXPECT_TRUE(pump(lcm, udp, [&] { return lcm_heard == 1; }));
  ASSERT_TRUE(lcm.publish("RIG.udp1.ACTUATION", actuation));
  EXPECT_TRUE(pump(lcm, udp, [&] { return udp_heard == 1; }));
  EXPECT_EQ(lcm_heard, 1);
  EXPECT_EQ(udp_heard, 1);
  EXPECT_EQ(udp.total_rejections().total(), 0);
  // Its own sensors came back to its socket (multicast loop), on a channel it does not read.
  EXPECT_GE(udp.datagram_counters().other_channels, 1u);
}

TEST(UdpBus, BadDatagramsAreCountedByKindAndNeverReachAHandler) {
  const std::string url = "udpm://239.255.76.67:7685?ttl=0";
  bus::udp_bus udp(url);
  int heard = 0;
  udp.subscribe<phase_sensors_t>("RIG.udp2.SENSORS",
                                 [&](const phase_sensors_t&, const bus::message_info&) { ++heard; });
  fwlink::udpm_socket junk(fwlink::parse_udpm_url(url));
  auto send = [&](const std::vector<std::uint8_t>& d) {
    ASSERT_EQ(fwlink::udpm_socket::write(&junk, d.data(), d.size()), 0);
  };
  auto datagram = [](std::uint32_t magic, const std::string& channel, const std::vector<std::uint8_t>& payload) {
    // magic, sequence 1, channel, NUL, payload
    std::vector<std::uint8_t> d(8 + channel.size() + 1 + payload.size(), 0);
    testing::put_i32(d, 0, static_cast<std::int32_t>(magic));
    d[7] = 1;
    std::memcpy(d.data() + 8, channel.data(), channel.size());
    if (!payload.empty()) std::memcpy(d.data() + 8 + channel.size() + 1, payload.data(), payload.size());
    return d;
  };
  const auto good = testing::bytes_of(testing::sample<phase_sensors_t>());
  send({0x4c, 0x43, 0x30});                                 // truncated header
  send(datagram(0x12345678u, "RIG.udp2.SENSORS", good));    // bad magic
  send(datagram(0x4c433033u, "RIG.udp2.SENSORS", good));    // a fragment ("LC03")
  send(datagram(0x4c433032u, std::string(70, 'A'), good));  // channel longer than 63 characters
  auto unterminated = datagram(0x4c433032u, "RIG.udp2.SENSORS", {});
  unterminated.pop_back();  // ends inside the channel name
  send(unterminated);
  send(datagram(0x4c433032u, "RIG.udp2.SENSORS", testing::bytes_of(testing::sample<phase_actuation_t>())));  // foreign
  send(
      datagram(0x4c433032u, "RIG.udp2.SENSORS", std::vector<std::uint8_t>(good.begin(), good.end() - 3)));  // cut short
  send(datagram(0x4c433032u, "RIG.udp2.SENSORS", good));  // and one good one
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (heard == 0 && std::chrono::steady_clock::now() < give_up) udp.wait(std::chrono::milliseconds(1));
  EXPECT_EQ(heard, 1);
  const auto& c = udp.datagram_counters();
  EXPECT_EQ(c.truncated_header, 1u);
  EXPECT_EQ(c.bad_magic, 1u);
  EXPECT_EQ(c.fragments_refused, 1u);
  EXPECT_EQ(c.channel_too_long, 1u);
  EXPECT_EQ(c.channel_unterminated, 1u);
  EXPECT_EQ(udp.total_rejections().foreign_fingerprint, 1);
  EXPECT_EQ(udp.total_rejections().malformed, 1);
}

TEST(UdpBus, SpinAndWaitReturnNothingWhenNothingComes) {
  bus::udp_bus udp("udpm://239.255.76.67:7686?ttl=0");
  int heard = 0;
  udp.subscribe<phase_sensors_t>("RIG.udp3.SENSORS",
                                 [&](const phase_sensors_t&, const bus::message_info&) { ++heard; });
  EXPECT_EQ(udp.spin(std::chrono::microseconds(500)), 0);
  EXPECT_EQ(udp.wait(std::chrono::microseconds(500)), 0);
  EXPECT_EQ(udp.poll(), 0);
  EXPECT_EQ(heard, 0);
}

TEST(UdpBus, OnlyUdpmUrlsAreItsAndABadOneIsNamed) {
  EXPECT_TRUE(bus::udp_bus::supports("udpm://239.255.76.67:7667?ttl=0"));
  EXPECT_FALSE(bus::udp_bus::supports("memq://"));
  try {
    bus::udp_bus udp("udpm://10.1.2.3:7667?ttl=0");
    ADD_FAILURE() << "a unicast group was accepted";
  } catch (const bus::bus_error& e) {
    EXPECT_NE(std::string(e.what()).find("--lcm-url"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("udpm://10.1.2.3:7667?ttl=0"), std::string::npos) << e.what();
  }
}

TEST(UdpBus, AMessageLargerThanOneDatagramIsRefusedNotSent) {
  bus::udp_bus udp("udpm://239.255.76.67:7686?ttl=0");
  std::vector<std::uint8_t> big(70000, 0);
  EXPECT_FALSE(udp.publish_raw("RIG.udp3.RECORD", big.data(), static_cast<int>(big.size())));
  EXPECT_EQ(udp.datagrams_sent(), 0);
  // An empty or too long channel is refused too.
  EXPECT_FALSE(udp.publish_raw("", big.data(), 16));
  EXPECT_FALSE(udp.publish_raw(std::string(64, 'C').c_str(), big.data(), 16));
}

// The plant's channels' URL: the same group and options at the port + 1;
// LCM's default port when none is given; other providers unchanged; a port
// with no room above it, or not a number, is refused naming the URL.
TEST(RealtimeChannelsUrl, IsTheBusUrlAtThePortAboveIt) {
  EXPECT_EQ(bus::realtime_channels_url("udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152"),
            "udpm://239.255.76.67:7668?ttl=0&recv_buf_size=2097152");
  EXPECT_EQ(bus::realtime_channels_url("udpm://239.1.2.3:17001"), "udpm://239.1.2.3:17002");
  EXPECT_EQ(bus::realtime_channels_url("udpm://239.1.2.3?ttl=1"), "udpm://239.1.2.3:7668?ttl=1");
  EXPECT_EQ(bus::realtime_channels_url("udpm://"), "udpm://239.255.76.67:7668");
  EXPECT_EQ(bus::realtime_channels_url("memq://"), "memq://");
  for (const char* bad : {"udpm://239.1.2.3:65535", "udpm://239.1.2.3:0", "udpm://239.1.2.3:77x", "udpm://239.1.2.3:"}) {
    try {
      bus::realtime_channels_url(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace relayrig
