// Bounded random fuzzing of the message path (meaningful under the sanitizer
// build of ./rig.sh test). First, every contract type through the real
// subscription path (lcm_bus on memq://): crafted datagrams with bad string and
// array lengths, truncations, random bytes behind a valid fingerprint. No
// exception may escape, every rejected datagram is counted, what is accepted is
// a genuine encoding, and the bus still delivers a good message afterwards.
// Then the real-time path: mutated and random datagrams given to the
// fingerprint-checked decoder, and whatever decodes fed to the controller's
// step. Nothing may crash or read out of bounds; a changed fingerprint is never
// accepted; the controller disarms on non-finite input instead of integrating it.
#include <gtest/gtest.h>

#include <chrono>
#include <climits>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "bus/codec.hpp"
#include "bus/lcm_bus.hpp"
#include "firmware/controller.hpp"
#include "support/crafted_datagrams.hpp"

namespace relayrig {
namespace {

// xorshift64*: deterministic, so a failure is reproducible from the seed.
struct rng {
  std::uint64_t s;
  std::uint64_t next() {
    s ^= s >> 12;
    s ^= s << 25;
    s ^= s >> 27;
    return s * 2685821657736338717ULL;
  }
};

using testing::bytes_of;
using testing::get_i32;
using testing::put_i32;
using testing::string_length_offsets;

// String fields per type, from lcmtypes/*.lcm (telemetry_t: source and the
// sample's two channel names and two units).
template <class Msg> constexpr std::size_t kStringFields = 0;
template <> constexpr std::size_t kStringFields<heartbeat_t> = 5;  // rig_id, role, host, state, firmware_id
template <> constexpr std::size_t kStringFields<ctrl_ack_t> = 1;
template <> constexpr std::size_t kStringFields<plant_status_t> = 5;
template <> constexpr std::size_t kStringFields<ground_truth_t> = 3;
template <> constexpr std::size_t kStringFields<telemetry_t> = 5;
template <> constexpr std::size_t kStringFields<tuning_event_t> = 3;

// What became of one datagram on a subscription.
enum class outcome { delivered, malformed, foreign, lost };
std::ostream& operator<<(std::ostream& os, outcome o) {
  const char* names[] = {"delivered", "malformed", "foreign fingerprint", "lost (neither delivered nor counted)"};
  return os << names[static_cast<int>(o)];
}

// One subscription of Msg on memq://, fed one datagram at a time, so that each
// outcome is known: delivered to the handler, or counted as rejected.
template <class Msg>
class subscription_probe {
 public:
  subscription_probe() {
    lcm_.subscribe<Msg>("FUZZ", [this](const Msg& m, const bus::message_info&) {
      ++delivered_;
      // What is accepted must be a genuine encoding: the message re-encodes to
      // exactly the bytes that arrived.
      if (bytes_of(m) != in_flight_) ++not_genuine_;
    });
  }

  outcome send(const std::vector<std::uint8_t>& bytes) {
    in_flight_ = bytes;
    const auto before = lcm_.total_rejections();
    const int delivered_before = delivered_;
    EXPECT_TRUE(lcm_.publish_raw("FUZZ", bytes.data(), static_cast<int>(bytes.size())));
    lcm_.wait(std::chrono::seconds(1));  // memq:// queues synchronously: returns at once
    const auto after = lcm_.total_rejections();
    if (delivered_ > delivered_before) return outcome::delivered;
    if (after.malformed > before.malformed) return outcome::malformed;
    if (after.foreign_fingerprint > before.foreign_fingerprint) return outcome::foreign;
    return outcome::lost;
  }

  int not_genuine() const { return not_genuine_; }
  std::int64_t handler_errors() const { return lcm_.handler_errors(); }

 private:
  bus::lcm_bus lcm_{"memq://"};
  std::vector<std::uint8_t> in_flight_;
  int delivered_ = 0;
  int not_genuine_ = 0;
};

template <class T>
class EveryTypeThroughTheSubscription : public ::testing::Test {};
using AllTypes = testing::all_contract_types<::testing::Types>;
TYPED_TEST_SUITE(EveryTypeThroughTheSubscription, AllTypes);

TYPED_TEST(EveryTypeThroughTheSubscription, BadLengthsAndTruncationsAreCountedAsMalformed) {
  subscription_probe<TypeParam> probe;
  const auto good = bytes_of(testing::sample<TypeParam>());
  int sent = 0, malformed = 0;
  auto must_be_malformed = [&](const std::vector<std::uint8_t>& b, const std::string& defect) {
    ++sent;
    const auto o = probe.send(b);
    if (o == outcome::malformed) ++malformed;
    EXPECT_EQ(o, outcome::malformed) << defect;
  };

  // Every string length made 0, negative, beyond the buffer (and telemetry_t's
  // array lengths negative or beyond it); every string's NUL removed; a NUL
  // inside every string.
  const auto strings = string_length_offsets(good);
  ASSERT_EQ(strings.size(), kStringFields<TypeParam>) << "string fields found in the sample's encoding";
  for (const auto& d : testing::bad_length_datagrams<TypeParam>()) must_be_malformed(d.bytes, d.defect);
  for (std::size_t at : strings) {
    auto no_nul = good;
    no_nul[at + 4 + static_cast<std::size_t>(get_i32(good, at)) - 1] = 'x';
    must_be_malformed(no_nul, "string without its NUL at byte " + std::to_string(at));
    auto inner_nul = good;
    inner_nul[at + 4] = 0;
    must_be_malformed(inner_nul, "NUL inside the string at byte " + std::to_string(at));
  }
  // Every truncation, and one byte too many.
  for (std::size_t cut = 0; cut < good.size(); ++cut)
    must_be_malformed(std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(cut)),
                      "truncated to " + std::to_string(cut) + " bytes");
  auto longer = good;
  longer.push_back(0);
  must_be_malformed(longer, "one trailing byte");

  EXPECT_EQ(malformed, sent);
  EXPECT_EQ(probe.handler_errors(), 0);
  // The bus is still alive: the good message is delivered after all of these.
  EXPECT_EQ(probe.send(good), outcome::delivered);
  EXPECT_EQ(probe.not_genuine(), 0);
}

TYPED_TEST(EveryTypeThroughTheSubscription, RandomBytesBehindAValidFingerprintAreGenuineOrCounted) {
  subscription_probe<TypeParam> probe;
  const auto good = bytes_of(testing::sample<TypeParam>());
  rng r{0xC0FFEE ^ good.size()};
  int delivered = 0, rejected = 0;
  auto count = [&](outcome o) {
    EXPECT_NE(o, outcome::lost) << "neither delivered nor counted";
    (o == outcome::delivered ? delivered : rejected) += 1;
  };
  for (int i = 0; i < 1500; ++i) {
    // A valid fingerprint, then random bytes of a random length up to twice the sample's.
    std::vector<std::uint8_t> b(good.begin(), good.begin() + 8);
    b.resize(8 + r.next() % (2 * good.size()));
    for (std::size_t k = 8; k < b.size(); ++k) b[k] = static_cast<std::uint8_t>(r.next());
    count(probe.send(b));
  }
  for (int i = 0; i < 1500; ++i) {
    // The sample with a few bytes past the fingerprint overwritten: int32
    // words that are lengths when they land on one.
    auto b = good;
    const int words = 1 + static_cast<int>(r.next() % 3);
    for (int w = 0; w < words && b.size() >= 12; ++w) {
      static constexpr std::int32_t kNasty[] = {0, -1, INT32_MIN, INT32_MAX, 1, 2, 0x10000};
      const std::size_t at = 8 + r.next() % (b.size() - 11);
      put_i32(b, at, r.next() % 2 ? kNasty[r.next() % 7] : static_cast<std::int32_t>(r.next()));
    }
    count(probe.send(b));
  }
  EXPECT_GT(rejected, 0);
  // Whatever was accepted re-encoded to the bytes received (not_genuine counts the others).
  EXPECT_EQ(probe.not_genuine(), 0) << delivered << " delivered";
  EXPECT_EQ(probe.handler_errors(), 0);
  EXPECT_EQ(probe.send(good), outcome::delivered);
}

// telemetry_t is the one type with variable arrays: num_channels sizes two
// string arrays and, with num_samples, the samples.
TEST(TelemetryArrays, LengthsConsistentWithNoBytesAreAnEncoding) {
  // No channels: num_samples then takes no bytes, and any count >= 0 is what
  // the generated encoder writes for such a message.
  subscription_probe<telemetry_t> probe;
  telemetry_t empty{};
  empty.source = "ctrl";
  empty.num_samples = 7;
  EXPECT_EQ(probe.send(bytes_of(empty)), outcome::delivered);
  auto negative = bytes_of(empty);
  put_i32(negative, negative.size() - 4, -7);
  EXPECT_EQ(probe.send(negative), outcome::malformed);
  EXPECT_EQ(probe.not_genuine(), 0);
}

// A handler that throws must not unwind through LCM's C code or end the bus.
TEST(SubscriptionHandler, AnExceptionIsCountedAndTheBusGoesOn) {
  bus::lcm_bus lcm("memq://");
  int heartbeats = 0, statuses = 0;
  lcm.subscribe<heartbeat_t>("HB", [&](const heartbeat_t& hb, const bus::message_info&) {
    ++heartbeats;
    throw std::runtime_error("handler failed on " + hb.rig_id);
  });
  lcm.subscribe<plant_status_t>("PS", [&](const plant_status_t&, const bus::message_info&) { ++statuses; });
  const auto hb = bytes_of(testing::sample<heartbeat_t>());
  const auto ps = bytes_of(testing::sample<plant_status_t>());
  for (int i = 0; i < 3; ++i) {
    lcm.publish_raw("HB", hb.data(), static_cast<int>(hb.size()));
    lcm.publish_raw("PS", ps.data(), static_cast<int>(ps.size()));
  }
  int dispatched = 0;
  for (int i = 0; i < 10 && dispatched < 6; ++i) EXPECT_NO_THROW(dispatched += lcm.wait(std::chrono::seconds(1)));
  EXPECT_EQ(dispatched, 6);
  EXPECT_EQ(heartbeats, 3);
  EXPECT_EQ(statuses, 3);
  EXPECT_EQ(lcm.handler_errors(), 3);
  EXPECT_EQ(lcm.last_handler_error(), "handler failed on bench-7");
  EXPECT_EQ(lcm.total_rejections().total(), 0);  // a handler's failure is not a rejected message
}

template <class Sensors, class Actuation, class Step>
void fuzz(std::uint64_t seed, int iterations, Step step) {
  rng r{seed};
  const auto good = bytes_of(testing::sample<Sensors>());
  firmware::controller ctrl({});
  ctrl_command_t cmd{};
  cmd.mode = ctrl_command_t::MODE_CLOSED_LOOP;
  cmd.current_kp = 1.0;
  cmd.current_ki = 10.0;
  cmd.current_limit_a = 10.0;
  cmd.voltage_limit_v = 100.0;
  ctrl_ack_t ack{};
  ctrl.command(cmd, ack);
  int accepted = 0, foreign = 0;
  for (int i = 0; i < iterations; ++i) {
    std::vector<std::uint8_t> buf = good;
    const int mutations = 1 + static_cast<int>(r.next() % 8);
    for (int m = 0; m < mutations; ++m) {
      switch (r.next() % 4) {
        case 0: buf[r.next() % buf.size()] ^= static_cast<std::uint8_t>(1u << (r.next() % 8)); break;
        case 1: buf[r.next() % buf.size()] = static_cast<std::uint8_t>(r.next()); break;
        case 2: buf.resize(r.next() % (buf.size() + 16)); if (buf.empty()) buf.push_back(0); break;
        default: buf.push_back(static_cast<std::uint8_t>(r.next())); break;
      }
    }
    Sensors s{};
    const auto st = bus::decode(buf.data(), buf.size(), s);
    const bool fingerprint_kept = buf.size() >= 8 && std::equal(buf.begin(), buf.begin() + 8, good.begin());
    if (!fingerprint_kept && buf.size() >= 8) {
      EXPECT_NE(st, bus::decode_status::ok);
    }
    if (st == bus::decode_status::foreign_fingerprint) ++foreign;
    if (st != bus::decode_status::ok) continue;
    ++accepted;
    Actuation a{};
    step(ctrl, s, a);
  }
  // The mutations must exercise both outcomes, or the loop proves nothing.
  EXPECT_GT(accepted, iterations / 20);
  EXPECT_GT(foreign, 0);
}

TEST(CodecFuzz, MutatedScalarSensorsNeverCrashDecodeOrController) {
  fuzz<scalar_sensors_t, scalar_actuation_t>(0x9E3779B97F4A7C15ULL, 200000,
                                             [](firmware::controller& c, const scalar_sensors_t& s, scalar_actuation_t& a) {
                                               c.step_scalar(s, a);
                                               if (!std::isfinite(s.y)) {
                                                 EXPECT_EQ(a.enable, 0);
                                               }
                                               EXPECT_TRUE(std::isfinite(a.u));
                                             });
}

TEST(CodecFuzz, MutatedPhaseSensorsNeverCrashDecodeOrController) {
  fuzz<phase_sensors_t, phase_actuation_t>(0xD1B54A32D192ED03ULL, 200000,
                                           [](firmware::controller& c, const phase_sensors_t& s, phase_actuation_t& a) {
                                             c.step_phase(s, a);
                                             for (double v : a.phase_voltage_v) EXPECT_TRUE(std::isfinite(v));
                                           });
}

TEST(CodecFuzz, RandomDatagramsAreNeverAcceptedAsCommands) {
  rng r{42};
  int ok = 0;
  for (int i = 0; i < 100000; ++i) {
    std::vector<std::uint8_t> buf(r.next() % 300);
    for (auto& b : buf) b = static_cast<std::uint8_t>(r.next());
    ctrl_command_t c{};
    if (bus::decode(buf.data(), buf.size(), c) == bus::decode_status::ok) ++ok;
  }
  EXPECT_EQ(ok, 0);  // a random 64-bit fingerprint matches with probability 2^-64
}

}  // namespace
}  // namespace relayrig
