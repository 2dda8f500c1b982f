// The serial line's framing (serial_frame.h): CRC-16/GENIBUS, COBS, and a receiver that drops
// and counts every corrupted, truncated, oversized or unknown frame and resynchronises at the next
// delimiter.
#include <gtest/gtest.h>

#include <random>

#include "link_test_support.hpp"

namespace relayrig {
namespace {

using testing::bytes;

TEST(Crc16Genibus, MatchesTheCatalogueCheckValue) {
  // CRC-16/GENIBUS (a.k.a. CRC-16/EPC, CRC-16/DARC): width 16, poly 0x1021, init 0xFFFF, no
  // reflection, xorout 0xFFFF, check 0xD64E (Greg Cook's catalogue of parametrised CRCs).
  const char* text = "123456789";
  EXPECT_EQ(rrlink_crc16_genibus(reinterpret_cast<const std::uint8_t*>(text), 9), 0xD64E);
  EXPECT_EQ(rrlink_crc16_genibus(nullptr, 0), 0x0000);
}

TEST(Crc16Genibus, AZeroByteAppendedAfterTheCrcIsCaughtWhereCcittFalseMissesIt) {
  // Why the final XOR (serial_frame.h): with CCITT-FALSE (no xorout), CRC(M | crc_hi) == crc_lo * 2^8,
  // so M | crc | 0x00 (a delimiter turned into 0x01, which COBS decodes as one more zero) checks.
  const bytes m = {0x01, 0x11, 0x22, 0x33, 0x44};
  auto ccitt_false = [](const bytes& d, std::size_t n) { return rrlink_crc16_genibus(d.data(), n) ^ 0xFFFF; };
  bytes framed = m;
  const std::uint16_t c = static_cast<std::uint16_t>(ccitt_false(m, m.size()));
  framed.push_back(static_cast<std::uint8_t>(c >> 8));
  framed.push_back(static_cast<std::uint8_t>(c));
  framed.push_back(0x00);
  const std::size_t n = framed.size();
  EXPECT_EQ(ccitt_false(framed, n - 2), (framed[n - 2] << 8) | framed[n - 1]);  // the blind spot
  bytes genibus = m;
  const std::uint16_t g = rrlink_crc16_genibus(m.data(), m.size());
  genibus.push_back(static_cast<std::uint8_t>(g >> 8));
  genibus.push_back(static_cast<std::uint8_t>(g));
  genibus.push_back(0x00);
  EXPECT_NE(rrlink_crc16_genibus(genibus.data(), n - 2), (genibus[n - 2] << 8) | genibus[n - 1]);
}

bytes cobs(const bytes& in) {
  bytes out(RRLINK_COBS_MAX_ENCODED(in.size()));
  out.resize(rrlink_cobs_encode(in.data(), in.size(), out.data(), out.size()));
  return out;
}

TEST(Cobs, EncodesThePapersExamples) {
  EXPECT_EQ(cobs({0x00}), (bytes{0x01, 0x01}));
  EXPECT_EQ(cobs({0x00, 0x00}), (bytes{0x01, 0x01, 0x01}));
  EXPECT_EQ(cobs({0x11, 0x22, 0x00, 0x33}), (bytes{0x03, 0x11, 0x22, 0x02, 0x33}));
  EXPECT_EQ(cobs({0x11, 0x22, 0x33, 0x44}), (bytes{0x05, 0x11, 0x22, 0x33, 0x44}));
  EXPECT_EQ(cobs({0x11, 0x00, 0x00, 0x00}), (bytes{0x02, 0x11, 0x01, 0x01, 0x01}));
  bytes run254(254);
  for (int i = 0; i < 254; ++i) run254[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(i + 1);
  bytes expected = {0xFF};
  expected.insert(expected.end(), run254.begin(), run254.end());
  EXPECT_EQ(cobs(run254), expected);  // a full block ends the input: no empty block after it
  bytes with_zero = {0x00};
  with_zero.insert(with_zero.end(), run254.begin(), run254.end());
  expected.insert(expected.begin(), 0x01);
  EXPECT_EQ(cobs(with_zero), expected);
}

TEST(Cobs, RoundTripsAnyBytesAndNeverEmitsAZero) {
  std::mt19937 rng(12345);
  for (std::size_t size : {0u, 1u, 253u, 254u, 255u, 508u, 509u, 2096u}) {
    for (int trial = 0; trial < 20; ++trial) {
      bytes in(size);
      for (auto& b : in) b = static_cast<std::uint8_t>(rng() % 4 == 0 ? 0 : rng());  // plenty of zeros
      if (trial == 0) std::fill(in.begin(), in.end(), 0x55);                    // no zero at all
      const bytes enc = cobs(in);
      ASSERT_LE(enc.size(), RRLINK_COBS_MAX_ENCODED(size));
      EXPECT_EQ(std::count(enc.begin(), enc.end(), 0), 0);
      bytes work = enc;  // decode in place, as the receiver does
      const long m = rrlink_cobs_decode(work.data(), work.size(), work.data(), work.size());
      ASSERT_EQ(m, static_cast<long>(size));
      EXPECT_EQ(bytes(work.begin(), work.begin() + m), in);
    }
  }
}

TEST(Cobs, DecodeRefusesAZeroOrACodePastTheEnd) {
  bytes out(16);
  const bytes zero = {0x03, 0x11, 0x00};
  EXPECT_EQ(rrlink_cobs_decode(zero.data(), zero.size(), out.data(), out.size()), -1);
  const bytes past = {0x05, 0x11, 0x22};
  EXPECT_EQ(rrlink_cobs_decode(past.data(), past.size(), out.data(), out.size()), -1);
  const bytes fits = {0x03, 0x11, 0x22};
  EXPECT_EQ(rrlink_cobs_decode(fits.data(), fits.size(), out.data(), 1), -1);  // output too small
}

// A receiver and what it delivered.
struct receiver {
  rrlink_serial_rx rx{};
  rrlink_counters counters{};
  std::vector<testing::captured_message> frames;
  receiver() { rrlink_serial_rx_init(&rx); }
  static void deliver(void* self, rrlink_port port, const std::uint8_t* p, std::size_t n) {
    static_cast<receiver*>(self)->frames.push_back({port, bytes(p, p + n)});
  }
  void feed(const bytes& b) { rrlink_serial_feed(&rx, &counters, b.data(), b.size(), &receiver::deliver, this); }
};

const bytes kPayload = {0x11, 0x00, 0x22, 0x00, 0x00, 0x33, 0xFE, 0xFF, 0x01};

TEST(SerialFrame, RoundTripsInAnyChunking) {
  const bytes wire = testing::serial_frame(RRLINK_PORT_ACTUATION, kPayload);
  EXPECT_EQ(wire.front(), 0x00);
  EXPECT_EQ(wire.back(), 0x00);
  EXPECT_EQ(std::count(wire.begin(), wire.end(), 0), 2);  // only the delimiters
  receiver r;
  for (std::uint8_t b : wire) r.feed({b});  // byte by byte, as a UART interrupt hands them over
  r.feed(wire);                             // and whole
  ASSERT_EQ(r.frames.size(), 2u);
  for (const auto& f : r.frames) {
    EXPECT_EQ(f.port, RRLINK_PORT_ACTUATION);
    EXPECT_EQ(f.payload, kPayload);
  }
  EXPECT_EQ(rrlink_counters_errors(&r.counters), 0u);
}

TEST(SerialFrame, EverySingleByteCorruptionIsDroppedAndCountedAndTheNextFrameArrives) {
  const bytes wire = testing::serial_frame(RRLINK_PORT_SENSORS, kPayload);
  for (std::size_t i = 0; i < wire.size(); ++i) {  // delimiters too
    for (std::uint8_t mask : {0x01, 0x80, 0xFF, 0x5A}) {
      receiver r;
      bytes bad = wire;
      bad[i] ^= mask;
      r.feed(bad);
      r.feed(wire);
      ASSERT_EQ(r.frames.size(), 1u) << "byte " << i << " mask " << int(mask);
      EXPECT_EQ(r.frames[0].payload, kPayload);
      EXPECT_GE(rrlink_counters_errors(&r.counters), 1u) << "byte " << i << " mask " << int(mask);
    }
  }
}

TEST(SerialFrame, TruncatedFrameIsCountedAndTheReceiverResynchronises) {
  const bytes wire = testing::serial_frame(RRLINK_PORT_SENSORS, kPayload);
  receiver r;
  bytes cut(wire.begin(), wire.begin() + 5);
  cut.push_back(0x00);  // the line dropped the rest; the next delimiter ends it
  r.feed(cut);
  r.feed(wire);
  ASSERT_EQ(r.frames.size(), 1u);
  EXPECT_EQ(r.counters.cobs_errors + r.counters.crc_errors, 1u);
}

TEST(SerialFrame, NoiseBeforeTheFirstDelimiterIsOneBadFrame) {
  receiver r;
  r.feed({0x42, 0x13, 0x37, 0x99});  // joined mid-frame
  r.feed(testing::serial_frame(RRLINK_PORT_SENSORS, kPayload));
  EXPECT_EQ(r.frames.size(), 1u);
  EXPECT_EQ(rrlink_counters_errors(&r.counters), 1u);
}

TEST(SerialFrame, OversizedFrameIsCountedWithoutOverrunningTheBuffer) {
  receiver r;
  r.feed(bytes(RRLINK_SERIAL_MAX_WIRE + 100, 0x7E));
  r.feed({0x00});
  EXPECT_EQ(r.counters.oversized_frames, 1u);
  r.feed(testing::serial_frame(RRLINK_PORT_SENSORS, kPayload));
  EXPECT_EQ(r.frames.size(), 1u);
}

// A frame built by hand: COBS(port | payload | CRC) and the delimiter.
bytes raw_frame(std::uint8_t port, const bytes& payload) {
  bytes f = {port};
  f.insert(f.end(), payload.begin(), payload.end());
  const std::uint16_t crc = rrlink_crc16_genibus(f.data(), f.size());
  f.push_back(static_cast<std::uint8_t>(crc >> 8));
  f.push_back(static_cast<std::uint8_t>(crc));
  bytes w = cobs(f);
  w.push_back(0);
  return w;
}

TEST(SerialFrame, UnknownPortsAndShortFramesAreCounted) {
  receiver r;
  r.feed(raw_frame(0, kPayload));
  r.feed(raw_frame(RRLINK_PORT_COUNT, kPayload));
  r.feed(raw_frame(200, kPayload));
  EXPECT_EQ(r.counters.unknown_ports, 3u);
  r.feed({0x02, 0x07, 0x00});  // one byte: neither port nor CRC
  r.feed({0x03, 0x07, 0x08, 0x00});
  EXPECT_EQ(r.counters.short_frames, 2u);
  r.feed({0x00, 0x00, 0x00});  // idle delimiters are not frames
  EXPECT_EQ(rrlink_counters_errors(&r.counters), 5u);
  EXPECT_TRUE(r.frames.empty());
  r.feed(raw_frame(RRLINK_PORT_SENSORS, kPayload));
  EXPECT_EQ(r.frames.size(), 1u);
}

TEST(SerialFrame, RefusesWhatDoesNotFit) {
  rrlink_serial_tx tx{};
  bytes big(RRLINK_MAX_PAYLOAD + 1, 1);
  EXPECT_EQ(rrlink_serial_frame(&tx, RRLINK_PORT_RECORD, big.data(), big.size()), 0u);
  EXPECT_EQ(rrlink_serial_frame(&tx, RRLINK_PORT_NONE, big.data(), 4), 0u);
  bytes largest(RRLINK_MAX_PAYLOAD, 0x55);  // no zero at all: the most stuffing (one code byte per 254)
  EXPECT_GT(rrlink_serial_frame(&tx, RRLINK_PORT_RECORD, largest.data(), largest.size()), 0u);
}

}  // namespace
}  // namespace relayrig
