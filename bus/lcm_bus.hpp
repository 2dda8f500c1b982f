#pragma once
// A thin owner of one LCM instance (C API, so that receiving a message builds no
// std::string for its channel). Typed subscriptions decode into a message held
// by the subscription and count what they reject; the one place a process
// blocks on the bus is wait(). No datagram can end a process: decoding never
// throws (bus/codec.hpp), and an exception from a handler is caught before it
// reaches LCM's C code, counted (handler_errors()) and the bus goes on.
#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "bus/auth.hpp"
#include "bus/codec.hpp"
#include "bus/dispatch.hpp"
#include "realtime/clock.hpp"

struct _lcm_t;
struct _lcm_subscription_t;
struct _lcm_recv_buf_t;

namespace relayrig::bus {

// LCM treats a subscription channel as a regular expression; this quotes one.
std::string regex_quote(const std::string& channel);

class lcm_bus {
 public:
  // Opens the LCM provider at `url` (e.g. kDefaultLcmUrl); throws bus_error naming
  // the URL when LCM refuses it (bad URL, no multicast route). With a bus `key`
  // (by default this process's, --bus-key: bus/auth.hpp), the types that carry
  // bus_auth_t are signed when published and delivered only when authentic.
  explicit lcm_bus(const std::string& url, std::shared_ptr<const bus_key> key = process_bus_key());
  ~lcm_bus();
  lcm_bus(const lcm_bus&) = delete;
  lcm_bus& operator=(const lcm_bus&) = delete;

  const std::string& url() const { return url_; }
  const std::shared_ptr<const bus_key>& key() const { return key_; }

  // Publishes raw bytes; returns false if LCM failed to send. Real-time safe
  // for messages below one datagram (udpm sends them in place).
  bool publish_raw(const char* channel, const void* data, int size);

  // Encodes into an internal buffer and publishes (signed: publish_encoded). Not
  // for concurrent use.
  template <class Msg>
  bool publish(const std::string& channel, const Msg& msg) {
    const int size = msg.getEncodedSize();
    if (static_cast<std::size_t>(size) > scratch_.size()) scratch_.resize(static_cast<std::size_t>(size));
    if (msg.encode(scratch_.data(), 0, size) < 0) return false;
    return publish_encoded<Msg>(channel.c_str(), scratch_.data(), size);
  }

  // Publishes a Msg already encoded into `data` (`size` bytes, the whole
  // message): a type that carries bus_auth_t is first signed in place when the
  // bus has a key (false, nothing sent, if it cannot be). Not for concurrent use.
  template <class Msg>
  bool publish_encoded(const char* channel, std::uint8_t* data, int size) {
    if constexpr (authenticated_message<Msg>)
      if (signer_ && !signer_->sign(channel, data, static_cast<std::size_t>(size), realtime::wall_utime())) return false;
    return publish_raw(channel, data, size);
  }

  // Calls `on_message(msg, info)` for every message on `channel` that decodes as
  // Msg; counts and drops others. The message object is owned by the
  // subscription and reused, so fixed-size types are decoded without allocation.
  // If `on_message` throws, the exception stops there: it is counted in
  // handler_errors() and wait() goes on with the next message (a handler that
  // must end the caller's loop sets a flag the loop reads).
  template <class Msg, class Handler>
  void subscribe(const std::string& channel, Handler on_message) {
    add_subscription(dispatch_.add<Msg>(channel, std::move(on_message), key_), regex_quote(channel));
  }
  // The same for every channel matching an LCM regular expression (anchored),
  // e.g. "RIG\\..*\\.HEARTBEAT".
  template <class Msg, class Handler>
  void subscribe_matching(const std::string& channel_regex, Handler on_message) {
    add_subscription(dispatch_.add<Msg>(channel_regex, std::move(on_message), key_), channel_regex);
  }

  // Waits at most `timeout` for traffic, then dispatches every message already
  // received (without waiting again). Returns the number of messages dispatched,
  // 0 on timeout. The single blocking point of every lockstep exchange.
  int wait(std::chrono::microseconds timeout);

  // Rejections since the last call, summed over all subscriptions, with the
  // channel and kind of the most recent one; for status messages and logs
  // (counting happens on the real-time path, logging outside it).
  rejection_counts take_rejections(std::string* last_channel = nullptr, std::string* last_kind = nullptr) {
    return dispatch_.take_rejections(last_channel, last_kind);
  }
  rejection_counts total_rejections() const { return dispatch_.total_rejections(); }
  // The line to log about what was rejected since the last line, at most one a
  // second (a flood of forgeries is one line a second), else empty: "rejected 3
  // message(s), last on RIG.r1.RECORD: unauthenticated".
  std::string rejections_report() {
    const auto now = std::chrono::steady_clock::now();
    if (dispatch_.pending_rejections().total() == 0 || now - last_rejections_report_ < std::chrono::seconds(1)) return {};
    last_rejections_report_ = now;
    std::string channel, kind;
    const rejection_counts rejected = take_rejections(&channel, &kind);
    return "rejected " + std::to_string(rejected.total()) + " message(s), last on " + channel + ": " + kind;
  }

  // Exceptions thrown by subscription handlers since construction, caught in
  // the dispatch, with the what() of the most recent one (truncated to 127
  // characters); a non-zero count is a bug in a handler, for logs and status.
  std::int64_t handler_errors() const { return dispatch_.handler_errors(); }
  std::string last_handler_error() const { return dispatch_.last_handler_error(); }

  // With a key: what this bus's subscriptions refused, by kind (also in
  // rejection_counts::auth_refused).
  auth_refusals auth_refused() const { return dispatch_.auth_refused(); }

 private:
  void add_subscription(subscription_base& sub, const std::string& regex);
  static void on_raw(const _lcm_recv_buf_t* rbuf, const char* channel, void* user);

  std::string url_;
  std::shared_ptr<const bus_key> key_;
  std::unique_ptr<auth_signer> signer_;  // with a key
  _lcm_t* lcm_ = nullptr;
  int fd_ = -1;
  std::chrono::steady_clock::time_point last_rejections_report_{};
  message_dispatch dispatch_;
  std::vector<std::uint8_t> scratch_ = std::vector<std::uint8_t>(4096);
};

}  // namespace relayrig::bus
