// Encode and decode of the real-time message types allocate nothing (they run
// inside the plant's and the controller's step).
#include <gtest/gtest.h>

#include <array>

#include "bus/codec.hpp"
#include "support/alloc_counter.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

template <class Msg>
void encode_decode_many(int times) {
  std::array<std::uint8_t, 4096> buf{};
  Msg msg = testing::sample<Msg>();
  Msg out{};
  testing::allocation_scope scope;
  for (int i = 0; i < times; ++i) {
    msg.utime = i;
    const int n = bus::encode(msg, buf);
    ASSERT_GT(n, 0);
    ASSERT_EQ(bus::decode(buf.data(), static_cast<std::size_t>(n), out), bus::decode_status::ok);
  }
  EXPECT_EQ(scope.count(), 0);
  EXPECT_EQ(out.utime, times - 1);
}

TEST(RealTimeCodec, PhaseSensorsAllocateNothing) { encode_decode_many<phase_sensors_t>(10000); }
TEST(RealTimeCodec, PhaseActuationAllocatesNothing) { encode_decode_many<phase_actuation_t>(10000); }
TEST(RealTimeCodec, ScalarSensorsAllocateNothing) { encode_decode_many<scalar_sensors_t>(10000); }
TEST(RealTimeCodec, ScalarActuationAllocatesNothing) { encode_decode_many<scalar_actuation_t>(10000); }
TEST(RealTimeCodec, TestRecordAllocatesNothing) { encode_decode_many<test_record_t>(1000); }

TEST(AllocationGuard, CountsAnOperatorNew) {
  // The guard itself must be able to fail.
  testing::allocation_scope scope;
  int* volatile p = new int(3);  // volatile: the compiler may not elide the allocation
  EXPECT_EQ(scope.count(), 1);
  delete p;
}

}  // namespace
}  // namespace relayrig
