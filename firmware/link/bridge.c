#include "firmware/link/bridge.h"

#include <string.h>

int rrlink_bridge_init(rrlink_bridge* bridge, const char* rig_id, rrlink_write_fn write_bus, void* bus_device,
                       rrlink_write_fn write_line, void* line_device) {
  memset(bridge, 0, sizeof *bridge);
  if (rrlink_channels_init(&bridge->channels, rig_id) != 0) return -1;
  rrlink_udp_tx_init(&bridge->bus, &bridge->channels, write_bus, bus_device);
  rrlink_serial_tx_init(&bridge->line, write_line, line_device);
  rrlink_serial_rx_init(&bridge->from_line);
  return 0;
}

void rrlink_bridge_from_bus(rrlink_bridge* bridge, const uint8_t* datagram, size_t size) {
  const uint8_t* payload = NULL;
  size_t payload_size = 0;
  const rrlink_port port =
      rrlink_lcm_accept(&bridge->channels, &bridge->bus_counters, datagram, size, &payload, &payload_size);
  if (port == RRLINK_PORT_NONE) return;
  if (!rrlink_port_to_board(port)) {
    ++bridge->bus_counters.other_channels; /* the board's own messages, echoed by multicast loopback */
    return;
  }
  if (!rrlink_check_fingerprint(&bridge->bus_counters, port, payload, payload_size)) return;
  if (rrlink_serial_transmit(&bridge->line, port, payload, payload_size) != 0) {
    ++bridge->line_counters.transmit_failures;
    return;
  }
  ++bridge->to_line[port];
}

static void deliver_to_bus(void* context, rrlink_port port, const uint8_t* payload, size_t size) {
  rrlink_bridge* bridge = (rrlink_bridge*)context;
  if (rrlink_port_to_board(port)) {
    ++bridge->line_counters.unknown_ports; /* a board never sends sensors or commands */
    return;
  }
  if (!rrlink_check_fingerprint(&bridge->line_counters, port, payload, size)) return;
  if (rrlink_udp_transmit(&bridge->bus, port, payload, size) != 0) {
    ++bridge->bus_counters.transmit_failures;
    return;
  }
  ++bridge->to_bus[port];
}

void rrlink_bridge_from_line(rrlink_bridge* bridge, const uint8_t* bytes, size_t size) {
  rrlink_serial_feed(&bridge->from_line, &bridge->line_counters, bytes, size, deliver_to_bus, bridge);
}
