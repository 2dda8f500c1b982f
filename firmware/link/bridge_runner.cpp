#include "firmware/link/bridge_runner.hpp"

#include <poll.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <memory>

#include "bus/contract.hpp"
#include "firmware/link/board_runner.hpp"
#include "firmware/link/bridge.h"
#include "firmware/link/fw_link.h"
#include "firmware/link/posix_io.hpp"
#include "realtime/clock.hpp"

namespace relayrig::fwlink {
namespace {

nlohmann::json by_port(const std::uint32_t (&counts)[RRLINK_PORT_COUNT]) {
  nlohmann::json j = nlohmann::json::object();
  for (int port = RRLINK_PORT_SENSORS; port < RRLINK_PORT_COUNT; ++port)
    if (counts[port] > 0) j[rrlink_port_name(port)] = counts[port];
  return j;
}

}  // namespace

nlohmann::json run_bridge(const bridge_options& opt, const std::atomic<bool>& stop) {
  using namespace std::chrono;
  if (!rrlink_valid_rig_id(opt.rig_id.c_str()))
    throw std::invalid_argument("--rig-id: " + bus::rig_id_expectation(opt.rig_id));
  if (opt.serial_device.empty()) throw std::invalid_argument("--serial: expected a serial device, got ''");
  udpm_address address = parse_udpm_url(opt.lcm_url);
  udpm_socket udp(address);
  // The plant's sensors and actuation travel on the bus's port + 1 (lcm_udp.h).
  address.port += RRLINK_REALTIME_PORT_OFFSET;
  udpm_socket udp_realtime(address);
  serial_port line(opt.serial_device, opt.baud);
  auto bridge = std::make_unique<rrlink_bridge>();
  rrlink_bridge_init(bridge.get(), opt.rig_id.c_str(), &udpm_socket::write, &udp, &serial_port::write, &line);
  rrlink_udp_tx_set_realtime(&bridge->bus, &udpm_socket::write, &udp_realtime);

  char host[64] = "";
  gethostname(host, sizeof host - 1);
  const auto pid = static_cast<std::int32_t>(getpid());
  std::array<std::uint8_t, 65536> buffer{};
  std::array<std::uint8_t, 512> heartbeat{};
  auto last_heartbeat = steady_clock::now() - seconds(2);
  auto last_frame = steady_clock::now();
  std::uint32_t last_frames = 0;
  bool line_lost = false;
  for (;;) {
    pollfd p[3] = {{udp.fd(), POLLIN, 0}, {line.fd(), POLLIN, 0}, {udp_realtime.fd(), POLLIN, 0}};
    poll(p, 3, 5);
    if (p[1].revents & (POLLHUP | POLLERR)) line_lost = true;
    long n;
    for (udpm_socket* socket : {&udp, &udp_realtime})
      while ((n = socket->receive(buffer.data(), buffer.size())) >= 0)
        rrlink_bridge_from_bus(bridge.get(), buffer.data(), static_cast<std::size_t>(n));
    while ((n = line.read(buffer.data(), buffer.size())) > 0)
      rrlink_bridge_from_line(bridge.get(), buffer.data(), static_cast<std::size_t>(n));
    if (n < 0) line_lost = true;
    const auto now = steady_clock::now();
    if (bridge->from_line.frames != last_frames) last_frame = now, last_frames = bridge->from_line.frames;
    if (now - last_heartbeat >= seconds(1)) {
      last_heartbeat = now;
      const int size = rrlink_encode_heartbeat(heartbeat.data(), heartbeat.size(), opt.rig_id.c_str(),
                                               realtime::wall_utime(), "bridge", pid, host,
                                               ("serial " + opt.serial_device).c_str(), "");
      if (size > 0) rrlink_udp_transmit(&bridge->bus, RRLINK_PORT_HEARTBEAT, heartbeat.data(), static_cast<std::size_t>(size));
    }
    if (stop.load(std::memory_order_relaxed) || line_lost) break;
    if (opt.idle_exit_s > 0 && last_frames > 0 && duration<double>(now - last_frame).count() > opt.idle_exit_s) break;
  }
  nlohmann::json line_counters = to_json(bridge->line_counters);
  line_counters["frames"] = bridge->from_line.frames;
  return {{"to_line", by_port(bridge->to_line)},
          {"to_bus", by_port(bridge->to_bus)},
          {"line_lost", line_lost},
          {"bus", to_json(bridge->bus_counters)},
          {"line", line_counters}};
}

}  // namespace relayrig::fwlink
