// Every contract type survives encode -> decode unchanged; the codec tells a
// foreign type and a truncated message apart from a good one.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

#include "bus/codec.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/telemetry_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

template <class Msg>
std::vector<std::uint8_t> encoded(const Msg& m) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(m.getEncodedSize()));
  EXPECT_EQ(m.encode(buf.data(), 0, static_cast<int>(buf.size())), static_cast<int>(buf.size()));
  return buf;
}

// Round trip: decode(encode(m)) re-encodes to the same bytes, and the samples
// are not all-zero (so equal bytes mean equal, non-trivial content).
template <class Msg>
void expect_round_trip(const Msg& original) {
  const auto bytes = encoded(original);
  Msg copy{};
  ASSERT_EQ(bus::decode(bytes.data(), bytes.size(), copy), bus::decode_status::ok);
  EXPECT_EQ(encoded(copy), bytes);
  EXPECT_NE(encoded(Msg{}), bytes) << "sample equals a default message: the round trip would prove nothing";
}

template <class T>
class ContractTypeRoundTrip : public ::testing::Test {};
using AllTypes = testing::all_contract_types<::testing::Types>;
TYPED_TEST_SUITE(ContractTypeRoundTrip, AllTypes);

TYPED_TEST(ContractTypeRoundTrip, DecodeOfEncodeReproducesTheBytes) { expect_round_trip(testing::sample<TypeParam>()); }

// The default message has empty strings (length 1: only the NUL) and empty
// arrays, the smallest lengths the wire check (bus/wire_layout.hpp) must accept.
TYPED_TEST(ContractTypeRoundTrip, DefaultMessageWithEmptyStringsRoundTrips) {
  const auto bytes = encoded(TypeParam{});
  TypeParam copy = testing::sample<TypeParam>();
  ASSERT_EQ(bus::decode(bytes.data(), bytes.size(), copy), bus::decode_status::ok);
  EXPECT_EQ(encoded(copy), bytes);
}

TYPED_TEST(ContractTypeRoundTrip, TruncatedMessageIsMalformed) {
  const auto bytes = encoded(testing::sample<TypeParam>());
  TypeParam out{};
  for (std::size_t cut : {std::size_t{0}, std::size_t{7}, std::size_t{8}, bytes.size() / 2, bytes.size() - 1}) {
    EXPECT_EQ(bus::decode(bytes.data(), cut, out), bus::decode_status::malformed) << "cut at " << cut;
  }
}

TEST(Codec, MessageOfAnotherTypeIsForeignNotMalformed) {
  const auto bytes = encoded(testing::sample<scalar_actuation_t>());
  scalar_sensors_t out{};
  EXPECT_EQ(bus::decode(bytes.data(), bytes.size(), out), bus::decode_status::foreign_fingerprint);
}

TEST(Codec, TrailingGarbageIsMalformed) {
  auto bytes = encoded(testing::sample<scalar_sensors_t>());
  bytes.push_back(0xAB);
  scalar_sensors_t out{};
  EXPECT_EQ(bus::decode(bytes.data(), bytes.size(), out), bus::decode_status::malformed);
}

TEST(Codec, RealTimeTypesHaveAFixedEncodedSize) {
  // Fixed size is what lets the lockstep rings keep 512-byte slots.
  EXPECT_EQ(phase_sensors_t{}.getEncodedSize(), testing::sample<phase_sensors_t>().getEncodedSize());
  EXPECT_EQ(phase_actuation_t{}.getEncodedSize(), testing::sample<phase_actuation_t>().getEncodedSize());
  EXPECT_EQ(test_record_t{}.getEncodedSize(), testing::sample<test_record_t>().getEncodedSize());
  EXPECT_LE(phase_sensors_t{}.getEncodedSize(), 512);
  EXPECT_LE(phase_actuation_t{}.getEncodedSize(), 512);
}

TEST(Codec, EncodeIntoATooSmallBufferFails) {
  std::array<std::uint8_t, 16> small{};
  EXPECT_LT(bus::encode(testing::sample<phase_sensors_t>(), small), 0);
}

}  // namespace
}  // namespace relayrig
