#include "bus/udp_bus.hpp"

#include <poll.h>
#include <sys/socket.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <ctime>
#include <stdexcept>
#include <string_view>

#include "firmware/link/posix_io.hpp"
#include "realtime/clock.hpp"

namespace relayrig::bus {
namespace {

// recv_buf_size=B of a udpm URL, 0 if absent (parse_udpm_url has checked it).
int recv_buf_size_of(std::string_view url) {
  constexpr std::string_view key = "recv_buf_size=";
  const auto at = url.find(key);
  if (at == std::string_view::npos) return 0;
  int v = 0;
  const char* first = url.data() + at + key.size();
  std::from_chars(first, url.data() + url.size(), v);
  return v;
}

}  // namespace

bool udp_bus::supports(const std::string& url) { return url.rfind("udpm://", 0) == 0; }

udp_bus::udp_bus(const std::string& url, int busy_poll_us, int port_offset) : url_(url) {
  try {
    fwlink::udpm_address address = fwlink::parse_udpm_url(url);
    address.port += port_offset;
    if (address.port > 65535) throw std::invalid_argument("--lcm-url: expected a port below 65535, got '" + url + "'");
    socket_ = std::make_unique<fwlink::udpm_socket>(address);
  } catch (const std::invalid_argument& e) {
    throw bus_error(e.what());
  } catch (const std::runtime_error& e) {
    throw bus_error("--lcm-url: cannot open '" + url + "' for the real-time channels: " + e.what());
  }
  const int fd = socket_->fd();
  setup_.recv_buffer_asked = recv_buf_size_of(url);
  if (setup_.recv_buffer_asked > 0)
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &setup_.recv_buffer_asked, sizeof setup_.recv_buffer_asked);
  socklen_t len = sizeof setup_.recv_buffer_granted;
  getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &setup_.recv_buffer_granted, &len);
  setup_.busy_poll_us_asked = busy_poll_us;
  if (busy_poll_us > 0) {
    setup_.busy_poll_granted = setsockopt(fd, SOL_SOCKET, SO_BUSY_POLL, &busy_poll_us, sizeof busy_poll_us) == 0;
    if (!setup_.busy_poll_granted) setup_.busy_poll_errno = errno;
  }
}

udp_bus::~udp_bus() = default;

std::size_t udp_bus::frame(const char* channel, const void* data, int size) {
  if (size < 0) return 0;
  const std::size_t n = rrlink_lcm_frame(tx_.data(), tx_.size(), sequence_, channel, std::strlen(channel),
                                         static_cast<const std::uint8_t*>(data), static_cast<std::size_t>(size));
  if (n > 0) ++sequence_;
  return n;
}

bool udp_bus::publish_raw(const char* channel, const void* data, int size) {
  const std::size_t n = frame(channel, data, size);
  return n > 0 && fwlink::udpm_socket::write(socket_.get(), tx_.data(), n) == 0;
}

int udp_bus::poll() {
  int dispatched = 0;
  long n;
  while ((n = socket_->receive(rx_.data(), rx_.size())) >= 0) {
    rrlink_lcm_message m;
    switch (rrlink_lcm_parse(rx_.data(), static_cast<std::size_t>(n), &m)) {
      case RRLINK_LCM_OK: break;
      case RRLINK_LCM_TRUNCATED_HEADER: ++counters_.truncated_header; continue;
      case RRLINK_LCM_BAD_MAGIC: ++counters_.bad_magic; continue;
      case RRLINK_LCM_FRAGMENT: ++counters_.fragments_refused; continue;
      case RRLINK_LCM_CHANNEL_TOO_LONG: ++counters_.channel_too_long; continue;
      case RRLINK_LCM_CHANNEL_UNTERMINATED: ++counters_.channel_unterminated; continue;
    }
    subscription_base* to = nullptr;
    for (const auto& s : dispatch_.subscriptions())
      if (s->channel.size() == m.channel_length && std::memcmp(s->channel.data(), m.channel, m.channel_length) == 0)
        to = s.get();
    if (!to) {
      ++counters_.other_channels;  // the bus's other traffic, and this socket's own datagrams
      continue;
    }
    dispatch_.deliver(*to, m.payload, m.payload_size, message_info{m.channel, realtime::wall_utime()});
    ++dispatched;
  }
  return dispatched;
}

int udp_bus::wait(std::chrono::microseconds timeout) {
  if (timeout.count() > 0) {
    pollfd pfd{socket_->fd(), POLLIN, 0};
    const auto us = timeout.count();
    const timespec ts{static_cast<time_t>(us / 1000000), static_cast<long>((us % 1000000) * 1000)};
    if (ppoll(&pfd, 1, &ts, nullptr) <= 0) return 0;
  }
  return poll();
}

int udp_bus::spin(std::chrono::microseconds timeout) {
  const std::int64_t until = realtime::monotonic_ns() + timeout.count() * 1000;
  int dispatched = 0;
  while ((dispatched = poll()) == 0 && realtime::monotonic_ns() < until) {
  }
  return dispatched;
}

}  // namespace relayrig::bus
