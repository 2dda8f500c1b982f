#pragma once
// The test's own seat on the bus: a plain udpm socket (firmware/link/posix_io.hpp) to wait for a
// process's heartbeat and to send it datagrams no LCM library would send.
#include <poll.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <string>

#include "firmware/link/lcm_udp.h"
#include "firmware/link/posix_io.hpp"
#include "support/child_process.hpp"

namespace relayrig::testing {

// A bus of this test process's own: the default group on a port derived from the process id. These
// tests count every bad datagram a process hears, and datagrams carry no rig id before their
// channel name: other tests' deliberate junk on the shared port would be counted too.
inline std::string isolated_lcm_url() { return testing::test_lcm_url(); }

class bus_peer {
 public:
  explicit bus_peer(const std::string& url) : socket_(fwlink::parse_udpm_url(url)) {}

  // Waits (at most `timeout`) for a datagram on `channel`; true if one came.
  bool wait_for(const std::string& channel, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{socket_.fd(), POLLIN, 0};
      poll(&p, 1, 10);
      long n;
      while ((n = socket_.receive(buffer_.data(), buffer_.size())) >= 0) {
        rrlink_lcm_message m{};
        if (rrlink_lcm_parse(buffer_.data(), static_cast<std::size_t>(n), &m) == RRLINK_LCM_OK &&
            std::string(m.channel, m.channel_length) == channel)
          return true;
      }
    }
    return false;
  }
  bool send(const std::vector<std::uint8_t>& datagram) {
    return fwlink::udpm_socket::write(&socket_, datagram.data(), datagram.size()) == 0;
  }

 private:
  fwlink::udpm_socket socket_;
  std::array<std::uint8_t, 65536> buffer_{};
};

}  // namespace relayrig::testing
