#include "bus/lcm_bus.hpp"

#include <lcm/lcm.h>
#include <poll.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <exception>

namespace relayrig::bus {

const char* to_string(decode_status status) {
  switch (status) {
    case decode_status::ok: return "ok";
    case decode_status::foreign_fingerprint: return "foreign fingerprint";
    case decode_status::malformed: return "malformed";
  }
  return "?";
}

std::string regex_quote(const std::string& channel) {
  std::string out;
  out.reserve(channel.size() * 2);
  for (char c : channel) {
    if (std::string_view(".^$|()[]{}*+?\\").find(c) != std::string_view::npos) out.push_back('\\');
    out.push_back(c);
  }
  return out;
}

lcm_bus::lcm_bus(const std::string& url) : url_(url) {
  lcm_ = lcm_create(url.c_str());
  if (!lcm_)
    throw bus_error("--lcm-url: LCM could not open '" + url +
                    "' (for udpm a multicast route is needed: ip route add 239.0.0.0/8 dev lo)");
  fd_ = lcm_get_fileno(lcm_);
}

lcm_bus::~lcm_bus() {
  for (auto& s : subscriptions_)
    if (s->handle) lcm_unsubscribe(lcm_, s->handle);
  if (lcm_) lcm_destroy(lcm_);
}

bool lcm_bus::publish_raw(const char* channel, const void* data, int size) {
  return lcm_publish(lcm_, channel, data, static_cast<unsigned>(size)) == 0;
}

void lcm_bus::add_subscription(std::unique_ptr<subscription_base> sub, const std::string& regex) {
  sub->owner = this;
  sub->handle = lcm_subscribe(lcm_, regex.c_str(), &lcm_bus::on_raw, sub.get());
  if (!sub->handle) throw bus_error("subscribe: LCM refused channel '" + sub->channel + "'");
  // Deep enough for bursts of retransmits; LCM drops beyond it and lockstep
  // recovers by retransmission.
  lcm_subscription_set_queue_capacity(sub->handle, 256);
  subscriptions_.push_back(std::move(sub));
}

void lcm_bus::on_raw(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
  auto* sub = static_cast<subscription_base*>(user);
  lcm_bus& self = *sub->owner;
  decode_status st = decode_status::ok;
  // Called from lcm_handle: nothing may unwind through LCM's C frames. decode
  // does not throw, so whatever arrives here came from the handler.
  try {
    st = sub->deliver(rbuf->data, rbuf->data_size, message_info{channel, rbuf->recv_utime});
  } catch (const std::exception& e) {
    self.note_handler_error(e.what());
  } catch (...) {
    self.note_handler_error("an exception that is not a std::exception");
  }
  if (st == decode_status::ok) return;
  auto& p = self.pending_rejections_;
  auto& t = self.total_rejections_;
  if (st == decode_status::foreign_fingerprint) {
    ++p.foreign_fingerprint, ++t.foreign_fingerprint;
  } else {
    ++p.malformed, ++t.malformed;
  }
  std::strncpy(self.last_rejected_channel_.data(), channel, self.last_rejected_channel_.size() - 1);
  self.last_rejected_kind_ = st;
}

void lcm_bus::note_handler_error(const char* what) {
  ++handler_errors_;
  std::strncpy(last_handler_error_.data(), what, last_handler_error_.size() - 1);
}

int lcm_bus::wait(std::chrono::microseconds timeout) {
  pollfd pfd{fd_, POLLIN, 0};
  const auto us = timeout.count() < 0 ? 0 : timeout.count();
  timespec ts{static_cast<time_t>(us / 1000000), static_cast<long>((us % 1000000) * 1000)};
  int dispatched = 0;
  int ready = ppoll(&pfd, 1, &ts, nullptr);
  while (ready > 0 && (pfd.revents & POLLIN)) {
    if (lcm_handle(lcm_) != 0) break;
    ++dispatched;
    // Drain what is already queued without waiting again.
    timespec zero{0, 0};
    ready = ppoll(&pfd, 1, &zero, nullptr);
  }
  return dispatched;
}

rejection_counts lcm_bus::take_rejections(std::string* last_channel, std::string* last_kind) {
  const rejection_counts r = pending_rejections_;
  pending_rejections_ = {};
  if (last_channel) *last_channel = last_rejected_channel_.data();
  if (last_kind) *last_kind = to_string(last_rejected_kind_);
  return r;
}

}  // namespace relayrig::bus
