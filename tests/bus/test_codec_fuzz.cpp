// Bounded random fuzzing of the real-time message path (meaningful under the
// sanitizer build of ./rig.sh test): mutated and random datagrams given to the
// fingerprint-checked decoder, and whatever decodes fed to the controller's
// step. Nothing may crash or read out of bounds; a changed fingerprint is never
// accepted; the controller disarms on non-finite input instead of integrating it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "bus/codec.hpp"
#include "firmware/controller.hpp"
#include "support/lcm_samples.hpp"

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

template <class Msg>
std::vector<std::uint8_t> bytes_of(const Msg& m) {
  std::vector<std::uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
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
