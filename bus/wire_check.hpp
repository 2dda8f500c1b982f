#pragma once
// A check of LCM's wire format before lcm-gen's decoder sees a buffer. The
// generated C++ decoder trusts the lengths inside a message: a string length of
// 0 or less makes it call std::string::assign with length -1 (std::length_error,
// and signed overflow for INT32_MIN), and a negative or huge array length makes
// it resize a vector to it (std::length_error, or gigabytes). So every length is
// checked here first, against the bytes that are really there.
//
// Wire format (LCM's, big-endian): the 8-byte fingerprint, then the fields in
// the order of the .lcm file with no padding: int8 1 byte, int32 4, int64 and
// double 8, a fixed array its elements back to back, a string an int32 length
// that counts the terminating NUL, the bytes and the NUL, a nested struct its
// fields without a fingerprint, a variable array its elements with the length
// taken from an earlier int32 field.
//
// Touches only the buffer: no allocation, real-time safe.
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace relayrig::bus::wire {

// The fields of one message type, in the order of its .lcm file: a
// specialisation per type (bus/wire_layout.hpp) with
//   static bool fields(reader& r);
// that walks them. There is no generic one, so that a type cannot be decoded
// before someone has written down its layout (tests/bus/test_codec.cpp proves
// every layout against the generated encoder).
template <class Msg>
struct layout;

class reader {
 public:
  // `data` starts with the fingerprint, which the walk skips.
  reader(const void* data, std::size_t size) : data_(static_cast<const std::uint8_t*>(data)), size_(size) {
    pos_ = size_ >= 8 ? 8 : size_;
    ok_ = size_ >= 8;
  }

  std::size_t remaining() const { return size_ - pos_; }
  // True when every field was well-formed and the last one ended the buffer.
  bool complete() const { return ok_ && pos_ == size_; }

  // `count` elements of a fixed-size primitive.
  bool i8(std::int64_t count = 1) { return skip(count, 1); }
  bool i32(std::int64_t count = 1) { return skip(count, 4); }
  bool i64(std::int64_t count = 1) { return skip(count, 8); }
  bool f64(std::int64_t count = 1) { return skip(count, 8); }

  // `count` strings, each with a length in [1, what is left] that ends at its
  // NUL, and no NUL before it (LCM's encoders write strlen + 1, so a string
  // with an inner NUL is no encoding of any message).
  bool string(std::int64_t count = 1) {
    if (count < 0) return fail();
    for (std::int64_t i = 0; i < count; ++i) {
      std::int32_t length = 0;
      if (!read_i32(length)) return false;
      if (length < 1 || static_cast<std::size_t>(length) > remaining()) return fail();
      const auto n = static_cast<std::size_t>(length);
      if (std::memchr(data_ + pos_, 0, n) != data_ + pos_ + n - 1) return fail();
      pos_ += n;
    }
    return ok_;
  }

  // An int32 field that is the length of later arrays: negative, or more
  // elements than the rest of the buffer could hold at `min_bytes_per_element`,
  // is malformed (0: an array that takes no bytes, only the sign is checked).
  bool length(std::int32_t& n, std::size_t min_bytes_per_element) {
    if (!read_i32(n)) return false;
    if (n < 0) return fail();
    if (min_bytes_per_element > 0 && static_cast<std::size_t>(n) > remaining() / min_bytes_per_element) return fail();
    return true;
  }

  // A nested struct: its fields, without a fingerprint.
  template <class Msg>
  bool nested() {
    return ok_ && layout<Msg>::fields(*this);
  }

 private:
  bool fail() { return ok_ = false; }
  bool skip(std::int64_t count, std::size_t element_bytes) {
    if (!ok_ || count < 0 || static_cast<std::uint64_t>(count) > remaining() / element_bytes) return fail();
    pos_ += static_cast<std::size_t>(count) * element_bytes;
    return true;
  }
  bool read_i32(std::int32_t& v) {
    if (!ok_ || remaining() < 4) return fail();
    const std::uint8_t* b = data_ + pos_;
    v = static_cast<std::int32_t>((std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) |
                                  (std::uint32_t{b[2]} << 8) | std::uint32_t{b[3]});
    pos_ += 4;
    return true;
  }

  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_;
  bool ok_;
};

// Minimum bytes of one encoded string: the int32 length and the NUL.
inline constexpr std::size_t kMinStringBytes = 5;

// True when `data` (fingerprint included) is a well-formed encoding of Msg
// that ends exactly at `size`.
template <class Msg>
bool well_formed(const void* data, std::size_t size) {
  reader r(data, size);
  return layout<Msg>::fields(r) && r.complete();
}

}  // namespace relayrig::bus::wire
