/* The controller end of the contract for firmware that does not link liblcm (docs/real-dsp.md):
 * decodes what arrives for the board (sensors, commands), runs the lockstep rules of
 * docs/lcm-contract.md ("Lockstep", rules 3: cached answers re-sent for retransmitted sensors, steps
 * strictly in order, a new session when the plant restarts) — the same rules as the controller end of
 * bus/lockstep.hpp — and encodes what the board sends (actuation, acknowledgements, test records,
 * heartbeats). Transport-agnostic: the caller feeds it messages by port and gives it a transmit
 * function (rrlink_udp_transmit, rrlink_serial_transmit, or its own). All state is in the struct:
 * no heap, no locks, no OS. rrlink_fw_receive() and the send functions are real-time safe. */
#ifndef RELAYRIG_FIRMWARE_LINK_FW_LINK_H
#define RELAYRIG_FIRMWARE_LINK_FW_LINK_H

#include "firmware/link/contract.h"
#include "relayrig_ctrl_ack_t.h"
#include "relayrig_ctrl_command_t.h"
#include "relayrig_heartbeat_t.h"
#include "relayrig_phase_actuation_t.h"
#include "relayrig_phase_sensors_t.h"
#include "relayrig_scalar_actuation_t.h"
#include "relayrig_scalar_sensors_t.h"
#include "relayrig_test_record_t.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Answers kept for retransmitted sensors: bus::kLockstepWindow. */
#define RRLINK_LOCKSTEP_WINDOW 8
/* Largest encoded answer: phase_actuation_t is 75 bytes. */
#define RRLINK_MAX_ANSWER 96
/* Longest ctrl_ack_t.reason the link sends; a longer one is cut there. */
#define RRLINK_MAX_REASON 160

/* What the firmware supplies. Each function may be NULL if the board has no such use. */
typedef struct rrlink_firmware {
  void* context;
  /* One control period: called exactly once per step, in step order. Fill `out`; the link sets
   * out->answers_step. Must be real-time safe. */
  void (*step_phase)(void* context, const relayrig_phase_sensors_t* in, relayrig_phase_actuation_t* out);
  void (*step_scalar)(void* context, const relayrig_scalar_sensors_t* in, relayrig_scalar_actuation_t* out);
  /* A command arrived (fingerprint and length checked). Answer it with rrlink_fw_send_ack, now or
   * once it is latched. */
  void (*command)(void* context, const relayrig_ctrl_command_t* command);
} rrlink_firmware;

typedef struct rrlink_lockstep_stats {
  int64_t steps;     /* steps computed (each exactly once) */
  int64_t resent;    /* cached answers re-sent for retransmitted sensors */
  int64_t ahead;     /* sensors beyond the next expected step: ignored (or skipped to) */
  int64_t skipped;   /* steps never seen (skip_gaps only) */
  int64_t stale;     /* sensors older than the cache: ignored */
  int64_t sessions;  /* plant (re)starts detected */
} rrlink_lockstep_stats;

/* One message pair's controller end (phase or single-channel). */
typedef struct rrlink_lockstep {
  int64_t next;      /* next expected step; -1 before the first sensors */
  int skip_gaps;     /* a plant paced by the wall clock: answer the newest, skip lost steps */
  struct {
    int64_t step;
    uint8_t encoded[RRLINK_MAX_ANSWER];
    size_t size;
  } cache[RRLINK_LOCKSTEP_WINDOW];
  rrlink_lockstep_stats stats;
} rrlink_lockstep;

typedef struct rrlink_fw {
  rrlink_firmware firmware;
  rrlink_transmit_fn transmit;
  void* transport;
  char rig_id[RRLINK_MAX_RIG_ID + 1];
  rrlink_lockstep phase;
  rrlink_lockstep scalar;
  rrlink_counters counters;
  uint32_t commands;       /* ctrl_command_t delivered to the firmware */
  uint32_t acks;           /* ctrl_ack_t sent */
  uint32_t record_blocks;  /* test_record_t sent */
  uint8_t scratch[RRLINK_MAX_PAYLOAD];
  char reason[RRLINK_MAX_REASON + 1];
} rrlink_fw;

/* Returns 0, or -1 if the rig id is invalid. `skip_gaps`: see rrlink_lockstep. */
int rrlink_fw_init(rrlink_fw* link, const char* rig_id, rrlink_firmware firmware, rrlink_transmit_fn transmit,
                   void* transport, int skip_gaps);

/* One message for the board, by port (from rrlink_lcm_accept or a serial frame). Messages for other
 * ports are counted as other_channels; bad ones are counted and dropped. */
void rrlink_fw_receive(rrlink_fw* link, rrlink_port port, const uint8_t* payload, size_t size);
/* The same, for a whole UDP datagram of the bus. */
void rrlink_fw_receive_datagram(rrlink_fw* link, const rrlink_channels* channels, const uint8_t* datagram,
                                size_t size);
/* rrlink_deliver_fn for rrlink_serial_feed: `context` is the rrlink_fw. */
void rrlink_fw_deliver(void* context, rrlink_port port, const uint8_t* payload, size_t size);

/* Sends an acknowledgement; `ack->reason` may be NULL (accepted) and is cut at RRLINK_MAX_REASON. */
int rrlink_fw_send_ack(rrlink_fw* link, const relayrig_ctrl_ack_t* ack);
/* Sends one block of the full-rate test record. */
int rrlink_fw_send_record(rrlink_fw* link, const relayrig_test_record_t* record);
/* Encodes a heartbeat_t (role "ctrl" for a board, "bridge" for a bridge) with RRLINK_CONTRACT_VERSION
 * into `out`; returns its length, or -1 if it does not fit. `firmware_id`: the board firmware's version
 * or build hash (contract 4; "" for a bridge), kept with every acceptance result. */
int rrlink_encode_heartbeat(uint8_t* out, size_t capacity, const char* rig_id, int64_t utime_us, const char* role,
                            int32_t pid, const char* host, const char* state, const char* firmware_id);
/* Sends a heartbeat_t with this link's rig id, `role` (e.g. "ctrl") and RRLINK_CONTRACT_VERSION. */
int rrlink_fw_send_heartbeat(rrlink_fw* link, int64_t utime_us, const char* role, int32_t pid, const char* host,
                             const char* state, const char* firmware_id);

#ifdef __cplusplus
}
#endif

#endif
