#pragma once
// Shared by the firmware-link tests: messages encoded by the C++ types the rest of the rig uses,
// datagrams and serial frames built by the link, and transports that keep what the link sends.
#include <cstdint>
#include <string>
#include <vector>

#include "firmware/link/fw_link.h"
#include "firmware/link/lcm_udp.h"
#include "firmware/link/serial_frame.h"

namespace relayrig::testing {

using bytes = std::vector<std::uint8_t>;

// The C++ (liblcm-gen) encoding of `msg`, fingerprint first.
template <class Msg>
bytes cpp_encoded(const Msg& msg) {
  bytes b(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// An LC02 datagram of `payload` on `channel`.
inline bytes datagram(const std::string& channel, const bytes& payload, std::uint32_t sequence = 7) {
  bytes d(RRLINK_LCM_MAX_DATAGRAM + 64);
  const std::size_t n =
      rrlink_lcm_frame(d.data(), d.size(), sequence, channel.data(), channel.size(), payload.data(), payload.size());
  d.resize(n);
  return d;
}

// The wire bytes of one serial frame (delimiter included).
inline bytes serial_frame(rrlink_port port, const bytes& payload) {
  static rrlink_serial_tx tx;
  const std::size_t n = rrlink_serial_frame(&tx, port, payload.data(), payload.size());
  return bytes(tx.wire, tx.wire + n);
}

// A transport that keeps every message the link sends (not real-time: a test's observer).
struct captured_message {
  rrlink_port port;
  bytes payload;
};
struct capture_transport {
  std::vector<captured_message> sent;
  static int transmit(void* self, rrlink_port port, const std::uint8_t* payload, std::size_t size) {
    static_cast<capture_transport*>(self)->sent.push_back({port, bytes(payload, payload + size)});
    return 0;
  }
  std::vector<captured_message> on(rrlink_port port) const {
    std::vector<captured_message> r;
    for (const auto& m : sent)
      if (m.port == port) r.push_back(m);
    return r;
  }
};

// A device that keeps every byte written to it, in order (a UART's or a socket's stand-in).
struct byte_sink {
  std::vector<bytes> writes;
  static int write(void* self, const std::uint8_t* data, std::size_t size) {
    static_cast<byte_sink*>(self)->writes.emplace_back(data, data + size);
    return 0;
  }
  bytes all() const {
    bytes b;
    for (const auto& w : writes) b.insert(b.end(), w.begin(), w.end());
    return b;
  }
};

}  // namespace relayrig::testing
