#include "firmware/link/board_runner.hpp"

#include <poll.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <memory>
#include <optional>

#include "bus/contract.hpp"
#include "firmware/firmware_id.hpp"
#include "firmware/link/emulated_board.hpp"
#include "firmware/link/lcm_udp.h"
#include "firmware/link/posix_io.hpp"
#include "firmware/link/serial_frame.h"
#include "realtime/clock.hpp"

namespace relayrig::fwlink {

nlohmann::json to_json(const rrlink_counters& c) {
  return {{"truncated_header", c.truncated_header},
          {"bad_magic", c.bad_magic},
          {"fragments_refused", c.fragments_refused},
          {"channel_too_long", c.channel_too_long},
          {"channel_unterminated", c.channel_unterminated},
          {"cobs_errors", c.cobs_errors},
          {"crc_errors", c.crc_errors},
          {"short_frames", c.short_frames},
          {"oversized_frames", c.oversized_frames},
          {"unknown_ports", c.unknown_ports},
          {"foreign_fingerprint", c.foreign_fingerprint},
          {"malformed", c.malformed},
          {"transmit_failures", c.transmit_failures},
          {"other_channels", c.other_channels},
          {"errors", rrlink_counters_errors(&c)}};
}

nlohmann::json run_board(const board_options& opt, const std::atomic<bool>& stop) {
  using namespace std::chrono;
  rrlink_channels channels{};
  if (rrlink_channels_init(&channels, opt.rig_id.c_str()) != 0)
    throw std::invalid_argument("--rig-id: " + bus::rig_id_expectation(opt.rig_id));

  // The board's two possible transports; exactly one is opened.
  std::optional<udpm_socket> udp, udp_realtime;  // the bus's port, and its port + 1 for the real-time channels
  std::optional<serial_port> serial;
  auto udp_tx = std::make_unique<rrlink_udp_tx>();
  auto serial_tx = std::make_unique<rrlink_serial_tx>();
  auto serial_rx = std::make_unique<rrlink_serial_rx>();
  rrlink_transmit_fn transmit = nullptr;
  void* transport = nullptr;
  if (opt.serial_device.empty()) {
    udpm_address address = parse_udpm_url(opt.lcm_url);
    udp.emplace(address);
    rrlink_udp_tx_init(udp_tx.get(), &channels, &udpm_socket::write, &*udp);
    // The plant's sensors and actuation travel on the bus's port + 1 (lcm_udp.h).
    address.port += RRLINK_REALTIME_PORT_OFFSET;
    udp_realtime.emplace(address);
    rrlink_udp_tx_set_realtime(udp_tx.get(), &udpm_socket::write, &*udp_realtime);
    transmit = &rrlink_udp_transmit;
    transport = udp_tx.get();
  } else {
    serial.emplace(opt.serial_device, opt.baud);
    rrlink_serial_tx_init(serial_tx.get(), &serial_port::write, &*serial);
    rrlink_serial_rx_init(serial_rx.get());
    transmit = &rrlink_serial_transmit;
    transport = serial_tx.get();
  }
  auto board = std::make_unique<emulated_board>(opt.firmware, opt.rig_id, transmit, transport, opt.realtime_plant);
  rrlink_fw& link = board->link();

  char host[64] = "";
  gethostname(host, sizeof host - 1);
  const auto pid = static_cast<std::int32_t>(getpid());
  // The emulated firmware's own id (heartbeat_t.firmware_id, contract 4); a real board passes its build's.
  const std::string firmware_id = firmware::default_firmware_id();
  std::array<std::uint8_t, 65536> buffer{};  // the largest UDP datagram
  const int fd = udp ? udp->fd() : serial->fd();
  auto last_heartbeat = steady_clock::now() - seconds(2);
  auto last_sensor = steady_clock::now();
  std::int64_t last_steps = 0;
  bool line_lost = false;
  for (;;) {
    // The one wait of the loop, bounded, as rig ctrl's.
    pollfd p[2] = {{fd, POLLIN, 0}, {udp_realtime ? udp_realtime->fd() : -1, POLLIN, 0}};
    poll(p, udp_realtime ? 2 : 1, 5);
    // A serial line whose other end is gone (a pseudo-terminal's master closed) reports a hang-up.
    if (serial && (p[0].revents & (POLLHUP | POLLERR))) line_lost = true;
    if (udp) {
      long n;
      for (udpm_socket* socket : {&*udp, udp_realtime ? &*udp_realtime : nullptr})
        while (socket && (n = socket->receive(buffer.data(), buffer.size())) >= 0)
          rrlink_fw_receive_datagram(&link, &channels, buffer.data(), static_cast<std::size_t>(n));
    } else {
      long n;
      while ((n = serial->read(buffer.data(), buffer.size())) > 0)
        rrlink_serial_feed(serial_rx.get(), &link.counters, buffer.data(), static_cast<std::size_t>(n),
                           &rrlink_fw_deliver, &link);
      if (n < 0) line_lost = true;
    }
    const auto now = steady_clock::now();
    const std::int64_t steps = board->steps();
    if (steps != last_steps) last_sensor = now, last_steps = steps;
    if (now - last_heartbeat >= seconds(1)) {
      last_heartbeat = now;
      rrlink_fw_send_heartbeat(&link, realtime::wall_utime(), "ctrl", pid, host,
                               steps == 0 ? "waiting for sensors" : "stepping", firmware_id.c_str());
    }
    if (stop.load(std::memory_order_relaxed) || line_lost) break;
    if (opt.max_steps > 0 && steps >= opt.max_steps) break;
    if (opt.idle_exit_s > 0 && steps > 0 && duration<double>(now - last_sensor).count() > opt.idle_exit_s) break;
  }

  const auto& ph = link.phase.stats;
  const auto& sc = link.scalar.stats;
  nlohmann::json counters = to_json(link.counters);
  if (serial) counters["frames"] = serial_rx->frames;
  return {{"transport", udp ? "udp" : "serial"},
          {"steps", board->steps()},
          {"resent", ph.resent + sc.resent},
          {"ahead", ph.ahead + sc.ahead},
          {"stale", ph.stale + sc.stale},
          {"sessions", ph.sessions + sc.sessions},
          {"commands", link.commands},
          {"refused", board->refused()},
          {"acks", link.acks},
          {"record_blocks", link.record_blocks},
          {"line_lost", line_lost},
          {"link", counters}};
}

}  // namespace relayrig::fwlink
