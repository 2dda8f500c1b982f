/* The serial line between a board without Ethernet and `rig bridge` (docs/real-dsp.md, "Serial line"):
 *
 *   frame on the wire = 0x00 COBS( port | payload | crc_hi crc_lo ) 0x00
 *
 * port is one byte (rrlink_port), payload the encoded LCM message (fingerprint first), and the CRC is
 * CRC-16/GENIBUS over port and payload, big-endian: the CCITT polynomial 0x1021, initial value 0xFFFF,
 * not reflected, final XOR 0xFFFF (check value 0xD64E for "123456789"). The final XOR matters: without
 * it (CRC-16/CCITT-FALSE) a frame followed by one zero byte checks too, since CRC(M | crc_hi) is
 * crc_lo * 2^8, so a delimiter turned into 0x01 by the line would pass; with it, that error is always
 * caught, as is every error burst up to 16 bits. COBS (Cheshire and Baker,
 * "Consistent Overhead Byte Stuffing", 1999) removes every zero byte from the frame, so that a single
 * 0x00 delimits frames and a receiver that starts mid-stream or meets noise resynchronises at the
 * next delimiter; the sender puts one before each frame too, so that noise ends there rather than
 * taking the frame with it (the receiver ignores empty frames). Overhead: 1 byte per 254, plus 2. Real-time safe: no allocation. */
#ifndef RELAYRIG_FIRMWARE_LINK_SERIAL_FRAME_H
#define RELAYRIG_FIRMWARE_LINK_SERIAL_FRAME_H

#include "firmware/link/contract.h"

#ifdef __cplusplus
extern "C" {
#endif

/* port + payload + CRC, before stuffing */
#define RRLINK_SERIAL_MAX_FRAME (1 + RRLINK_MAX_PAYLOAD + 2)
/* COBS adds one byte per 254 (and one at the start) */
#define RRLINK_COBS_MAX_ENCODED(n) ((n) + (n) / 254 + 1)
/* on the wire, with both delimiters */
#define RRLINK_SERIAL_MAX_WIRE (RRLINK_COBS_MAX_ENCODED(RRLINK_SERIAL_MAX_FRAME) + 2)

/* CRC-16/GENIBUS of `data` (see above). */
uint16_t rrlink_crc16_genibus(const uint8_t* data, size_t size);

/* COBS-encodes `size` bytes into `out` (no delimiter); returns the encoded length, or 0 if it does
 * not fit `capacity`. */
size_t rrlink_cobs_encode(const uint8_t* in, size_t size, uint8_t* out, size_t capacity);
/* COBS-decodes `size` bytes (without the delimiter) into `out`, which may be `in` itself (decoding
 * in place is safe: the output never overtakes the input). Returns the decoded length, or -1 if the
 * input holds a zero or a code that points past its end. */
long rrlink_cobs_decode(const uint8_t* in, size_t size, uint8_t* out, size_t capacity);

/* A serial transport for rrlink_transmit_fn: frames each message and hands the bytes to `write`
 * (a UART's transmit buffer). */
typedef struct rrlink_serial_tx {
  rrlink_write_fn write;
  void* device;
  uint8_t frame[RRLINK_SERIAL_MAX_FRAME];
  uint8_t wire[RRLINK_SERIAL_MAX_WIRE];
} rrlink_serial_tx;

void rrlink_serial_tx_init(rrlink_serial_tx* tx, rrlink_write_fn write, void* device);
/* Builds the wire bytes of one frame into `tx->wire`; returns their count, or 0 if it does not fit. */
size_t rrlink_serial_frame(rrlink_serial_tx* tx, rrlink_port port, const uint8_t* payload, size_t size);
/* rrlink_transmit_fn: `transport` is an rrlink_serial_tx. Real-time safe. */
int rrlink_serial_transmit(void* transport, rrlink_port port, const uint8_t* payload, size_t size);

/* Called for every good frame: its port (1..RRLINK_PORT_COUNT-1) and payload. */
typedef void (*rrlink_deliver_fn)(void* context, rrlink_port port, const uint8_t* payload, size_t size);

/* Receiver: feed it the bytes as they come (any chunking); it finds the delimiters, unstuffs in place,
 * checks the CRC and the port, counts every bad frame and delivers the good ones. */
typedef struct rrlink_serial_rx {
  uint8_t buffer[RRLINK_SERIAL_MAX_WIRE];
  size_t length;
  int overflowed;   /* discarding until the next delimiter */
  uint32_t frames;  /* good frames delivered */
} rrlink_serial_rx;

void rrlink_serial_rx_init(rrlink_serial_rx* rx);
void rrlink_serial_feed(rrlink_serial_rx* rx, rrlink_counters* counters, const uint8_t* bytes, size_t size,
                        rrlink_deliver_fn deliver, void* context);

#ifdef __cplusplus
}
#endif

#endif
