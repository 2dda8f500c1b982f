#pragma once
// Non-trivial sample values of every contract type, for codec and transport tests.
#include <string>

#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/telemetry_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"

namespace relayrig::testing {

// The 13 contract types (lcmtypes/*.lcm) as the arguments of a list template,
// e.g. all_contract_types<::testing::Types> for a typed test.
template <template <class...> class List>
using all_contract_types =
    List<heartbeat_t, phase_sensors_t, scalar_sensors_t, phase_actuation_t, scalar_actuation_t, ctrl_command_t,
         ctrl_ack_t, test_record_t, scenario_t, plant_status_t, ground_truth_t, telemetry_t, tuning_event_t>;

template <class Msg>
Msg sample();

template <>
inline heartbeat_t sample<heartbeat_t>() {
  heartbeat_t m{};
  m.utime = 1700000000000001;
  m.rig_id = "bench-7";
  m.role = "plantsim";
  m.contract_version = 1;
  m.pid = 4242;
  m.host = "hil-host";
  m.state = "lockstep step 1200";
  m.firmware_id = "relayrig-0.1.0+0123456789ab";
  return m;
}
template <>
inline phase_sensors_t sample<phase_sensors_t>() {
  phase_sensors_t m{};
  m.utime = 96000;
  m.step = 1200;
  m.retransmit = 1;
  m.phase_current_a[0] = 1.25;
  m.phase_current_a[1] = -0.5;
  m.phase_current_a[2] = -0.75;
  m.rotor_angle_rad = 2.0943951023931953;
  m.dc_link_v = 270.0;
  m.fault_flags = 0x5;
  return m;
}
template <>
inline scalar_sensors_t sample<scalar_sensors_t>() {
  scalar_sensors_t m{};
  m.utime = 80;
  m.step = 1;
  m.y = 0.0398;
  m.fault_flags = 2;
  return m;
}
template <>
inline phase_actuation_t sample<phase_actuation_t>() {
  phase_actuation_t m{};
  m.utime = 96000;
  m.answers_step = 1200;
  m.command_kind = 1;
  m.phase_voltage_v[0] = 12.5;
  m.phase_voltage_v[1] = -6.25;
  m.phase_voltage_v[2] = -6.25;
  m.duty[0] = 0.55;
  m.duty[1] = 0.475;
  m.duty[2] = 0.475;
  m.inverter_enable = 1;
  m.active_short = 0;
  return m;
}
template <>
inline scalar_actuation_t sample<scalar_actuation_t>() {
  scalar_actuation_t m{};
  m.utime = 80;
  m.answers_step = 1;
  m.u = -5.0;
  m.enable = 1;
  return m;
}
template <>
inline ctrl_command_t sample<ctrl_command_t>() {
  ctrl_command_t m{};
  m.utime = 1700000000000002;
  m.request_id = 17;
  m.mode = ctrl_command_t::MODE_RELAY;
  m.loop = ctrl_command_t::LOOP_CURRENT_D;
  m.current_kp = 3.157;
  m.current_ki = 4382.0;
  m.speed_kp = 0.2;
  m.speed_ki = 3.0;
  m.current_limit_a = 20.0;
  m.voltage_limit_v = 150.0;
  m.reference = 0.0;
  m.step_amplitude = 2.0;
  m.relay_amplitude = 5.0;
  m.relay_bias = 0.1;
  m.relay_delay_samples = 5;
  m.relay_filter_tc_s = 80e-6 / 0.3;
  m.record_samples = 4096;
  // Contract 6: a trailer with every field set, so that a layout or codec that misplaces it shows.
  m.auth.key_id = 0x5a5a1234;
  m.auth.sender_id = 0x0102030405060708;
  m.auth.counter = 1700000000000002;
  m.auth.hmac[0] = -7;
  m.auth.hmac[31] = 99;
  return m;
}
template <>
inline ctrl_ack_t sample<ctrl_ack_t>() {
  ctrl_ack_t m{};
  m.utime = 1700000000000003;
  m.request_id = 17;
  m.accepted = 0;
  m.effective_step = 1201;
  m.applied = sample<ctrl_command_t>();
  m.current_sample_time_s = 80e-6;
  m.speed_sample_time_s = 4e-3;
  m.reason = "relay_amplitude: expected a value > 0, got -1";
  return m;
}
template <>
inline test_record_t sample<test_record_t>() {
  test_record_t m{};
  m.utime = 96000;
  m.request_id = 17;
  m.first_step = 1200;
  m.count = 64;
  m.last_block = 1;
  m.sample_time_s = 80e-6;
  for (int i = 0; i < 64; ++i) {
    m.relay_output[i] = (i % 16 < 8) ? 5.0 : -5.0;
    m.relay_input[i] = 0.01 * i;
    m.loop_input[i] = m.relay_output[i];
    m.loop_output[i] = -0.02 * i;
  }
  return m;
}
template <>
inline scenario_t sample<scenario_t>() {
  scenario_t m{};
  m.utime = 1700000000000004;
  m.request_id = 3;
  m.reset = 1;
  m.load_connected = 1;
  m.load_resistance_ohm = 12.0;
  m.load_torque_nm = 0.5;
  m.rotor_locked = 0;
  m.mode = scenario_t::MODE_REALTIME;
  m.lockstep_timeout_us = 20000;
  m.watchdog_timeouts = 25;
  m.seed = 12345;
  m.num_faults = 2;
  m.faults[0].kind = scenario_fault_t::KIND_SENSOR_GAIN;
  m.faults[0].signal = scenario_fault_t::SIGNAL_CURRENTS;
  m.faults[0].value = 0.5;
  m.faults[0].at_s = 0.01;
  m.faults[1].kind = scenario_fault_t::KIND_CONTROLLER_SILENT;
  m.faults[1].when = scenario_fault_t::WHEN_SPEED_ABOVE;
  m.faults[1].threshold = 100.0;
  return m;
}
template <>
inline plant_status_t sample<plant_status_t>() {
  plant_status_t m{};
  m.utime = 1700000000000005;
  m.last_request_id = 3;
  m.preset = "ema-pmsm-10pp";
  m.mode = 0;
  m.step = 1200;
  m.time_s = 0.096;
  m.sample_time_s = 80e-6;
  m.fault_flags = 1;
  m.trip_cause = "over-current: |i_a| = 41.2 A > 40 A";
  m.load_connected = 1;
  m.inverter_enabled = 0;
  m.speed_rad_s = 52.3;
  m.lockstep_timeouts = 2;
  m.retransmits = 3;
  m.watchdog_trips = 0;
  m.deadline_misses = 4;
  m.late_commands = 5;
  m.rejected_messages = 6;
  m.scenario_refusal = "faults[1].value: expected a probability in [0, 1] for message_drop, got 1.5";
  m.faults_request_id = 2;
  m.num_faults = 2;
  for (int i = 0; i < 16; ++i) m.fault_active_step[i] = -1;
  m.fault_active_step[0] = 1100;
  m.fault_active_time_s[0] = 0.088;
  m.injected_faults = "fault 0 sensor_gain currents 0.5 at step 1100 (t = 0.088000 s)";
  m.realtime_verdict = plant_status_t::REALTIME_BROKEN;
  m.judged_periods = 747500;
  m.realtime_violations = "late commands 24.236 % > 1.000 %";
  return m;
}
template <>
inline ground_truth_t sample<ground_truth_t>() {
  ground_truth_t m{};
  m.utime = 1700000000000006;
  m.preset = "seed1-first-order";
  m.machine = "first-order";
  m.sample_time_s = 80e-6;
  m.converter_delay_steps = 0;
  m.inertia_kgm2 = 1e-3;
  m.k = 500.0;
  m.p = 250.0;
  m.dead_time_s = 0.0;
  m.parameters_json = R"({"k":500,"p":250})";
  return m;
}
template <>
inline telemetry_t sample<telemetry_t>() {
  telemetry_t m{};
  m.utime = 96000;
  m.source = "plantsim";
  m.first_step = 1200;
  m.decimation = 10;
  m.sample_time_s = 80e-6;
  m.num_channels = 2;
  m.channel_names = {"id_a", "speed_rad_s"};
  m.channel_units = {"A", "rad/s"};
  m.num_samples = 3;
  m.samples = {{0.1, 0.2, 0.3}, {10.0, 10.5, 11.0}};
  return m;
}
template <>
inline tuning_event_t sample<tuning_event_t>() {
  tuning_event_t m{};
  m.utime = 1700000000000007;
  m.campaign_id = "c-0001";
  m.point_index = 2;
  m.kind = "point_identified";
  m.payload_json = R"({"omega_rad_s":2454.4,"magnitude":0.27})";
  return m;
}

}  // namespace relayrig::testing
