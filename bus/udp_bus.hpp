#pragma once
// The real-time channels' own transport (docs/realtime.md): one non-blocking
// UDP socket on the udpm multicast group of the LCM URL that sends and reads
// LCM's small-message datagrams itself ("LC02", sequence, channel, payload:
// the framing of firmware/link/lcm_udp.h, the same a real DSP uses), so that
// liblcm's processes on the bus (lcm-spy, lcm-logger, rig tune) see exactly the
// traffic they would see from liblcm, while the real-time thread reads its
// socket without liblcm's receive thread in between: liblcm's udpm provider
// reads every datagram in a thread of its own and wakes lcm_handle through a
// pipe, two thread wake-ups per message, tens of microseconds each here.
//
// The interface is lcm_bus's (subscribe, publish_raw, wait), so that the
// lockstep links (bus/lockstep.hpp) and the realtime loops run on either; and
// spin(), the busy-poll of a controller that must not sleep in its critical
// window. After construction and subscription nothing here allocates or locks:
// publish_raw, poll, wait and spin are real-time safe (a system call each,
// sendto / recv / ppoll, none of which blocks but ppoll's bounded wait).
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "bus/contract.hpp"
#include "bus/dispatch.hpp"
#include "firmware/link/lcm_udp.h"

namespace relayrig::fwlink {
class udpm_socket;
}

namespace relayrig::bus {

// What the transport's socket was given, for a run's summary: what was asked,
// what the kernel granted.
struct udp_bus_setup {
  int busy_poll_us_asked = 0;      // SO_BUSY_POLL
  bool busy_poll_granted = false;  // (a no-op on loopback, which has no NAPI: the spin is ours)
  int busy_poll_errno = 0;
  int recv_buffer_asked = 0;    // [bytes] recv_buf_size of the URL (SO_RCVBUF)
  int recv_buffer_granted = 0;  // [bytes] what the kernel reports (twice the request, capped)
};

static_assert(kRealtimePortOffset == RRLINK_REALTIME_PORT_OFFSET, "one rule for the C link and the bus");

class udp_bus {
 public:
  // True for a udpm:// URL (anything else, memq:// for one, stays on liblcm).
  static bool supports(const std::string& url);

  // Joins the group of `url` (udpm://group:port?ttl=N[&recv_buf_size=B]) on
  // port + port_offset and asks for SO_BUSY_POLL of `busy_poll_us` (0: not
  // asked). Throws bus_error naming the URL (and what is wrong with it, or the
  // call that failed).
  explicit udp_bus(const std::string& url, int busy_poll_us = 50, int port_offset = 0);
  ~udp_bus();
  udp_bus(const udp_bus&) = delete;
  udp_bus& operator=(const udp_bus&) = delete;

  const std::string& url() const { return url_; }
  const udp_bus_setup& setup() const { return setup_; }

  // One small-message datagram to the group; false if it does not fit one or
  // sendto refused it. Real-time safe.
  bool publish_raw(const char* channel, const void* data, int size);

  // Calls `on_message(msg, info)` for every message on `channel` (an exact
  // name: no regular expressions on the real-time path) that decodes as Msg;
  // counts and drops others. As lcm_bus::subscribe. Not real-time (allocates).
  template <class Msg, class Handler>
  void subscribe(const std::string& channel, Handler on_message) {
    dispatch_.add<Msg>(channel, std::move(on_message));
  }

  // Dispatches every datagram already queued on the socket, without waiting.
  // Returns the number of messages handed to a subscription.
  int poll();
  // Waits at most `timeout` for a datagram (ppoll; no wait for 0), then poll().
  // The same contract as lcm_bus::wait: the single blocking point of a lockstep exchange.
  int wait(std::chrono::microseconds timeout);
  // Busy-polls (poll() in a loop, never sleeping) until a message was handed
  // to a subscription or `timeout` has passed. Returns the count, 0 on timeout.
  int spin(std::chrono::microseconds timeout);

  rejection_counts take_rejections(std::string* last_channel = nullptr, std::string* last_kind = nullptr) {
    return dispatch_.take_rejections(last_channel, last_kind);
  }
  rejection_counts total_rejections() const { return dispatch_.total_rejections(); }
  std::int64_t handler_errors() const { return dispatch_.handler_errors(); }
  // Datagrams that were not LCM small messages (bad magic, truncated, a
  // fragment of a large message, a channel name too long), and well-formed
  // ones for channels nobody here subscribed (other_channels: not errors).
  const rrlink_counters& datagram_counters() const { return counters_; }
  std::int64_t datagrams_sent() const { return sequence_; }

 private:
  // Frames an LCM small message into tx_ (numbered); its size, 0 if it does not fit.
  std::size_t frame(const char* channel, const void* data, int size);
  std::string url_;
  std::unique_ptr<fwlink::udpm_socket> socket_;
  udp_bus_setup setup_{};
  message_dispatch dispatch_;
  rrlink_counters counters_{};
  std::uint32_t sequence_ = 0;
  std::array<std::uint8_t, RRLINK_LCM_MAX_DATAGRAM> tx_{};
  std::array<std::uint8_t, 65536> rx_{};  // the largest UDP datagram: anything on the group fits
};

}  // namespace relayrig::bus
