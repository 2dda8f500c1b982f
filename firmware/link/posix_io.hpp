#pragma once
// This host's devices for the link (firmware/link/*.h): LCM's UDP multicast group as a plain socket,
// and a serial line (a UART, a USB CDC port, a pseudo-terminal). Not real-time: they make system
// calls; a board's firmware supplies its own (an Ethernet MAC's buffers, a UART's DMA).
#include <cstddef>
#include <cstdint>
#include <string>

namespace relayrig::fwlink {

// udpm://<group>:<port>?ttl=<n>, as liblcm's udpm provider reads it (docs/lcm-contract.md, "Bus").
struct udpm_address {
  std::string group = "239.255.76.67";
  int port = 7667;
  int ttl = 0;
};

// Throws std::invalid_argument "--lcm-url: expected ..., got '<url>'" naming what is wrong.
udpm_address parse_udpm_url(const std::string& url);

// One socket that joins the group (multicast loopback on, so that processes on this host hear each
// other), receives every datagram sent to the group's port and sends to the group with the URL's ttl.
class udpm_socket {
 public:
  explicit udpm_socket(const udpm_address& address);  // throws std::runtime_error naming the call that failed
  ~udpm_socket();
  udpm_socket(const udpm_socket&) = delete;
  udpm_socket& operator=(const udpm_socket&) = delete;

  int fd() const { return fd_; }
  // One datagram, without waiting; returns its size, or -1 if none is queued.
  long receive(std::uint8_t* buffer, std::size_t capacity);
  // rrlink_write_fn: `device` is a udpm_socket.
  static int write(void* device, const std::uint8_t* data, std::size_t size);

 private:
  int fd_ = -1;
  unsigned char group_address_[16]{};  // sockaddr_in of the group
};

// A serial line in raw mode (8 data bits, no parity, one stop bit, no flow control).
class serial_port {
 public:
  // Throws std::invalid_argument "--baud: ..." for a rate termios does not know, std::runtime_error
  // naming the device if it cannot be opened.
  serial_port(const std::string& device, int baud);
  ~serial_port();
  serial_port(const serial_port&) = delete;
  serial_port& operator=(const serial_port&) = delete;

  int fd() const { return fd_; }
  // What is there, without waiting; returns the count (0 if nothing), -1 if the line is gone.
  long read(std::uint8_t* buffer, std::size_t capacity);
  // rrlink_write_fn: `device` is a serial_port. Writes everything, waiting at most 200 ms for room.
  static int write(void* device, const std::uint8_t* data, std::size_t size);

 private:
  int fd_ = -1;
};

// Baud rates serial_port accepts.
const char* supported_baud_rates();

}  // namespace relayrig::fwlink
