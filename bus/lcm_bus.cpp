#include "bus/lcm_bus.hpp"

#include <lcm/lcm.h>
#include <poll.h>

#include <ctime>

namespace relayrig::bus {

std::string regex_quote(const std::string& channel) {
  std::string out;
  out.reserve(channel.size() * 2);
  for (char c : channel) {
    if (std::string_view(".^$|()[]{}*+?\\").find(c) != std::string_view::npos) out.push_back('\\');
    out.push_back(c);
  }
  return out;
}

lcm_bus::lcm_bus(const std::string& url, std::shared_ptr<const bus_key> key)
    : url_(url), key_(std::move(key)), signer_(key_ ? std::make_unique<auth_signer>(key_) : nullptr) {
  lcm_ = lcm_create(url.c_str());
  if (!lcm_)
    throw bus_error("--lcm-url: LCM could not open '" + url +
                    "' (for udpm a multicast route is needed: ip route add 239.0.0.0/8 dev lo)");
  fd_ = lcm_get_fileno(lcm_);
}

lcm_bus::~lcm_bus() {
  for (const auto& s : dispatch_.subscriptions())
    if (s->transport_handle) lcm_unsubscribe(lcm_, static_cast<lcm_subscription_t*>(s->transport_handle));
  if (lcm_) lcm_destroy(lcm_);
}

bool lcm_bus::publish_raw(const char* channel, const void* data, int size) {
  return lcm_publish(lcm_, channel, data, static_cast<unsigned>(size)) == 0;
}

void lcm_bus::add_subscription(subscription_base& sub, const std::string& regex) {
  auto* handle = lcm_subscribe(lcm_, regex.c_str(), &lcm_bus::on_raw, &sub);
  if (!handle) throw bus_error("subscribe: LCM refused channel '" + sub.channel + "'");
  sub.transport_handle = handle;
  // Deep enough for bursts of retransmits; LCM drops beyond it and lockstep
  // recovers by retransmission.
  lcm_subscription_set_queue_capacity(handle, 256);
}

void lcm_bus::on_raw(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
  // Called from lcm_handle: nothing may unwind through LCM's C frames (deliver never throws).
  auto* sub = static_cast<subscription_base*>(user);
  sub->dispatch->deliver(*sub, rbuf->data, rbuf->data_size, message_info{channel, rbuf->recv_utime});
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

}  // namespace relayrig::bus
