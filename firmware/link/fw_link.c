#include "firmware/link/fw_link.h"

#include <string.h>

#include "firmware/link/lcm_udp.h"

int rrlink_fw_init(rrlink_fw* link, const char* rig_id, rrlink_firmware firmware, rrlink_transmit_fn transmit,
                   void* transport, int skip_gaps) {
  int i;
  memset(link, 0, sizeof *link);
  if (!rrlink_valid_rig_id(rig_id)) return -1;
  strcpy(link->rig_id, rig_id);
  link->firmware = firmware;
  link->transmit = transmit;
  link->transport = transport;
  link->phase.next = -1;
  link->scalar.next = -1;
  link->phase.skip_gaps = skip_gaps;
  link->scalar.skip_gaps = skip_gaps;
  for (i = 0; i < RRLINK_LOCKSTEP_WINDOW; ++i) {
    link->phase.cache[i].step = -1;
    link->scalar.cache[i].step = -1;
  }
  return 0;
}

static int transmit_message(rrlink_fw* link, rrlink_port port, const uint8_t* payload, int size) {
  if (size < 0 || link->transmit(link->transport, port, payload, (size_t)size) != 0) {
    ++link->counters.transmit_failures;
    return -1;
  }
  return 0;
}

static int decoded_whole(rrlink_counters* counters, int decoded, size_t size) {
  if (decoded < 0 || (size_t)decoded != size) {
    ++counters->malformed;
    return 0;
  }
  return 1;
}

/* ---- lockstep, controller end (docs/lcm-contract.md "Lockstep" rule 3; bus/lockstep.hpp) ---- */

enum lockstep_action { lockstep_step, lockstep_resend, lockstep_ignore };

static enum lockstep_action lockstep_classify(rrlink_lockstep* ls, int64_t k) {
  if (ls->next < 0 || k < ls->next - RRLINK_LOCKSTEP_WINDOW) {
    /* First contact, or a plant that restarted from a lower step: a new session. */
    ++ls->stats.sessions;
    ls->next = k;
  }
  if (k > ls->next && ls->skip_gaps) {
    ++ls->stats.ahead;
    ls->stats.skipped += k - ls->next;
    ls->next = k;
  }
  if (k == ls->next) return lockstep_step;
  if (k < ls->next) return lockstep_resend;
  ++ls->stats.ahead; /* a gap: the lockstep plant retransmits the missing step */
  return lockstep_ignore;
}

/* Steps the firmware on `sensors` and encodes its answer into `encoded`; returns the size or -1. */
typedef int (*answer_fn)(rrlink_fw* link, const void* sensors, uint8_t* encoded);

/* Sensors of step k, decoded: step once and answer, re-send a cached answer, or ignore. */
static void lockstep_receive(rrlink_fw* link, rrlink_lockstep* ls, rrlink_port answer_port, int64_t k,
                             answer_fn answer, const void* sensors) {
  int i, size;
  if (k < 0) {
    ++link->counters.malformed; /* step indices are >= 0 (phase_sensors_t.step) */
    return;
  }
  switch (lockstep_classify(ls, k)) {
    case lockstep_step:
      i = (int)(k % RRLINK_LOCKSTEP_WINDOW);
      size = answer(link, sensors, ls->cache[i].encoded);
      ls->cache[i].step = k;
      ls->cache[i].size = size > 0 ? (size_t)size : 0;
      ++ls->stats.steps;
      ++ls->next;
      transmit_message(link, answer_port, ls->cache[i].encoded, size);
      break;
    case lockstep_resend:
      i = (int)(k % RRLINK_LOCKSTEP_WINDOW);
      if (ls->cache[i].step == k && ls->cache[i].size > 0) {
        if (transmit_message(link, answer_port, ls->cache[i].encoded, (int)ls->cache[i].size) == 0) ++ls->stats.resent;
      } else {
        ++ls->stats.stale;
      }
      break;
    case lockstep_ignore: break;
  }
}

static int answer_phase(rrlink_fw* link, const void* sensors, uint8_t* encoded) {
  const relayrig_phase_sensors_t* s = (const relayrig_phase_sensors_t*)sensors;
  relayrig_phase_actuation_t a;
  memset(&a, 0, sizeof a);
  link->firmware.step_phase(link->firmware.context, s, &a);
  a.answers_step = s->step;
  return relayrig_phase_actuation_t_encode(encoded, 0, RRLINK_MAX_ANSWER, &a);
}

static int answer_scalar(rrlink_fw* link, const void* sensors, uint8_t* encoded) {
  const relayrig_scalar_sensors_t* s = (const relayrig_scalar_sensors_t*)sensors;
  relayrig_scalar_actuation_t a;
  memset(&a, 0, sizeof a);
  link->firmware.step_scalar(link->firmware.context, s, &a);
  a.answers_step = s->step;
  return relayrig_scalar_actuation_t_encode(encoded, 0, RRLINK_MAX_ANSWER, &a);
}

static void on_phase_sensors(rrlink_fw* link, const uint8_t* payload, size_t size) {
  relayrig_phase_sensors_t s;
  if (!rrlink_check_fingerprint(&link->counters, RRLINK_PORT_SENSORS, payload, size)) return;
  if (!decoded_whole(&link->counters, relayrig_phase_sensors_t_decode(payload, 0, (int)size, &s), size)) return;
  lockstep_receive(link, &link->phase, RRLINK_PORT_ACTUATION, s.step, answer_phase, &s);
}

static void on_scalar_sensors(rrlink_fw* link, const uint8_t* payload, size_t size) {
  relayrig_scalar_sensors_t s;
  if (!rrlink_check_fingerprint(&link->counters, RRLINK_PORT_SENSORS1, payload, size)) return;
  if (!decoded_whole(&link->counters, relayrig_scalar_sensors_t_decode(payload, 0, (int)size, &s), size)) return;
  lockstep_receive(link, &link->scalar, RRLINK_PORT_ACTUATION1, s.step, answer_scalar, &s);
}

static void on_command(rrlink_fw* link, const uint8_t* payload, size_t size) {
  relayrig_ctrl_command_t c;
  if (!rrlink_check_fingerprint(&link->counters, RRLINK_PORT_CTRL_CMD, payload, size)) return;
  if (!decoded_whole(&link->counters, relayrig_ctrl_command_t_decode(payload, 0, (int)size, &c), size)) return;
  ++link->commands;
  link->firmware.command(link->firmware.context, &c);
}

void rrlink_fw_receive(rrlink_fw* link, rrlink_port port, const uint8_t* payload, size_t size) {
  if (port == RRLINK_PORT_SENSORS && link->firmware.step_phase) {
    on_phase_sensors(link, payload, size);
  } else if (port == RRLINK_PORT_SENSORS1 && link->firmware.step_scalar) {
    on_scalar_sensors(link, payload, size);
  } else if (port == RRLINK_PORT_CTRL_CMD && link->firmware.command) {
    on_command(link, payload, size);
  } else if (port > RRLINK_PORT_NONE && port < RRLINK_PORT_COUNT) {
    ++link->counters.other_channels; /* our own answers echoed by multicast loopback, or unused */
  } else {
    ++link->counters.unknown_ports;
  }
}

void rrlink_fw_receive_datagram(rrlink_fw* link, const rrlink_channels* channels, const uint8_t* datagram,
                                size_t size) {
  const uint8_t* payload = NULL;
  size_t payload_size = 0;
  const rrlink_port port = rrlink_lcm_accept(channels, &link->counters, datagram, size, &payload, &payload_size);
  if (port != RRLINK_PORT_NONE) rrlink_fw_receive(link, port, payload, payload_size);
}

void rrlink_fw_deliver(void* context, rrlink_port port, const uint8_t* payload, size_t size) {
  rrlink_fw_receive((rrlink_fw*)context, port, payload, size);
}

int rrlink_fw_send_ack(rrlink_fw* link, const relayrig_ctrl_ack_t* ack) {
  relayrig_ctrl_ack_t copy = *ack;
  size_t n = 0;
  if (ack->reason != NULL) {
    while (n < RRLINK_MAX_REASON && ack->reason[n] != '\0') ++n;
    memcpy(link->reason, ack->reason, n);
  }
  link->reason[n] = '\0';
  copy.reason = link->reason;
  if (transmit_message(link, RRLINK_PORT_CTRL_ACK, link->scratch,
           relayrig_ctrl_ack_t_encode(link->scratch, 0, RRLINK_MAX_PAYLOAD, &copy)) != 0)
    return -1;
  ++link->acks;
  return 0;
}

int rrlink_fw_send_record(rrlink_fw* link, const relayrig_test_record_t* record) {
  if (transmit_message(link, RRLINK_PORT_RECORD, link->scratch,
           relayrig_test_record_t_encode(link->scratch, 0, RRLINK_MAX_PAYLOAD, record)) != 0)
    return -1;
  ++link->record_blocks;
  return 0;
}

int rrlink_encode_heartbeat(uint8_t* out, size_t capacity, const char* rig_id, int64_t utime_us, const char* role,
                            int32_t pid, const char* host, const char* state, const char* firmware_id) {
  /* heartbeat_t's strings are pointers: encoding only reads them. */
  relayrig_heartbeat_t hb;
  hb.utime = utime_us;
  hb.rig_id = (char*)rig_id;
  hb.role = (char*)role;
  hb.contract_version = RRLINK_CONTRACT_VERSION;
  hb.pid = pid;
  hb.host = (char*)host;
  hb.state = (char*)state;
  hb.firmware_id = (char*)firmware_id;
  return relayrig_heartbeat_t_encode(out, 0, capacity > RRLINK_MAX_PAYLOAD ? RRLINK_MAX_PAYLOAD : (int)capacity, &hb);
}

int rrlink_fw_send_heartbeat(rrlink_fw* link, int64_t utime_us, const char* role, int32_t pid, const char* host,
                             const char* state, const char* firmware_id) {
  return transmit_message(link, RRLINK_PORT_HEARTBEAT, link->scratch,
                          rrlink_encode_heartbeat(link->scratch, sizeof link->scratch, link->rig_id, utime_us, role,
                                                  pid, host, state, firmware_id));
}
