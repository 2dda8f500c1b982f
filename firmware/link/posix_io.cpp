#include "firmware/link/posix_io.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <stdexcept>

namespace relayrig::fwlink {
namespace {

[[noreturn]] void bad_url(const std::string& url, const std::string& what) {
  throw std::invalid_argument("--lcm-url: expected udpm://<multicast group>:<port>?ttl=<0-255> (" + what +
                              "), got '" + url + "'");
}

bool parse_int(std::string_view text, int& out) {
  const auto* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, out);
  return !text.empty() && r.ec == std::errc{} && r.ptr == end;
}

[[noreturn]] void system_error(const std::string& what) {
  throw std::runtime_error(what + ": " + std::strerror(errno));
}

}  // namespace

udpm_address parse_udpm_url(const std::string& url) {
  constexpr std::string_view scheme = "udpm://";
  if (url.rfind(scheme, 0) != 0) bad_url(url, "the provider must be udpm");
  udpm_address a;
  std::string_view rest = std::string_view(url).substr(scheme.size());
  std::string_view query;
  if (const auto q = rest.find('?'); q != std::string_view::npos) {
    query = rest.substr(q + 1);
    rest = rest.substr(0, q);
  }
  if (!rest.empty()) {
    std::string_view host = rest;
    if (const auto c = rest.find(':'); c != std::string_view::npos) {
      host = rest.substr(0, c);
      if (!parse_int(rest.substr(c + 1), a.port) || a.port < 1 || a.port > 65535) bad_url(url, "port 1-65535");
    }
    a.group = std::string(host);
    in_addr addr{};
    if (inet_pton(AF_INET, a.group.c_str(), &addr) != 1 || (ntohl(addr.s_addr) >> 28) != 0xE)
      bad_url(url, "group: an IPv4 multicast address 224.0.0.0-239.255.255.255");
  }
  while (!query.empty()) {
    const auto amp = query.find('&');
    const std::string_view option = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view{} : query.substr(amp + 1);
    const auto eq = option.find('=');
    const std::string_view key = option.substr(0, eq);
    const std::string_view value = eq == std::string_view::npos ? std::string_view{} : option.substr(eq + 1);
    if (key == "ttl") {
      if (!parse_int(value, a.ttl) || a.ttl < 0 || a.ttl > 255) bad_url(url, "ttl 0-255");
    } else if (key == "recv_buf_size") {
      int ignored = 0;  // liblcm's option; the kernel's default is enough for the real-time channels
      if (!parse_int(value, ignored) || ignored <= 0) bad_url(url, "recv_buf_size > 0");
    } else {
      bad_url(url, "options ttl and recv_buf_size only");
    }
  }
  return a;
}

udpm_socket::udpm_socket(const udpm_address& address) {
  fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) system_error("socket");
  const int on = 1;
  // Every process of the rig on this host binds the same port (as liblcm does).
  if (setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on) != 0) system_error("setsockopt SO_REUSEADDR");
  sockaddr_in bind_addr{};
  bind_addr.sin_family = AF_INET;
  bind_addr.sin_addr.s_addr = htonl(INADDR_ANY);
  bind_addr.sin_port = htons(static_cast<std::uint16_t>(address.port));
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&bind_addr), sizeof bind_addr) != 0)
    system_error("bind to port " + std::to_string(address.port));
  sockaddr_in group{};
  group.sin_family = AF_INET;
  group.sin_port = htons(static_cast<std::uint16_t>(address.port));
  inet_pton(AF_INET, address.group.c_str(), &group.sin_addr);
  ip_mreq mreq{};
  mreq.imr_multiaddr = group.sin_addr;
  mreq.imr_interface.s_addr = htonl(INADDR_ANY);
  if (setsockopt(fd_, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) != 0)
    system_error("join multicast group " + address.group + " (is there a multicast route? docs/lcm-contract.md)");
  const unsigned char ttl = static_cast<unsigned char>(address.ttl), loop = 1;
  if (setsockopt(fd_, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl) != 0) system_error("setsockopt IP_MULTICAST_TTL");
  if (setsockopt(fd_, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof loop) != 0)
    system_error("setsockopt IP_MULTICAST_LOOP");
  static_assert(sizeof group <= sizeof group_address_);
  std::memcpy(group_address_, &group, sizeof group);
}

udpm_socket::~udpm_socket() {
  if (fd_ >= 0) close(fd_);
}

long udpm_socket::receive(std::uint8_t* buffer, std::size_t capacity) {
  const ssize_t n = recv(fd_, buffer, capacity, 0);
  return n < 0 ? -1 : static_cast<long>(n);
}

int udpm_socket::write(void* device, const std::uint8_t* data, std::size_t size) {
  auto* self = static_cast<udpm_socket*>(device);
  const ssize_t n = sendto(self->fd_, data, size, 0, reinterpret_cast<const sockaddr*>(self->group_address_),
                           sizeof(sockaddr_in));
  return n == static_cast<ssize_t>(size) ? 0 : -1;
}

namespace {

struct baud_entry {
  int rate;
  speed_t code;
};
constexpr baud_entry kBaudRates[] = {{9600, B9600},       {19200, B19200},     {38400, B38400},
                                     {57600, B57600},     {115200, B115200},   {230400, B230400},
                                     {460800, B460800},   {921600, B921600},   {1000000, B1000000},
                                     {1500000, B1500000}, {2000000, B2000000}, {3000000, B3000000},
                                     {4000000, B4000000}};

}  // namespace

const char* supported_baud_rates() {
  return "9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1000000, 1500000, 2000000, 3000000 or "
         "4000000 (a USB CDC port ignores the rate)";
}

serial_port::serial_port(const std::string& device, int baud) {
  speed_t code = 0;
  for (const auto& e : kBaudRates)
    if (e.rate == baud) code = e.code;
  if (code == 0)
    throw std::invalid_argument("--baud: expected " + std::string(supported_baud_rates()) + ", got " +
                                std::to_string(baud));
  fd_ = open(device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) system_error("--serial: cannot open '" + device + "'");
  termios t{};
  if (tcgetattr(fd_, &t) != 0) {
    const int e = errno;
    close(fd_);
    errno = e;
    system_error("--serial: '" + device + "' is not a serial line");
  }
  cfmakeraw(&t);  // no echo, no line editing, no translation of CR/LF or of 0x11/0x13: bytes as they are
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CRTSCTS | CSTOPB | PARENB);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  cfsetispeed(&t, code);
  cfsetospeed(&t, code);
  if (tcsetattr(fd_, TCSANOW, &t) != 0) system_error("--serial: cannot configure '" + device + "'");
}

serial_port::~serial_port() {
  if (fd_ >= 0) close(fd_);
}

long serial_port::read(std::uint8_t* buffer, std::size_t capacity) {
  const ssize_t n = ::read(fd_, buffer, capacity);
  if (n > 0) return static_cast<long>(n);
  if (n < 0 && (errno == EAGAIN || errno == EINTR)) return 0;
  // 0 from a terminal in non-blocking raw mode means no data; EIO means the other end hung up.
  return n == 0 ? 0 : -1;
}

int serial_port::write(void* device, const std::uint8_t* data, std::size_t size) {
  auto* self = static_cast<serial_port*>(device);
  std::size_t done = 0;
  int waits = 0;
  while (done < size) {
    const ssize_t n = ::write(self->fd_, data + done, size - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EINTR) return -1;
    pollfd p{self->fd_, POLLOUT, 0};
    if (++waits > 20 || poll(&p, 1, 10) < 0) return -1;  // at most 20 x 10 ms for room in the line's buffer
  }
  return 0;
}

}  // namespace relayrig::fwlink
