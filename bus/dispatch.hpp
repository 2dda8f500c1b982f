#pragma once
// What every transport of the bus does with a message it received for a
// subscribed channel: decode it into the subscription's own message object
// (fixed-size types without allocation, bus/codec.hpp), hand it to the
// handler, count what it rejects, and keep an exception from a handler from
// unwinding into the transport (liblcm's C frames, or the real-time loop of
// bus/udp_bus.hpp). One definition for lcm_bus and udp_bus.
#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "bus/auth.hpp"
#include "bus/codec.hpp"

namespace relayrig::bus {

// A transport that cannot be opened (bad URL, no multicast route, a refused subscription).
struct bus_error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// What a handler learns about a message besides its content.
struct message_info {
  const char* channel;      // channel it arrived on
  std::int64_t recv_utime;  // [us] receive time (CLOCK_REALTIME) stamped by the transport
};

// What the subscriptions refused, for logging outside the real-time path.
struct rejection_counts {
  std::int64_t foreign_fingerprint = 0;
  std::int64_t malformed = 0;
  std::int64_t auth_refused = 0;  // with a bus key: unauthenticated, forged or replayed (bus/auth.hpp)
  std::int64_t total() const { return foreign_fingerprint + malformed + auth_refused; }
};

// What became of a message a subscription was given: decoded or not, and with a
// bus key, for the types that carry bus_auth_t, authentic or not.
struct delivery {
  decode_status decoded = decode_status::ok;
  auth_verdict auth = auth_verdict::ok;
  bool delivered() const { return decoded == decode_status::ok && auth == auth_verdict::ok; }
};

class message_dispatch;

struct subscription_base {
  explicit subscription_base(std::string c) : channel(std::move(c)) {}
  virtual ~subscription_base() = default;
  virtual delivery deliver(const void* data, std::size_t size, const message_info& info) = 0;
  std::string channel;                   // as given: a name, or a regex for lcm_bus::subscribe_matching
  message_dispatch* dispatch = nullptr;  // the owner
  void* transport_handle = nullptr;      // the transport's own handle of it (liblcm's subscription)
  // Set for a subscription of an authenticated_message type on a bus with a key:
  // the message is delivered only if authentic, fresh and new (bus/auth.hpp).
  std::unique_ptr<auth_verifier> verifier;
};

template <class Msg, class Handler>
struct typed_subscription final : subscription_base {
  typed_subscription(std::string c, Handler h) : subscription_base(std::move(c)), handler(std::move(h)) {}
  delivery deliver(const void* data, std::size_t size, const message_info& info) override {
    delivery d{decode(data, size, message)};
    if (d.decoded != decode_status::ok) return d;
    if (verifier) d.auth = verifier->check(info.channel, static_cast<const std::uint8_t*>(data), size, info.recv_utime);
    if (d.delivered()) handler(static_cast<const Msg&>(message), info);
    return d;
  }
  Msg message{};
  Handler handler;
};

class message_dispatch {
 public:
  // Keeps the subscription (allocated here, at set-up, never on the real-time path).
  // With `key`, a subscription of a type that carries bus_auth_t delivers only
  // authentic messages; other types (the real-time channels among them) are
  // not authenticated.
  template <class Msg, class Handler>
  subscription_base& add(std::string channel, Handler on_message, const std::shared_ptr<const bus_key>& key = nullptr) {
    subscriptions_.push_back(
        std::make_unique<typed_subscription<Msg, Handler>>(std::move(channel), std::move(on_message)));
    subscriptions_.back()->dispatch = this;
    if constexpr (authenticated_message<Msg>)
      if (key) subscriptions_.back()->verifier = std::make_unique<auth_verifier>(key);
    return *subscriptions_.back();
  }
  const std::vector<std::unique_ptr<subscription_base>>& subscriptions() const { return subscriptions_; }

  // Decodes and delivers one message; counts a rejection or a handler's
  // exception. Never throws. Real-time safe for fixed-size types.
  void deliver(subscription_base& sub, const void* data, std::size_t size, const message_info& info) noexcept;

  // Rejections since the last call, with the channel and kind of the most
  // recent one (counting happens on the real-time path, logging outside it).
  rejection_counts take_rejections(std::string* last_channel = nullptr, std::string* last_kind = nullptr);
  rejection_counts total_rejections() const { return total_rejections_; }
  rejection_counts pending_rejections() const { return pending_rejections_; }  // since the last take_rejections
  std::int64_t handler_errors() const { return handler_errors_; }
  std::string last_handler_error() const { return last_handler_error_.data(); }
  // Refusals of the bus key by kind, over every subscription (all zero without a key).
  auth_refusals auth_refused() const;

 private:
  void note_handler_error(const char* what) noexcept;

  std::vector<std::unique_ptr<subscription_base>> subscriptions_;
  rejection_counts pending_rejections_{};
  rejection_counts total_rejections_{};
  std::array<char, 64> last_rejected_channel_{};  // LCM channels are at most 63 characters
  delivery last_rejected_kind_{};
  std::int64_t handler_errors_ = 0;
  std::array<char, 128> last_handler_error_{};
};

}  // namespace relayrig::bus
