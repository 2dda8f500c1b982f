#pragma once
// The wire layout of every contract type (lcmtypes/*.lcm), field by field in
// the order of its .lcm file, for wire::well_formed (bus/wire_check.hpp).
// Change it with the .lcm file: tests/bus/test_codec.cpp checks that each
// layout walks the generated encoder's bytes of a sample exactly to their end.
#include "bus/wire_check.hpp"
#include "relayrig/bus_auth_t.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "relayrig/scenario_fault_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/telemetry_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"

namespace relayrig::bus::wire {

template <>
struct layout<phase_sensors_t> {
  static bool fields(reader& r) {
    return r.i64(2)     // utime, step
           && r.i8()    // retransmit
           && r.f64(3)  // phase_current_a[3]
           && r.f64(2)  // rotor_angle_rad, dc_link_v
           && r.i32();  // fault_flags
  }
};

template <>
struct layout<scalar_sensors_t> {
  static bool fields(reader& r) {
    return r.i64(2)     // utime, step
           && r.i8()    // retransmit
           && r.f64()   // y
           && r.i32();  // fault_flags
  }
};

template <>
struct layout<phase_actuation_t> {
  static bool fields(reader& r) {
    return r.i64(2)     // utime, answers_step
           && r.i8()    // command_kind
           && r.f64(3)  // phase_voltage_v[3]
           && r.f64(3)  // duty[3]
           && r.i8(2);  // inverter_enable, active_short
  }
};

template <>
struct layout<scalar_actuation_t> {
  static bool fields(reader& r) {
    return r.i64(2)    // utime, answers_step
           && r.f64()  // u
           && r.i8();  // enable
  }
};

template <>
struct layout<bus_auth_t> {
  static bool fields(reader& r) {
    return r.i32()      // key_id
           && r.i64(2)  // sender_id, counter
           && r.i8(32); // hmac[32]
  }
};

template <>
struct layout<ctrl_command_t> {
  static bool fields(reader& r) {
    return r.i64(2)      // utime, request_id
           && r.i8(2)    // mode, loop
           && r.f64(10)  // current_kp .. relay_bias
           && r.i32()    // relay_delay_samples
           && r.f64()    // relay_filter_tc_s
           && r.i32()    // record_samples
           && r.f64()    // lease_s
           && r.f64(3)   // smith_model_k, smith_model_p_rad_s, smith_model_dead_time_s
           && r.nested<bus_auth_t>();  // auth (contract 6)
  }
};

template <>
struct layout<ctrl_ack_t> {
  static bool fields(reader& r) {
    return r.i64(2)                       // utime, request_id
           && r.i8()                      // accepted
           && r.i64()                     // effective_step
           && r.nested<ctrl_command_t>()  // applied
           && r.f64(2)                    // current_sample_time_s, speed_sample_time_s
           && r.string()                  // reason
           && r.f64(3)                    // current_offset_a[3] (contract 5)
           && r.f64();                    // angle_offset_rad
  }
};

template <>
struct layout<test_record_t> {
  static bool fields(reader& r) {
    return r.i64(3)           // utime, request_id, first_step
           && r.i32()         // count
           && r.i8()          // last_block
           && r.f64()         // sample_time_s
           && r.f64(4 * 64)   // relay_output, relay_input, loop_input, loop_output [64]
           && r.nested<bus_auth_t>();  // auth (contract 6)
  }
};

template <>
struct layout<scenario_fault_t> {
  static bool fields(reader& r) {
    return r.i8(2)      // kind, signal
           && r.f64(2)  // value, at_s
           && r.i8()    // when
           && r.f64();  // threshold
  }
};

template <>
struct layout<scenario_t> {
  static bool fields(reader& r) {
    bool ok = r.i64(2)     // utime, request_id
              && r.i8(2)   // reset, load_connected
              && r.f64(2)  // load_resistance_ohm, load_torque_nm
              && r.i8(2)   // rotor_locked, mode
              && r.i32(2)  // lockstep_timeout_us, watchdog_timeouts
              && r.i64()   // seed
              && r.i8();   // num_faults (its range is the plant's check: a refusal, not malformed)
    for (int i = 0; ok && i < 16; ++i) ok = r.nested<scenario_fault_t>();  // faults[16], fixed
    return ok && r.nested<bus_auth_t>();  // auth (contract 6)
  }
};

template <>
struct layout<plant_status_t> {
  static bool fields(reader& r) {
    return r.i64(2)       // utime, last_request_id
           && r.string()  // preset
           && r.i8()      // mode
           && r.i64()     // step
           && r.f64(2)    // time_s, sample_time_s
           && r.i32()     // fault_flags
           && r.string()  // trip_cause
           && r.i8(2)     // load_connected, inverter_enabled
           && r.f64()     // speed_rad_s
           && r.i64(6)    // lockstep_timeouts .. rejected_messages
           && r.string()  // scenario_refusal
           && r.i64()     // faults_request_id
           && r.i8()      // num_faults
           && r.i64(16)   // fault_active_step[16]
           && r.f64(16)   // fault_active_time_s[16]
           && r.string()  // injected_faults
           && r.i8()      // realtime_verdict
           && r.i64()     // judged_periods
           && r.string(); // realtime_violations
  }
};

template <>
struct layout<ground_truth_t> {
  static bool fields(reader& r) {
    return r.i64()         // utime
           && r.string(2)  // preset, machine
           && r.f64()      // sample_time_s
           && r.i32()      // converter_delay_steps
           && r.f64(4)     // rs_ohm, ld_h, lq_h, flux_wb
           && r.i32()      // pole_pairs
           && r.f64(4)     // inertia_kgm2, friction_nms, dc_link_v, resolver_offset_rad (contract 5)
           && r.f64(3)     // k, p, dead_time_s
           && r.string();  // parameters_json
  }
};

template <>
struct layout<telemetry_t> {
  static bool fields(reader& r) {
    // num_samples doubles per channel; with no channels it takes no bytes.
    std::int32_t channels = 0, samples = 0;
    const auto sample_row_bytes = [&] { return 8 * static_cast<std::size_t>(channels); };
    return r.i64()                                      // utime
           && r.string()                                // source
           && r.i64()                                   // first_step
           && r.i32()                                   // decimation
           && r.f64()                                   // sample_time_s
           && r.length(channels, 2 * kMinStringBytes)   // num_channels (a name and a unit each)
           && r.string(channels)                        // channel_names[num_channels]
           && r.string(channels)                        // channel_units[num_channels]
           && r.length(samples, sample_row_bytes())     // num_samples
           && r.f64(std::int64_t{channels} * samples);  // samples[num_channels][num_samples]
  }
};

template <>
struct layout<tuning_event_t> {
  static bool fields(reader& r) {
    return r.i64()          // utime
           && r.string()    // campaign_id
           && r.i32()       // point_index
           && r.string(2);  // kind, payload_json
  }
};

template <>
struct layout<heartbeat_t> {
  static bool fields(reader& r) {
    return r.i64()          // utime
           && r.string(2)   // rig_id, role
           && r.i32(2)      // contract_version, pid
           && r.string(3);  // host, state, firmware_id
  }
};

}  // namespace relayrig::bus::wire
