#include "firmware/link/lcm_udp.h"

#include <string.h>

static uint32_t read_be32(const uint8_t* p) {
  return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | (uint32_t)p[3];
}

static void write_be32(uint8_t* p, uint32_t v) {
  p[0] = (uint8_t)(v >> 24);
  p[1] = (uint8_t)(v >> 16);
  p[2] = (uint8_t)(v >> 8);
  p[3] = (uint8_t)v;
}

rrlink_lcm_status rrlink_lcm_parse(const uint8_t* datagram, size_t size, rrlink_lcm_message* out) {
  uint32_t magic;
  size_t i, limit;
  if (size < RRLINK_LCM_HEADER_SIZE) return RRLINK_LCM_TRUNCATED_HEADER;
  magic = read_be32(datagram);
  if (magic == RRLINK_LCM_MAGIC_LONG) return RRLINK_LCM_FRAGMENT;
  if (magic != RRLINK_LCM_MAGIC_SHORT) return RRLINK_LCM_BAD_MAGIC;
  /* The NUL must come within 64 bytes: liblcm drops longer names the same way. */
  limit = size - RRLINK_LCM_HEADER_SIZE;
  if (limit > RRLINK_MAX_CHANNEL + 1) limit = RRLINK_MAX_CHANNEL + 1;
  for (i = 0; i < limit; ++i) {
    if (datagram[RRLINK_LCM_HEADER_SIZE + i] == 0) break;
  }
  if (i == limit) {
    return limit == RRLINK_MAX_CHANNEL + 1 ? RRLINK_LCM_CHANNEL_TOO_LONG : RRLINK_LCM_CHANNEL_UNTERMINATED;
  }
  out->sequence = read_be32(datagram + 4);
  out->channel = (const char*)(datagram + RRLINK_LCM_HEADER_SIZE);
  out->channel_length = i;
  out->payload = datagram + RRLINK_LCM_HEADER_SIZE + i + 1;
  out->payload_size = size - (RRLINK_LCM_HEADER_SIZE + i + 1);
  return RRLINK_LCM_OK;
}

rrlink_port rrlink_lcm_accept(const rrlink_channels* channels, rrlink_counters* counters, const uint8_t* datagram,
                              size_t size, const uint8_t** payload, size_t* payload_size) {
  rrlink_lcm_message m;
  rrlink_port port;
  switch (rrlink_lcm_parse(datagram, size, &m)) {
    case RRLINK_LCM_OK: break;
    case RRLINK_LCM_TRUNCATED_HEADER: ++counters->truncated_header; return RRLINK_PORT_NONE;
    case RRLINK_LCM_BAD_MAGIC: ++counters->bad_magic; return RRLINK_PORT_NONE;
    case RRLINK_LCM_FRAGMENT: ++counters->fragments_refused; return RRLINK_PORT_NONE;
    case RRLINK_LCM_CHANNEL_TOO_LONG: ++counters->channel_too_long; return RRLINK_PORT_NONE;
    case RRLINK_LCM_CHANNEL_UNTERMINATED: ++counters->channel_unterminated; return RRLINK_PORT_NONE;
  }
  port = rrlink_channels_find(channels, m.channel, m.channel_length);
  if (port == RRLINK_PORT_NONE) {
    ++counters->other_channels;
    return RRLINK_PORT_NONE;
  }
  *payload = m.payload;
  *payload_size = m.payload_size;
  return port;
}

size_t rrlink_lcm_frame(uint8_t* out, size_t capacity, uint32_t sequence, const char* channel, size_t channel_length,
                        const uint8_t* payload, size_t payload_size) {
  const size_t total = RRLINK_LCM_HEADER_SIZE + channel_length + 1 + payload_size;
  if (channel_length == 0 || channel_length > RRLINK_MAX_CHANNEL || total > capacity) return 0;
  write_be32(out, RRLINK_LCM_MAGIC_SHORT);
  write_be32(out + 4, sequence);
  memcpy(out + RRLINK_LCM_HEADER_SIZE, channel, channel_length);
  out[RRLINK_LCM_HEADER_SIZE + channel_length] = 0;
  memcpy(out + RRLINK_LCM_HEADER_SIZE + channel_length + 1, payload, payload_size);
  return total;
}

void rrlink_udp_tx_init(rrlink_udp_tx* tx, const rrlink_channels* channels, rrlink_write_fn write, void* device) {
  tx->channels = channels;
  tx->write = write;
  tx->device = device;
  tx->realtime_write = NULL;
  tx->realtime_device = NULL;
  tx->sequence = 0;
}

void rrlink_udp_tx_set_realtime(rrlink_udp_tx* tx, rrlink_write_fn write, void* device) {
  tx->realtime_write = write;
  tx->realtime_device = device;
}

int rrlink_port_is_realtime(rrlink_port port) {
  return port == RRLINK_PORT_SENSORS || port == RRLINK_PORT_ACTUATION || port == RRLINK_PORT_SENSORS1 ||
         port == RRLINK_PORT_ACTUATION1;
}

int rrlink_udp_transmit(void* transport, rrlink_port port, const uint8_t* payload, size_t size) {
  rrlink_udp_tx* tx = (rrlink_udp_tx*)transport;
  size_t n;
  if (port <= RRLINK_PORT_NONE || port >= RRLINK_PORT_COUNT) return -1;
  n = rrlink_lcm_frame(tx->datagram, sizeof tx->datagram, tx->sequence, tx->channels->name[port],
                       tx->channels->length[port], payload, size);
  if (n == 0) return -1;
  ++tx->sequence;
  if (tx->realtime_write && rrlink_port_is_realtime(port)) return tx->realtime_write(tx->realtime_device, tx->datagram, n);
  return tx->write(tx->device, tx->datagram, n);
}
