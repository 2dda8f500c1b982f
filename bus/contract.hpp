#pragma once
// The rig's message contract beyond the .lcm types: version, channel names,
// fault bits and the default bus URL (docs/lcm-contract.md).
#include <cstdint>
#include <string>
#include <string_view>

namespace relayrig::bus {

// Bumped on any change of a type, a channel or a rule of docs/lcm-contract.md.
// 2: ctrl_command_t.lease_s, the lease rule.
// 3: scenario faults (scenario_t.faults, scenario_fault_t, plant_status_t's scenario_refusal and fault
//    record); plant_status_t.realtime_verdict, judged_periods, realtime_violations (the realtime verdict);
//    a command whose request_id a later one replaced is refused (never re-arms).
// 4: heartbeat_t.firmware_id; a controller ends its test record at the first sensors that carry a
//    plant fault (the record of a tripped test holds the samples up to the trip).
// 5: sensor calibration: ctrl_command_t MODE_CALIBRATE_CURRENTS and MODE_ALIGN_ANGLE, the calibration
//    in force in ctrl_ack_t, ground_truth_t.resolver_offset_rad; ctrl_command_t.smith_model_k,
//    smith_model_p_rad_s, smith_model_dead_time_s: the Smith predictor.
// 6: bus authentication: bus_auth_t, the last field of ctrl_command_t, scenario_t and test_record_t
//    (HMAC-SHA256 and a counter under --bus-key; bus/auth.hpp).
inline constexpr std::int32_t kContractVersion = 6;

// UDP multicast on the host only: ttl=0 keeps every datagram on this machine.
// recv_buf_size asks the kernel for a 2 MiB socket receive buffer (Linux grants
// twice that, capped at 2 x net.core.rmem_max; LCM warns on stderr when it got
// less): the default of about 200 KiB overflowed and lost thousands of
// datagrams in a campaign while a CPU hog ran on the other core
// (docs/lcm-contract.md, "Bus").
// Point the rig at a real LAN with e.g.
// --lcm-url "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=2097152".
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152";

// The real-time channels (SENSORS, ACTUATION, SENSORS1, ACTUATION1: 12,500
// datagrams a second each way at 80 us) travel on the bus's group at the bus's
// port + 1, in lockstep and in realtime (docs/lcm-contract.md, "Bus"; the C
// link's RRLINK_REALTIME_PORT_OFFSET): on the bus's own port every liblcm
// instance (each process's housekeeping thread, rig tune, the dashboard) would
// wake for and discard each of them.
inline constexpr int kRealtimePortOffset = 1;
// The URL of the real-time channels for a bus URL: a udpm:// URL with its port
// (LCM's default 7667 if none) + kRealtimePortOffset, its options kept; any
// other provider (memq://) unchanged. Throws std::invalid_argument naming the
// URL for a udpm:// URL whose port is not a number in 1-65534.
std::string realtime_channels_url(const std::string& lcm_url);

// Bits of phase_sensors_t.fault_flags, scalar_sensors_t.fault_flags and
// plant_status_t.fault_flags. Latched by the plant until a scenario reset.
inline constexpr std::int32_t kFaultOverCurrent = 1 << 0;   // phase current above the trip level
inline constexpr std::int32_t kFaultOverSpeed = 1 << 1;     // mechanical speed above the trip level
inline constexpr std::int32_t kFaultOverVoltage = 1 << 2;   // DC link above the trip level
inline constexpr std::int32_t kFaultWatchdog = 1 << 3;      // controller silent for N lockstep timeouts
inline constexpr std::int32_t kFaultBadCommand = 1 << 4;    // non-finite or out-of-range actuation
inline constexpr std::int32_t kFaultUnderVoltage = 1 << 5;  // DC link below the minimum

// Channel names: RIG.<rig_id>.<NAME>.
namespace channel_name {
inline constexpr std::string_view kSensors = "SENSORS";              // phase_sensors_t
inline constexpr std::string_view kScalarSensors = "SENSORS1";       // scalar_sensors_t
inline constexpr std::string_view kActuation = "ACTUATION";          // phase_actuation_t
inline constexpr std::string_view kScalarActuation = "ACTUATION1";   // scalar_actuation_t
inline constexpr std::string_view kCtrlCommand = "CTRL_CMD";         // ctrl_command_t
inline constexpr std::string_view kCtrlAck = "CTRL_ACK";             // ctrl_ack_t
inline constexpr std::string_view kTestRecord = "RECORD";            // test_record_t
inline constexpr std::string_view kScenario = "SCENARIO";            // scenario_t
inline constexpr std::string_view kPlantStatus = "PLANT_STATUS";     // plant_status_t
inline constexpr std::string_view kGroundTruth = "GROUND_TRUTH";     // ground_truth_t
inline constexpr std::string_view kTelemetry = "TELEMETRY";          // telemetry_t
inline constexpr std::string_view kEvents = "EVENTS";                // tuning_event_t
inline constexpr std::string_view kHeartbeat = "HEARTBEAT";          // heartbeat_t
}  // namespace channel_name

// A rig id is 1-32 characters of [A-Za-z0-9_-], so that it is safe inside a
// channel name (LCM channels are at most 63 characters) and a URL path.
bool valid_rig_id(std::string_view rig_id);

// What a bad rig id is told: "expected 1-32 characters of [A-Za-z0-9_-], got '<id>'".
// Inline, so that the firmware link's host side (no liblcm) words it the same way.
inline std::string rig_id_expectation(std::string_view rig_id) {
  return "expected 1-32 characters of [A-Za-z0-9_-], got '" + std::string(rig_id) + "'";
}

// The regular expression of channel `name` on every rig ("RIG\\.[A-Za-z0-9_-]+\\.<name>"),
// for subscribe_matching.
std::string any_rig_channel(std::string_view name);

// "RIG.<rig_id>.<name>"; throws std::invalid_argument naming the rig id if invalid.
std::string channel(std::string_view rig_id, std::string_view name);

// Extracts the rig id of a channel "RIG.<id>.<NAME>"; empty if not a rig channel.
std::string_view rig_id_of_channel(std::string_view channel);

}  // namespace relayrig::bus
