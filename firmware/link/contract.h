/* The rig's contract as a firmware sees it (docs/lcm-contract.md, docs/real-dsp.md), in C99:
 * the channels of one rig, numbered as "ports" for links that cannot afford a channel name per
 * message (the serial line), the 8-byte fingerprint each carries, and the counters of bad input.
 * Freestanding-friendly: no heap, no OS, no liblcm; the message types are the C code `lcm-gen -c`
 * generates at build time, which needs only lcm/lcm_coretypes.h. */
#ifndef RELAYRIG_FIRMWARE_LINK_CONTRACT_H
#define RELAYRIG_FIRMWARE_LINK_CONTRACT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* relayrig::bus::kContractVersion; a test checks that the two agree. */
#define RRLINK_CONTRACT_VERSION 6  /* 3: scenario faults, the realtime verdict; 4: heartbeat_t.firmware_id;
                                    5: sensor calibration (ctrl_command_t modes 4-5, ctrl_ack_t offsets) and
                                    ctrl_command_t's Smith predictor; 6: bus_auth_t in ctrl_command_t and
                                    test_record_t (the link sends it zero: it holds no bus key) */

/* Longest rig id ([A-Za-z0-9_-]) and longest LCM channel name (LCM_MAX_CHANNEL_NAME_LENGTH). */
#define RRLINK_MAX_RIG_ID 32
#define RRLINK_MAX_CHANNEL 63

/* Largest payload the link carries: test_record_t, 2145 bytes encoded (contract 6), is the largest type. */
#define RRLINK_MAX_PAYLOAD 2176

/* The channels a controller under test exchanges, RIG.<rig_id>.<NAME>. The number is the port byte
 * of a serial frame (docs/real-dsp.md, "Serial line"); 0 is no port. Never renumber: a board's
 * firmware and the bridge must agree. */
typedef enum rrlink_port {
  RRLINK_PORT_NONE = 0,
  RRLINK_PORT_SENSORS = 1,     /* phase_sensors_t,    plant -> board */
  RRLINK_PORT_ACTUATION = 2,   /* phase_actuation_t,  board -> plant */
  RRLINK_PORT_SENSORS1 = 3,    /* scalar_sensors_t,   plant -> board */
  RRLINK_PORT_ACTUATION1 = 4,  /* scalar_actuation_t, board -> plant */
  RRLINK_PORT_CTRL_CMD = 5,    /* ctrl_command_t,     orchestrator -> board */
  RRLINK_PORT_CTRL_ACK = 6,    /* ctrl_ack_t,         board -> orchestrator */
  RRLINK_PORT_RECORD = 7,      /* test_record_t,      board -> orchestrator */
  RRLINK_PORT_HEARTBEAT = 8,   /* heartbeat_t,        board -> all */
  RRLINK_PORT_COUNT = 9
} rrlink_port;

/* "SENSORS", "ACTUATION", ... (the NAME of RIG.<rig_id>.<NAME>); "" for RRLINK_PORT_NONE or out of range. */
const char* rrlink_port_name(int port);
/* 1 if messages on `port` travel towards the controller under test (sensors, commands). */
int rrlink_port_to_board(int port);
/* The fingerprint (first 8 bytes, big-endian) of the type carried on `port`; 0 if none. */
int64_t rrlink_port_fingerprint(int port);
/* The big-endian 64-bit fingerprint an encoded message starts with; 0 if shorter than 8 bytes. */
int64_t rrlink_fingerprint_of(const uint8_t* payload, size_t size);

/* 1 if `rig_id` is 1-32 characters of [A-Za-z0-9_-] (bus::valid_rig_id). */
int rrlink_valid_rig_id(const char* rig_id);

/* The channel names of one rig, built once at start-up. */
typedef struct rrlink_channels {
  char rig_id[RRLINK_MAX_RIG_ID + 1];
  char name[RRLINK_PORT_COUNT][RRLINK_MAX_CHANNEL + 1];
  size_t length[RRLINK_PORT_COUNT];
} rrlink_channels;

/* Returns 0, or -1 if the rig id is invalid (then `channels` is left empty). */
int rrlink_channels_init(rrlink_channels* channels, const char* rig_id);
/* The port of a channel name of this rig (not NUL-terminated: `length` bytes); RRLINK_PORT_NONE if
 * it is another rig's or a channel the controller under test does not use. */
rrlink_port rrlink_channels_find(const rrlink_channels* channels, const char* channel, size_t length);

/* Every bad input a link end met, by kind. Each is counted and dropped; none stops the link. */
typedef struct rrlink_counters {
  /* UDP datagrams (LCM's small-message format) */
  uint32_t truncated_header;     /* shorter than the 8-byte header */
  uint32_t bad_magic;            /* neither "LC02" nor "LC03" */
  uint32_t fragments_refused;    /* "LC03": a fragment of a large message; the link carries none */
  uint32_t channel_too_long;     /* no NUL within 64 bytes: longer than LCM's 63 characters */
  uint32_t channel_unterminated; /* the datagram ends inside the channel name */
  /* serial frames (COBS + CRC-16/GENIBUS) */
  uint32_t cobs_errors;          /* a code byte pointing past the frame's end */
  uint32_t crc_errors;           /* checksum mismatch: corrupted on the line */
  uint32_t short_frames;         /* fewer than port + CRC bytes */
  uint32_t oversized_frames;     /* longer than the largest frame before a delimiter */
  uint32_t unknown_ports;        /* a port number that is not in rrlink_port, or the wrong direction */
  /* messages */
  uint32_t foreign_fingerprint;  /* another type (or version) on a rig channel */
  uint32_t malformed;            /* right fingerprint, wrong length or undecodable */
  uint32_t transmit_failures;    /* the transport refused a message (or it did not fit) */
  /* not errors */
  uint32_t other_channels;       /* well-formed traffic for other rigs or other ends */
} rrlink_counters;

/* 1 if `payload` is 8..RRLINK_MAX_PAYLOAD bytes and starts with the fingerprint of `port`'s type;
 * otherwise counts it (malformed or foreign_fingerprint) and returns 0. Checked before decoding, as
 * bus::decode does, so that a message of another type is "foreign", not "malformed". */
int rrlink_check_fingerprint(rrlink_counters* counters, int port, const uint8_t* payload, size_t size);

/* Sum of the error counts (everything but other_channels). */
uint32_t rrlink_counters_errors(const rrlink_counters* counters);

/* Sends one encoded message (fingerprint first) on `port`: the transport frames it (a UDP datagram
 * with its channel name, a serial frame with its port byte). Returns 0 if sent. */
typedef int (*rrlink_transmit_fn)(void* transport, rrlink_port port, const uint8_t* payload, size_t size);
/* Writes bytes to a device (a socket's sendto, a UART's DMA); returns 0 if all were taken. */
typedef int (*rrlink_write_fn)(void* device, const uint8_t* data, size_t size);

#ifdef __cplusplus
}
#endif

#endif
