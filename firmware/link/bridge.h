/* The bridge between the LCM bus (UDP multicast) and a board on a serial line (docs/real-dsp.md,
 * "Serial line"): sensors and commands of one rig go from the bus to the line, the board's answers,
 * acknowledgements, test records and heartbeats from the line to the bus. It translates framing only
 * (channel name <-> port byte) and checks each message's fingerprint and size on the way, so that
 * nothing foreign spends the line's bandwidth; the board checks the rest. No heap; the caller owns
 * the socket and the serial port and hands over what they read. */
#ifndef RELAYRIG_FIRMWARE_LINK_BRIDGE_H
#define RELAYRIG_FIRMWARE_LINK_BRIDGE_H

#include "firmware/link/contract.h"
#include "firmware/link/lcm_udp.h"
#include "firmware/link/serial_frame.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct rrlink_bridge {
  rrlink_channels channels;
  rrlink_udp_tx bus;        /* to the bus */
  rrlink_serial_tx line;    /* to the board */
  rrlink_serial_rx from_line;
  rrlink_counters bus_counters;   /* bad datagrams from the bus */
  rrlink_counters line_counters;  /* bad frames from the board */
  uint32_t to_line[RRLINK_PORT_COUNT];  /* messages relayed to the board, by port */
  uint32_t to_bus[RRLINK_PORT_COUNT];   /* messages relayed to the bus, by port */
} rrlink_bridge;

/* Returns 0, or -1 if the rig id is invalid. */
int rrlink_bridge_init(rrlink_bridge* bridge, const char* rig_id, rrlink_write_fn write_bus, void* bus_device,
                       rrlink_write_fn write_line, void* line_device);
/* One datagram heard on the bus. */
void rrlink_bridge_from_bus(rrlink_bridge* bridge, const uint8_t* datagram, size_t size);
/* Bytes read from the serial line (any chunking). */
void rrlink_bridge_from_line(rrlink_bridge* bridge, const uint8_t* bytes, size_t size);

#ifdef __cplusplus
}
#endif

#endif
