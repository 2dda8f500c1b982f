// The C link speaks the same contract as the C++ rig: the same fingerprints, channel names and
// version, and lcm-gen's C code encodes every message the board exchanges byte for byte as the C++
// code does (so plantsim and `rig tune` cannot tell a board from `rig ctrl`).
#include <gtest/gtest.h>

#include <cstring>

#include "bus/contract.hpp"
#include "link_test_support.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

using testing::bytes;
using testing::cpp_encoded;
using testing::sample;

TEST(LinkContract, FingerprintsAreThoseOfTheCppTypes) {
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_SENSORS), phase_sensors_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_ACTUATION), phase_actuation_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_SENSORS1), scalar_sensors_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_ACTUATION1), scalar_actuation_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_CTRL_CMD), ctrl_command_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_CTRL_ACK), ctrl_ack_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_RECORD), test_record_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_HEARTBEAT), heartbeat_t::getHash());
  EXPECT_EQ(rrlink_port_fingerprint(RRLINK_PORT_NONE), 0);
}

TEST(LinkContract, VersionAndChannelNamesAreTheBusOnes) {
  EXPECT_EQ(RRLINK_CONTRACT_VERSION, bus::kContractVersion);
  rrlink_channels ch{};
  ASSERT_EQ(rrlink_channels_init(&ch, "bench-7_A"), 0);
  namespace n = bus::channel_name;
  const std::pair<rrlink_port, std::string_view> expected[] = {
      {RRLINK_PORT_SENSORS, n::kSensors},       {RRLINK_PORT_ACTUATION, n::kActuation},
      {RRLINK_PORT_SENSORS1, n::kScalarSensors}, {RRLINK_PORT_ACTUATION1, n::kScalarActuation},
      {RRLINK_PORT_CTRL_CMD, n::kCtrlCommand},   {RRLINK_PORT_CTRL_ACK, n::kCtrlAck},
      {RRLINK_PORT_RECORD, n::kTestRecord},      {RRLINK_PORT_HEARTBEAT, n::kHeartbeat}};
  for (const auto& [port, name] : expected) {
    const std::string full = bus::channel("bench-7_A", name);
    EXPECT_EQ(std::string(ch.name[port]), full);
    EXPECT_EQ(rrlink_channels_find(&ch, full.data(), full.size()), port);
  }
  const std::string other = bus::channel("bench-8", n::kSensors);
  EXPECT_EQ(rrlink_channels_find(&ch, other.data(), other.size()), RRLINK_PORT_NONE);
}

TEST(LinkContract, RigIdsAreCheckedAsTheBusChecksThem) {
  for (const char* id : {"", "a.b", "white space", "123456789012345678901234567890123", "x/y"}) {
    EXPECT_EQ(rrlink_valid_rig_id(id), bus::valid_rig_id(id) ? 1 : 0) << id;
    rrlink_channels ch{};
    EXPECT_EQ(rrlink_channels_init(&ch, id), -1) << id;
  }
  EXPECT_EQ(rrlink_valid_rig_id("12345678901234567890123456789012"), 1);
  EXPECT_EQ(rrlink_valid_rig_id(nullptr), 0);
}

// C++ bytes -> C decode -> C encode gives the same bytes: both ends agree on every field.
template <class CMsg, class CppMsg>
void expect_same_encoding(const CppMsg& m, int (*decode)(const void*, int, int, CMsg*),
                          int (*encode)(void*, int, int, const CMsg*), int (*cleanup)(CMsg*)) {
  const bytes cpp = cpp_encoded(m);
  CMsg c{};
  ASSERT_EQ(decode(cpp.data(), 0, static_cast<int>(cpp.size()), &c), static_cast<int>(cpp.size()));
  bytes back(cpp.size() + 16);
  ASSERT_EQ(encode(back.data(), 0, static_cast<int>(back.size()), &c), static_cast<int>(cpp.size()));
  back.resize(cpp.size());
  EXPECT_EQ(back, cpp);
  cleanup(&c);
}

TEST(LinkContract, GeneratedCEncodesEveryBoardMessageAsTheCppCodeDoes) {
  expect_same_encoding(sample<phase_sensors_t>(), relayrig_phase_sensors_t_decode, relayrig_phase_sensors_t_encode,
                       relayrig_phase_sensors_t_decode_cleanup);
  expect_same_encoding(sample<phase_actuation_t>(), relayrig_phase_actuation_t_decode,
                       relayrig_phase_actuation_t_encode, relayrig_phase_actuation_t_decode_cleanup);
  expect_same_encoding(sample<scalar_sensors_t>(), relayrig_scalar_sensors_t_decode, relayrig_scalar_sensors_t_encode,
                       relayrig_scalar_sensors_t_decode_cleanup);
  expect_same_encoding(sample<scalar_actuation_t>(), relayrig_scalar_actuation_t_decode,
                       relayrig_scalar_actuation_t_encode, relayrig_scalar_actuation_t_decode_cleanup);
  expect_same_encoding(sample<ctrl_command_t>(), relayrig_ctrl_command_t_decode, relayrig_ctrl_command_t_encode,
                       relayrig_ctrl_command_t_decode_cleanup);
  expect_same_encoding(sample<ctrl_ack_t>(), relayrig_ctrl_ack_t_decode, relayrig_ctrl_ack_t_encode,
                       relayrig_ctrl_ack_t_decode_cleanup);
  expect_same_encoding(sample<test_record_t>(), relayrig_test_record_t_decode, relayrig_test_record_t_encode,
                       relayrig_test_record_t_decode_cleanup);
  expect_same_encoding(sample<heartbeat_t>(), relayrig_heartbeat_t_decode, relayrig_heartbeat_t_encode,
                       relayrig_heartbeat_t_decode_cleanup);
}

TEST(LinkContract, EncodedSizesFitTheLinksBuffers) {
  // The bandwidth figures of docs/real-dsp.md are these sizes.
  EXPECT_EQ(cpp_encoded(sample<phase_sensors_t>()).size(), 69u);
  EXPECT_EQ(cpp_encoded(sample<phase_actuation_t>()).size(), 75u);
  EXPECT_EQ(cpp_encoded(sample<scalar_sensors_t>()).size(), 37u);
  EXPECT_EQ(cpp_encoded(sample<scalar_actuation_t>()).size(), 33u);
  EXPECT_EQ(cpp_encoded(sample<test_record_t>()).size(), 2145u);  // contract 6: + bus_auth_t (52 bytes)
  EXPECT_LE(cpp_encoded(sample<phase_actuation_t>()).size(), static_cast<std::size_t>(RRLINK_MAX_ANSWER));
  EXPECT_LE(cpp_encoded(sample<test_record_t>()).size(), static_cast<std::size_t>(RRLINK_MAX_PAYLOAD));
}

TEST(LinkContract, HeartbeatCarriesRigRoleAndVersion) {
  bytes buf(512);
  const int n = rrlink_encode_heartbeat(buf.data(), buf.size(), "bench-7", 1700000000000001, "ctrl", 4242, "dsp",
                                        "stepping", "fw-1.2.3");
  ASSERT_GT(n, 0);
  heartbeat_t hb;
  ASSERT_EQ(hb.decode(buf.data(), 0, n), n);
  EXPECT_EQ(hb.rig_id, "bench-7");
  EXPECT_EQ(hb.role, "ctrl");
  EXPECT_EQ(hb.contract_version, bus::kContractVersion);
  EXPECT_EQ(hb.pid, 4242);
  EXPECT_EQ(hb.state, "stepping");
  EXPECT_EQ(hb.firmware_id, "fw-1.2.3");
  EXPECT_EQ(rrlink_encode_heartbeat(buf.data(), 20, "bench-7", 1, "ctrl", 1, "dsp", "x", ""), -1);  // does not fit
}

}  // namespace
}  // namespace relayrig
