#include "firmware/link/serial_frame.h"

#include <string.h>

uint16_t rrlink_crc16_genibus(const uint8_t* data, size_t size) {
  /* Bitwise form of polynomial 0x1021, MSB first: small in flash and with no table to place; about
   * 8 shifts per byte. */
  uint16_t crc = 0xFFFFu;
  size_t i;
  int bit;
  for (i = 0; i < size; ++i) {
    crc = (uint16_t)(crc ^ ((uint16_t)data[i] << 8));
    for (bit = 0; bit < 8; ++bit) {
      const unsigned shifted = (unsigned)crc << 1;
      crc = (uint16_t)((crc & 0x8000u) ? (shifted ^ 0x1021u) : shifted);
    }
  }
  return (uint16_t)(crc ^ 0xFFFFu);
}

size_t rrlink_cobs_encode(const uint8_t* in, size_t size, uint8_t* out, size_t capacity) {
  /* Canonical COBS: each block is a code byte (1 + the count of non-zero bytes that follow) and those
   * bytes; a block shorter than 255 stands for the data and one zero, except the last. */
  size_t read = 0, write = 1, code_at = 0;
  uint8_t code = 1;
  if (capacity < RRLINK_COBS_MAX_ENCODED(size)) return 0;
  while (read < size) {
    const uint8_t b = in[read++];
    if (b != 0) {
      out[write++] = b;
      ++code;
    }
    if (b == 0 || code == 0xFF) {
      out[code_at] = code;
      code = 1;
      code_at = write;
      if (b == 0 || read < size) ++write; /* no empty block after a full one that ends the input */
    }
  }
  if (code_at < write) out[code_at] = code;
  return write;
}

long rrlink_cobs_decode(const uint8_t* in, size_t size, uint8_t* out, size_t capacity) {
  size_t read = 0, write = 0;
  while (read < size) {
    const uint8_t code = in[read];
    size_t i;
    if (code == 0 || read + code > size) return -1;
    ++read;
    for (i = 1; i < code; ++i) {
      if (in[read] == 0 || write >= capacity) return -1;
      out[write++] = in[read++];
    }
    /* a block shorter than 254 stands for a zero, except at the end of the frame */
    if (code != 0xFF && read < size) {
      if (write >= capacity) return -1;
      out[write++] = 0;
    }
  }
  return (long)write;
}

void rrlink_serial_tx_init(rrlink_serial_tx* tx, rrlink_write_fn write, void* device) {
  tx->write = write;
  tx->device = device;
}

size_t rrlink_serial_frame(rrlink_serial_tx* tx, rrlink_port port, const uint8_t* payload, size_t size) {
  uint16_t crc;
  size_t n;
  if (size > RRLINK_MAX_PAYLOAD || port <= RRLINK_PORT_NONE || port >= RRLINK_PORT_COUNT) return 0;
  tx->frame[0] = (uint8_t)port;
  memcpy(tx->frame + 1, payload, size);
  crc = rrlink_crc16_genibus(tx->frame, size + 1);
  tx->frame[size + 1] = (uint8_t)(crc >> 8);
  tx->frame[size + 2] = (uint8_t)crc;
  /* A delimiter before and after: noise or a partial frame on the line ends at the leading one
   * instead of swallowing this frame. */
  tx->wire[0] = 0;
  n = rrlink_cobs_encode(tx->frame, size + 3, tx->wire + 1, sizeof tx->wire - 2);
  if (n == 0) return 0;
  tx->wire[n + 1] = 0;
  return n + 2;
}

int rrlink_serial_transmit(void* transport, rrlink_port port, const uint8_t* payload, size_t size) {
  rrlink_serial_tx* tx = (rrlink_serial_tx*)transport;
  const size_t n = rrlink_serial_frame(tx, port, payload, size);
  if (n == 0) return -1;
  return tx->write(tx->device, tx->wire, n);
}

void rrlink_serial_rx_init(rrlink_serial_rx* rx) {
  rx->length = 0;
  rx->overflowed = 0;
  rx->frames = 0;
}

static void end_of_frame(rrlink_serial_rx* rx, rrlink_counters* counters, rrlink_deliver_fn deliver, void* context) {
  long n;
  uint16_t crc;
  int port;
  if (rx->overflowed) {
    ++counters->oversized_frames;
    return;
  }
  if (rx->length == 0) return; /* back-to-back delimiters: idle line or resynchronisation */
  n = rrlink_cobs_decode(rx->buffer, rx->length, rx->buffer, sizeof rx->buffer);
  if (n < 0) {
    ++counters->cobs_errors;
    return;
  }
  if (n < 3) {
    ++counters->short_frames;
    return;
  }
  crc = rrlink_crc16_genibus(rx->buffer, (size_t)n - 2);
  if (rx->buffer[n - 2] != (uint8_t)(crc >> 8) || rx->buffer[n - 1] != (uint8_t)crc) {
    ++counters->crc_errors;
    return;
  }
  port = rx->buffer[0];
  if (port <= RRLINK_PORT_NONE || port >= RRLINK_PORT_COUNT) {
    ++counters->unknown_ports;
    return;
  }
  ++rx->frames;
  deliver(context, (rrlink_port)port, rx->buffer + 1, (size_t)n - 3);
}

void rrlink_serial_feed(rrlink_serial_rx* rx, rrlink_counters* counters, const uint8_t* bytes, size_t size,
                        rrlink_deliver_fn deliver, void* context) {
  size_t i;
  for (i = 0; i < size; ++i) {
    const uint8_t b = bytes[i];
    if (b == 0) {
      end_of_frame(rx, counters, deliver, context);
      rx->length = 0;
      rx->overflowed = 0;
    } else if (rx->length < sizeof rx->buffer) {
      rx->buffer[rx->length++] = b;
    } else {
      rx->overflowed = 1;
    }
  }
}
