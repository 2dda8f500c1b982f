#include "firmware/link/contract.h"

#include <string.h>

#include "relayrig_ctrl_ack_t.h"
#include "relayrig_ctrl_command_t.h"
#include "relayrig_heartbeat_t.h"
#include "relayrig_phase_actuation_t.h"
#include "relayrig_phase_sensors_t.h"
#include "relayrig_scalar_actuation_t.h"
#include "relayrig_scalar_sensors_t.h"
#include "relayrig_test_record_t.h"

static const char* const kPortNames[RRLINK_PORT_COUNT] = {
    "", "SENSORS", "ACTUATION", "SENSORS1", "ACTUATION1", "CTRL_CMD", "CTRL_ACK", "RECORD", "HEARTBEAT"};

const char* rrlink_port_name(int port) {
  if (port <= RRLINK_PORT_NONE || port >= RRLINK_PORT_COUNT) return "";
  return kPortNames[port];
}

int rrlink_port_to_board(int port) {
  return port == RRLINK_PORT_SENSORS || port == RRLINK_PORT_SENSORS1 || port == RRLINK_PORT_CTRL_CMD;
}

int64_t rrlink_port_fingerprint(int port) {
  /* lcm-gen's hash functions compute once (no allocation) and cache the value. */
  switch (port) {
    case RRLINK_PORT_SENSORS: return __relayrig_phase_sensors_t_get_hash();
    case RRLINK_PORT_ACTUATION: return __relayrig_phase_actuation_t_get_hash();
    case RRLINK_PORT_SENSORS1: return __relayrig_scalar_sensors_t_get_hash();
    case RRLINK_PORT_ACTUATION1: return __relayrig_scalar_actuation_t_get_hash();
    case RRLINK_PORT_CTRL_CMD: return __relayrig_ctrl_command_t_get_hash();
    case RRLINK_PORT_CTRL_ACK: return __relayrig_ctrl_ack_t_get_hash();
    case RRLINK_PORT_RECORD: return __relayrig_test_record_t_get_hash();
    case RRLINK_PORT_HEARTBEAT: return __relayrig_heartbeat_t_get_hash();
    default: return 0;
  }
}

int64_t rrlink_fingerprint_of(const uint8_t* payload, size_t size) {
  uint64_t v = 0;
  int i;
  if (size < 8) return 0;
  for (i = 0; i < 8; ++i) v = (v << 8) | payload[i];
  return (int64_t)v;
}

static int rig_id_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
}

int rrlink_valid_rig_id(const char* rig_id) {
  size_t n = 0;
  if (rig_id == NULL) return 0;
  for (; rig_id[n] != '\0'; ++n) {
    if (n >= RRLINK_MAX_RIG_ID || !rig_id_char(rig_id[n])) return 0;
  }
  return n > 0;
}

int rrlink_channels_init(rrlink_channels* channels, const char* rig_id) {
  int port;
  memset(channels, 0, sizeof *channels);
  if (!rrlink_valid_rig_id(rig_id)) return -1;
  strcpy(channels->rig_id, rig_id);
  for (port = RRLINK_PORT_SENSORS; port < RRLINK_PORT_COUNT; ++port) {
    /* "RIG." + 32 + "." + at most 10 characters: always within LCM's 63. */
    char* out = channels->name[port];
    size_t n = 0;
    const char* parts[4];
    int i;
    parts[0] = "RIG.";
    parts[1] = rig_id;
    parts[2] = ".";
    parts[3] = kPortNames[port];
    for (i = 0; i < 4; ++i) {
      const size_t len = strlen(parts[i]);
      memcpy(out + n, parts[i], len);
      n += len;
    }
    out[n] = '\0';
    channels->length[port] = n;
  }
  return 0;
}

rrlink_port rrlink_channels_find(const rrlink_channels* channels, const char* channel, size_t length) {
  int port;
  for (port = RRLINK_PORT_SENSORS; port < RRLINK_PORT_COUNT; ++port) {
    if (channels->length[port] == length && memcmp(channels->name[port], channel, length) == 0)
      return (rrlink_port)port;
  }
  return RRLINK_PORT_NONE;
}

int rrlink_check_fingerprint(rrlink_counters* counters, int port, const uint8_t* payload, size_t size) {
  if (size < 8 || size > RRLINK_MAX_PAYLOAD) {
    ++counters->malformed;
    return 0;
  }
  if (rrlink_fingerprint_of(payload, size) != rrlink_port_fingerprint(port)) {
    ++counters->foreign_fingerprint;
    return 0;
  }
  return 1;
}

uint32_t rrlink_counters_errors(const rrlink_counters* c) {
  return c->truncated_header + c->bad_magic + c->fragments_refused + c->channel_too_long + c->channel_unterminated +
         c->cobs_errors + c->crc_errors + c->short_frames + c->oversized_frames + c->unknown_ports +
         c->foreign_fingerprint + c->malformed + c->transmit_failures;
}
