/* LCM's UDP multicast datagram, small-message form (what liblcm's udpm provider sends for any
 * message that fits one datagram), framed and parsed without liblcm:
 *
 *   offset 0  uint32 magic     0x4c433032 "LC02", big-endian
 *          4  uint32 sequence  the sender's message counter, big-endian (receivers ignore it)
 *          8  channel name     1-63 ASCII characters and a NUL
 *          .  payload          the encoded message: 8-byte fingerprint, then the fields
 *
 * Large messages travel as fragments ("LC03", a 20-byte header); the real-time channels never need
 * them, so the parser refuses and counts them. Real-time safe: no allocation, no state. */
#ifndef RELAYRIG_FIRMWARE_LINK_LCM_UDP_H
#define RELAYRIG_FIRMWARE_LINK_LCM_UDP_H

#include "firmware/link/contract.h"

#ifdef __cplusplus
extern "C" {
#endif

#define RRLINK_LCM_MAGIC_SHORT 0x4c433032u
#define RRLINK_LCM_MAGIC_LONG 0x4c433033u
#define RRLINK_LCM_HEADER_SIZE 8
/* The largest datagram the link sends: header, longest channel and its NUL, largest payload. */
#define RRLINK_LCM_MAX_DATAGRAM (RRLINK_LCM_HEADER_SIZE + RRLINK_MAX_CHANNEL + 1 + RRLINK_MAX_PAYLOAD)

typedef enum rrlink_lcm_status {
  RRLINK_LCM_OK = 0,
  RRLINK_LCM_TRUNCATED_HEADER,      /* fewer than 8 bytes */
  RRLINK_LCM_BAD_MAGIC,             /* not an LCM datagram */
  RRLINK_LCM_FRAGMENT,              /* a fragment of a large message: refused */
  RRLINK_LCM_CHANNEL_TOO_LONG,      /* no NUL within 64 bytes of the channel's start */
  RRLINK_LCM_CHANNEL_UNTERMINATED   /* the datagram ends inside the channel name */
} rrlink_lcm_status;

typedef struct rrlink_lcm_message {
  uint32_t sequence;
  const char* channel;      /* points into the datagram; NUL-terminated there */
  size_t channel_length;
  const uint8_t* payload;   /* points into the datagram */
  size_t payload_size;
} rrlink_lcm_message;

/* Parses one datagram; on RRLINK_LCM_OK, `out` points into `datagram`. */
rrlink_lcm_status rrlink_lcm_parse(const uint8_t* datagram, size_t size, rrlink_lcm_message* out);

/* Parses, counts what is wrong in `counters`, and maps the channel to a port of this rig.
 * Returns RRLINK_PORT_NONE for a bad datagram (counted) and for other channels (counted as
 * other_channels); otherwise `payload`/`payload_size` point into the datagram. */
rrlink_port rrlink_lcm_accept(const rrlink_channels* channels, rrlink_counters* counters, const uint8_t* datagram,
                              size_t size, const uint8_t** payload, size_t* payload_size);

/* Writes a small-message datagram into `out`; returns its length, or 0 if the channel is empty or
 * longer than 63 characters, or the datagram does not fit `capacity`. */
size_t rrlink_lcm_frame(uint8_t* out, size_t capacity, uint32_t sequence, const char* channel, size_t channel_length,
                        const uint8_t* payload, size_t payload_size);

/* A UDP transport for rrlink_transmit_fn: frames each message with this rig's channel name and a
 * rolling sequence number, and hands the datagram to `write` (a socket's sendto to the group). */
/* The real-time channels (SENSORS, ACTUATION, SENSORS1, ACTUATION1) travel on the bus's group at the
 * bus's port + RRLINK_REALTIME_PORT_OFFSET, in lockstep and in realtime (docs/lcm-contract.md, "Bus");
 * every other channel on the bus's port. */
#define RRLINK_REALTIME_PORT_OFFSET 1
/* Nonzero for the ports of the real-time channels. */
int rrlink_port_is_realtime(rrlink_port port);

typedef struct rrlink_udp_tx {
  const rrlink_channels* channels;
  rrlink_write_fn write;
  void* device;
  /* The real-time channels' socket, or NULL: they go to `device` too. */
  rrlink_write_fn realtime_write;
  void* realtime_device;
  uint32_t sequence;
  uint8_t datagram[RRLINK_LCM_MAX_DATAGRAM];
} rrlink_udp_tx;

void rrlink_udp_tx_init(rrlink_udp_tx* tx, const rrlink_channels* channels, rrlink_write_fn write, void* device);
/* Sends the real-time channels through `write(device, ...)` from now on. */
void rrlink_udp_tx_set_realtime(rrlink_udp_tx* tx, rrlink_write_fn write, void* device);
/* rrlink_transmit_fn: `transport` is an rrlink_udp_tx. Real-time safe. */
int rrlink_udp_transmit(void* transport, rrlink_port port, const uint8_t* payload, size_t size);

#ifdef __cplusplus
}
#endif

#endif
