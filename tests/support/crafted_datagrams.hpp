#pragma once
// Crafted bad datagrams of the contract types: the encoding of a sample
// (support/lcm_samples.hpp) with a string or array length made zero, negative
// or larger than the datagram, or cut short. Every one of them is malformed,
// with the right fingerprint; the decoder must reject it without throwing
// (docs/bad-inputs.md lists them).
#include <climits>
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "support/lcm_samples.hpp"

namespace relayrig::testing {

template <class Msg>
std::vector<std::uint8_t> bytes_of(const Msg& m) {
  std::vector<std::uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// LCM integers are big-endian.
inline void put_i32(std::vector<std::uint8_t>& b, std::size_t at, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(u >> (24 - 8 * i));
}
inline std::int32_t get_i32(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u = (u << 8) | b[at + static_cast<std::size_t>(i)];
  return static_cast<std::int32_t>(u);
}

// Offsets of the string length fields in an encoding whose strings are
// printable and non-empty (the samples' are): an int32 L >= 2, then L - 1
// printable bytes, then a NUL. Found in the bytes rather than listed by hand;
// tests/bus/test_codec_fuzz.cpp checks the count per type against the .lcm files.
inline std::vector<std::size_t> string_length_offsets(const std::vector<std::uint8_t>& b) {
  std::vector<std::size_t> found;
  std::size_t i = 8;
  while (i + 4 <= b.size()) {
    const std::int32_t len = get_i32(b, i);
    bool is_string = len >= 2 && static_cast<std::size_t>(len) <= b.size() - i - 4 &&
                     b[i + 4 + static_cast<std::size_t>(len) - 1] == 0;
    for (std::size_t k = 0; is_string && k + 1 < static_cast<std::size_t>(len); ++k)
      is_string = b[i + 4 + k] >= 0x20 && b[i + 4 + k] < 0x7f;
    if (!is_string) {
      ++i;
      continue;
    }
    found.push_back(i);
    i += 4 + static_cast<std::size_t>(len);
  }
  return found;
}

// String lengths that are never valid: zero and negative (lcm-gen's decoder
// assigns length - 1 bytes), and more than the datagram holds.
inline std::vector<std::int32_t> bad_string_lengths(std::int32_t bytes_after_length) {
  return {0, -1, -2, -100, INT32_MIN, INT32_MIN + 1, bytes_after_length + 1, 0x40000000, INT32_MAX};
}
// Array lengths that are never valid for a sample of a few elements.
inline std::vector<std::int32_t> bad_array_lengths() { return {-1, -2, INT32_MIN, 1000, 0x40000000, INT32_MAX}; }

struct crafted_datagram {
  std::string defect;  // e.g. "string length -1 at byte 16"
  std::vector<std::uint8_t> bytes;
};

// telemetry_t's two array lengths in the encoding of its sample: num_channels
// just before the first channel name, num_samples just after the last unit.
struct telemetry_length_offsets {
  std::size_t num_channels;
  std::size_t num_samples;
};
inline telemetry_length_offsets telemetry_lengths(const std::vector<std::uint8_t>& sample_bytes) {
  const auto s = string_length_offsets(sample_bytes);  // source, 2 names, 2 units
  return {s.at(1) - 4, s.at(4) + 4 + static_cast<std::size_t>(get_i32(sample_bytes, s.at(4)))};
}

// Every string length of Msg's sample set to every bad value (and, for
// telemetry_t, every array length), one defect per datagram.
template <class Msg>
std::vector<crafted_datagram> bad_length_datagrams() {
  const auto good = bytes_of(sample<Msg>());
  std::vector<crafted_datagram> out;
  auto with = [&](std::size_t at, std::int32_t v, const char* what) {
    auto b = good;
    put_i32(b, at, v);
    out.push_back({std::string(what) + " " + std::to_string(v) + " at byte " + std::to_string(at), std::move(b)});
  };
  for (std::size_t at : string_length_offsets(good))
    for (std::int32_t v : bad_string_lengths(static_cast<std::int32_t>(good.size() - at - 4)))
      with(at, v, "string length");
  if constexpr (std::is_same_v<Msg, telemetry_t>) {
    const auto t = telemetry_lengths(good);
    for (std::int32_t v : bad_array_lengths()) with(t.num_channels, v, "num_channels");
    for (std::int32_t v : bad_array_lengths()) with(t.num_samples, v, "num_samples");
  }
  return out;
}

}  // namespace relayrig::testing
