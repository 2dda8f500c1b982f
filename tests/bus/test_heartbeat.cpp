// Discovery: heartbeats list the peers of every rig on a bus; an unknown
// contract version or a rig id that disagrees with its channel is reported.
#include <gtest/gtest.h>

#include <chrono>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"

namespace relayrig {
namespace {
using namespace std::chrono_literals;

TEST(Heartbeat, MonitorListsPeersOfSeveralRigs) {
  bus::lcm_bus lcm("memq://");
  bus::heartbeat_monitor mon(lcm);
  bus::heartbeat_publisher a(lcm, "rig-a", "plantsim");
  bus::heartbeat_publisher b(lcm, "rig-b", "ctrl");
  a.publish("lockstep");
  b.publish("idle");
  for (int i = 0; i < 5; ++i) lcm.wait(1ms);
  ASSERT_EQ(mon.peers().size(), 2u);
  for (const auto& [key, p] : mon.peers()) {
    EXPECT_TRUE(p.compatible) << key;
    EXPECT_EQ(p.contract_version, bus::kContractVersion);
  }
  EXPECT_TRUE(mon.problems().empty());
}

TEST(Heartbeat, UnknownContractVersionIsReported) {
  bus::lcm_bus lcm("memq://");
  bus::heartbeat_monitor mon(lcm);
  heartbeat_t hb{};
  hb.rig_id = "old";
  hb.role = "ctrl";
  hb.contract_version = bus::kContractVersion + 41;
  lcm.publish(bus::channel("old", bus::channel_name::kHeartbeat), hb);
  for (int i = 0; i < 5; ++i) lcm.wait(1ms);
  ASSERT_EQ(mon.peers().size(), 1u);
  EXPECT_FALSE(mon.peers().begin()->second.compatible);
  ASSERT_EQ(mon.problems().size(), 1u);
  EXPECT_NE(mon.problems()[0].find("contract_version " + std::to_string(bus::kContractVersion + 41)), std::string::npos) << mon.problems()[0];
}

TEST(Heartbeat, RigIdDisagreeingWithChannelIsReported) {
  bus::lcm_bus lcm("memq://");
  bus::heartbeat_monitor mon(lcm);
  heartbeat_t hb{};
  hb.rig_id = "imposter";
  hb.role = "plantsim";
  hb.contract_version = bus::kContractVersion;
  lcm.publish(bus::channel("real", bus::channel_name::kHeartbeat), hb);
  for (int i = 0; i < 5; ++i) lcm.wait(1ms);
  ASSERT_EQ(mon.problems().size(), 1u);
  EXPECT_FALSE(mon.peers().begin()->second.compatible);
}

TEST(Heartbeat, PublisherRespectsItsPeriod) {
  bus::lcm_bus lcm("memq://");
  bus::heartbeat_monitor mon(lcm);
  bus::heartbeat_publisher a(lcm, "rig-a", "plantsim", std::chrono::hours(1));
  for (int i = 0; i < 10; ++i) a.poll("x");
  for (int i = 0; i < 5; ++i) lcm.wait(1ms);
  EXPECT_EQ(mon.peers().begin()->second.heartbeats, 1);
}

}  // namespace
}  // namespace relayrig
