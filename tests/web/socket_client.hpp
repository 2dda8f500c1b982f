// A deliberately plain HTTP/1.1 and WebSocket client on POSIX sockets, for the
// tests of relayrig_web: it is independent of the Beast code under test, lets a
// test send malformed or oversized input byte by byte, and can stop reading to
// play a slow client. Loopback only; every wait is bounded by a timeout.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

namespace relayrig::web::test {

using namespace std::chrono_literals;

class tcp_client {
 public:
  // rcvbuf_bytes > 0 shrinks the receive buffer before connecting (a slow client).
  explicit tcp_client(unsigned short port, int rcvbuf_bytes = 0) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd_ < 0) throw std::runtime_error("socket() failed");
    if (rcvbuf_bytes > 0) ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf_bytes, sizeof rcvbuf_bytes);
    const int one = 1;
    ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(port);
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      ::close(fd_);
      throw std::runtime_error("connect to 127.0.0.1:" + std::to_string(port) + " failed");
    }
  }
  ~tcp_client() {
    if (fd_ >= 0) ::close(fd_);
  }
  tcp_client(const tcp_client&) = delete;
  tcp_client& operator=(const tcp_client&) = delete;

  void send_all(const std::string& bytes) {
    std::size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) throw std::runtime_error("send failed");
      sent += static_cast<std::size_t>(n);
    }
  }

  // Reads what is available within `timeout`; "" on timeout; nullopt on EOF/error.
  std::optional<std::string> read_some(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(timeout.count()));
    if (ready <= 0) return std::string{};
    char chunk[16384];
    const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n <= 0) return std::nullopt;
    return std::string(chunk, static_cast<std::size_t>(n));
  }

  // Appends to the internal buffer until `done(buffer)` (false on timeout/EOF).
  template <class Done>
  bool fill_until_done(Done done, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!done(buffer_)) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left <= 0ms) return false;
      auto got = read_some(left);
      if (!got) return false;
      buffer_ += *got;
    }
    return true;
  }
  bool fill(std::size_t count, std::chrono::milliseconds timeout) {
    return fill_until_done([count](const std::string& b) { return b.size() >= count; }, timeout);
  }
  bool fill_until(const std::string& marker, std::chrono::milliseconds timeout) {
    return fill_until_done([&marker](const std::string& b) { return b.find(marker) != std::string::npos; }, timeout);
  }
  // True when the peer closes the connection within `timeout`.
  bool closed_within(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      auto got = read_some(50ms);
      if (!got) return true;
      buffer_ += *got;
    }
    return false;
  }
  std::string take(std::size_t count) {
    std::string out = buffer_.substr(0, count);
    buffer_.erase(0, count);
    return out;
  }
  std::string& buffer() { return buffer_; }
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
  std::string buffer_;
};

struct http_response {
  int status = 0;
  std::map<std::string, std::string> headers;  // names lower-cased
  std::string body;
};

inline std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  return s;
}

// Reads one response (Content-Length framed) from `client`.
inline http_response read_response(tcp_client& client, std::chrono::milliseconds timeout = 5000ms) {
  if (!client.fill_until("\r\n\r\n", timeout)) throw std::runtime_error("no complete response header");
  const std::size_t end = client.buffer().find("\r\n\r\n");
  const std::string head = client.take(end + 4);
  http_response out;
  out.status = std::stoi(head.substr(9, 3));
  std::size_t line = head.find("\r\n") + 2;
  while (line < end) {
    const std::size_t next = head.find("\r\n", line);
    const std::string header = head.substr(line, next - line);
    const std::size_t colon = header.find(':');
    if (colon != std::string::npos) {
      std::string value = header.substr(colon + 1);
      while (!value.empty() && value.front() == ' ') value.erase(0, 1);
      out.headers[lower(header.substr(0, colon))] = value;
    }
    line = next + 2;
  }
  const std::size_t length = out.headers.count("content-length") ? std::stoul(out.headers["content-length"]) : 0;
  if (!client.fill(length, timeout)) throw std::runtime_error("incomplete response body");
  out.body = client.take(length);
  return out;
}

// One request on a fresh connection.
inline http_response http_exchange(unsigned short port, const std::string& method, const std::string& target,
                                   const std::string& body = "", const std::string& extra_headers = "") {
  tcp_client client(port);
  std::string request = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
                        "\r\nConnection: close\r\n" + extra_headers;
  if (!body.empty() || method == "POST") request += "Content-Length: " + std::to_string(body.size()) + "\r\n";
  request += "\r\n" + body;
  client.send_all(request);
  return read_response(client);
}

// --- WebSocket (RFC 6455), client side: frames are masked. ------------------
enum class ws_opcode : std::uint8_t { text = 0x1, binary = 0x2, close = 0x8, ping = 0x9, pong = 0xA };

struct ws_frame {
  ws_opcode opcode{};
  std::string payload;
  int close_code() const {
    return payload.size() >= 2 ? (static_cast<unsigned char>(payload[0]) << 8) | static_cast<unsigned char>(payload[1]) : 0;
  }
};

class ws_client {
 public:
  explicit ws_client(unsigned short port, int rcvbuf_bytes = 0, const std::string& extra_headers = "")
      : tcp_(port, rcvbuf_bytes) {
    tcp_.send_all("GET /ws HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
                  "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                  "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" +
                  extra_headers + "\r\n");
    if (!tcp_.fill_until("\r\n\r\n", 5000ms)) throw std::runtime_error("no WebSocket handshake reply");
    const std::size_t end = tcp_.buffer().find("\r\n\r\n");
    handshake_ = tcp_.take(end + 4);
  }
  // "HTTP/1.1 101 Switching Protocols..." or the refusal.
  const std::string& handshake() const { return handshake_; }
  bool upgraded() const { return handshake_.rfind("HTTP/1.1 101", 0) == 0; }

  void send(const std::string& payload, ws_opcode opcode = ws_opcode::text) {
    std::string frame;
    frame += static_cast<char>(0x80 | static_cast<std::uint8_t>(opcode));
    const std::size_t n = payload.size();
    if (n < 126) {
      frame += static_cast<char>(0x80 | n);
    } else if (n < 65536) {
      frame += static_cast<char>(0x80 | 126);
      frame += static_cast<char>((n >> 8) & 0xff);
      frame += static_cast<char>(n & 0xff);
    } else {
      frame += static_cast<char>(0x80 | 127);
      for (int shift = 56; shift >= 0; shift -= 8) frame += static_cast<char>((n >> shift) & 0xff);
    }
    const unsigned char mask[4] = {0x12, 0x34, 0x56, 0x78};
    frame.append(reinterpret_cast<const char*>(mask), 4);
    for (std::size_t i = 0; i < n; ++i) frame += static_cast<char>(payload[i] ^ mask[i % 4]);
    tcp_.send_all(frame);
  }

  // The next message from the server (continuation frames joined; pings answered
  // here), or nullopt on timeout/EOF.
  std::optional<ws_frame> receive(std::chrono::milliseconds timeout = 5000ms) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::optional<ws_frame> partial;
    for (int frames = 0; frames < 100000; ++frames) {
      auto left = [&] {
        return std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      };
      if (!tcp_.fill(2, left())) return std::nullopt;
      const auto b0 = static_cast<unsigned char>(tcp_.buffer()[0]);
      const auto b1 = static_cast<unsigned char>(tcp_.buffer()[1]);
      std::size_t header = 2;
      std::uint64_t length = b1 & 0x7f;
      if (length == 126) {
        if (!tcp_.fill(4, left())) return std::nullopt;
        length = (static_cast<unsigned char>(tcp_.buffer()[2]) << 8) | static_cast<unsigned char>(tcp_.buffer()[3]);
        header = 4;
      } else if (length == 127) {
        if (!tcp_.fill(10, left())) return std::nullopt;
        length = 0;
        for (int i = 2; i < 10; ++i) length = (length << 8) | static_cast<unsigned char>(tcp_.buffer()[i]);
        header = 10;
      }
      if (!tcp_.fill(header + length, left())) return std::nullopt;
      tcp_.take(header);
      ws_frame frame{static_cast<ws_opcode>(b0 & 0x0f), tcp_.take(length)};
      const bool fin = (b0 & 0x80) != 0;
      if (frame.opcode == ws_opcode::ping) {
        send(frame.payload, ws_opcode::pong);
        continue;
      }
      if (static_cast<std::uint8_t>(frame.opcode) == 0) {  // continuation
        if (!partial) return std::nullopt;
        partial->payload += frame.payload;
        if (fin) return partial;
        continue;
      }
      if (!fin) {
        partial = std::move(frame);
        continue;
      }
      return frame;
    }
    return std::nullopt;
  }

  // The next text frame, skipping nothing else: a non-text frame is returned as nullopt.
  std::optional<std::string> receive_text(std::chrono::milliseconds timeout = 5000ms) {
    auto frame = receive(timeout);
    if (!frame || frame->opcode != ws_opcode::text) return std::nullopt;
    return frame->payload;
  }

  tcp_client& tcp() { return tcp_; }

 private:
  tcp_client tcp_;
  std::string handshake_;
};

// Polls `condition` every 5 ms for at most `timeout`.
template <class Condition>
bool eventually(Condition condition, std::chrono::milliseconds timeout = 5000ms) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return condition();
}

}  // namespace relayrig::web::test
