#pragma once
// Encoding of LCM messages into caller-owned buffers, separate from transport.
// For the fixed-size real-time types (no strings, no variable arrays) encode
// and decode touch only the given buffer and the message: no allocation.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

#include "bus/wire_layout.hpp"

namespace relayrig::bus {

enum class decode_status {
  ok,
  foreign_fingerprint,  // another type (or another version of this type) on the channel
  malformed,            // right fingerprint, but truncated or corrupt
};

const char* to_string(decode_status status);

// The 64-bit fingerprint an LCM message starts with (big-endian).
inline std::int64_t fingerprint_of(const void* data, std::size_t size) {
  if (size < 8) return 0;
  const auto* b = static_cast<const std::uint8_t*>(data);
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | b[i];
  return static_cast<std::int64_t>(v);
}

// Decodes `data` into `out` after checking the fingerprint and every length
// inside the message (wire::well_formed): whatever the bytes, it returns a
// status and never throws. On anything but ok, `out` may be partly
// overwritten. Real-time safe for fixed-size types.
template <class Msg>
decode_status decode(const void* data, std::size_t size, Msg& out) noexcept {
  if (size < 8) return decode_status::malformed;
  if (fingerprint_of(data, size) != Msg::getHash()) return decode_status::foreign_fingerprint;
  if (size > static_cast<std::size_t>(std::numeric_limits<int>::max()) || !wire::well_formed<Msg>(data, size))
    return decode_status::malformed;
  try {
    // After the check only running out of memory for a string can throw.
    const int n = out.decode(data, 0, static_cast<int>(size));
    if (n < 0 || static_cast<std::size_t>(n) != size) return decode_status::malformed;
  } catch (...) {
    return decode_status::malformed;
  }
  return decode_status::ok;
}

// Encodes into a fixed buffer; returns the length, or -1 if it does not fit.
template <class Msg, std::size_t N>
int encode(const Msg& msg, std::array<std::uint8_t, N>& buffer) {
  return msg.encode(buffer.data(), 0, static_cast<int>(N));
}

}  // namespace relayrig::bus
