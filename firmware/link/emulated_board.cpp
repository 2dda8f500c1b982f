#include "firmware/link/emulated_board.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "realtime/clock.hpp"

namespace relayrig::fwlink {
namespace {

relayrig::ctrl_command_t to_cpp(const relayrig_ctrl_command_t& c) {
  relayrig::ctrl_command_t m{};
  m.utime = c.utime;
  m.request_id = c.request_id;
  m.mode = c.mode;
  m.loop = c.loop;
  m.current_kp = c.current_kp;
  m.current_ki = c.current_ki;
  m.speed_kp = c.speed_kp;
  m.speed_ki = c.speed_ki;
  m.current_limit_a = c.current_limit_a;
  m.voltage_limit_v = c.voltage_limit_v;
  m.reference = c.reference;
  m.step_amplitude = c.step_amplitude;
  m.relay_amplitude = c.relay_amplitude;
  m.relay_bias = c.relay_bias;
  m.relay_delay_samples = c.relay_delay_samples;
  m.relay_filter_tc_s = c.relay_filter_tc_s;
  m.record_samples = c.record_samples;
  m.lease_s = c.lease_s;
  m.smith_model_k = c.smith_model_k;
  m.smith_model_p_rad_s = c.smith_model_p_rad_s;
  m.smith_model_dead_time_s = c.smith_model_dead_time_s;
  return m;
}

relayrig_ctrl_command_t to_c(const relayrig::ctrl_command_t& m) {
  relayrig_ctrl_command_t c{};
  c.utime = m.utime;
  c.request_id = m.request_id;
  c.mode = m.mode;
  c.loop = m.loop;
  c.current_kp = m.current_kp;
  c.current_ki = m.current_ki;
  c.speed_kp = m.speed_kp;
  c.speed_ki = m.speed_ki;
  c.current_limit_a = m.current_limit_a;
  c.voltage_limit_v = m.voltage_limit_v;
  c.reference = m.reference;
  c.step_amplitude = m.step_amplitude;
  c.relay_amplitude = m.relay_amplitude;
  c.relay_bias = m.relay_bias;
  c.relay_delay_samples = m.relay_delay_samples;
  c.relay_filter_tc_s = m.relay_filter_tc_s;
  c.record_samples = m.record_samples;
  c.lease_s = m.lease_s;
  c.smith_model_k = m.smith_model_k;
  c.smith_model_p_rad_s = m.smith_model_p_rad_s;
  c.smith_model_dead_time_s = m.smith_model_dead_time_s;
  return c;
}

}  // namespace

emulated_board::emulated_board(const firmware::controller_config& config, const std::string& rig_id,
                               rrlink_transmit_fn transmit, void* transport, bool skip_gaps)
    : controller_(config) {
  const rrlink_firmware fw{this, &emulated_board::step_phase, &emulated_board::step_scalar, &emulated_board::command};
  if (rrlink_fw_init(&link_, rig_id.c_str(), fw, transmit, transport, skip_gaps ? 1 : 0) != 0)
    throw std::invalid_argument("--rig-id: " + bus::rig_id_expectation(rig_id));
}

void emulated_board::step_phase(void* self, const relayrig_phase_sensors_t* in, relayrig_phase_actuation_t* out) {
  auto* board = static_cast<emulated_board*>(self);
  relayrig::phase_sensors_t s{};
  s.utime = in->utime;
  s.step = in->step;
  s.retransmit = in->retransmit;
  std::copy(in->phase_current_a, in->phase_current_a + 3, s.phase_current_a);
  s.rotor_angle_rad = in->rotor_angle_rad;
  s.dc_link_v = in->dc_link_v;
  s.fault_flags = in->fault_flags;
  relayrig::phase_actuation_t a{};
  board->controller_.step_phase(s, a);
  out->utime = a.utime;
  out->answers_step = a.answers_step;
  out->command_kind = a.command_kind;
  std::copy(a.phase_voltage_v, a.phase_voltage_v + 3, out->phase_voltage_v);
  std::copy(a.duty, a.duty + 3, out->duty);
  out->inverter_enable = a.inverter_enable;
  out->active_short = a.active_short;
  board->send_record_if_ready();
}

void emulated_board::step_scalar(void* self, const relayrig_scalar_sensors_t* in, relayrig_scalar_actuation_t* out) {
  auto* board = static_cast<emulated_board*>(self);
  relayrig::scalar_sensors_t s{};
  s.utime = in->utime;
  s.step = in->step;
  s.retransmit = in->retransmit;
  s.y = in->y;
  s.fault_flags = in->fault_flags;
  relayrig::scalar_actuation_t a{};
  board->controller_.step_scalar(s, a);
  out->utime = a.utime;
  out->answers_step = a.answers_step;
  out->u = a.u;
  out->enable = a.enable;
  board->send_record_if_ready();
}

// The record block is sent before the step's answer, as rig ctrl does (firmware/service.cpp).
void emulated_board::send_record_if_ready() {
  if (!controller_.record_ready()) return;
  const relayrig::test_record_t& b = controller_.record_block();
  record_.utime = b.utime;
  record_.request_id = b.request_id;
  record_.first_step = b.first_step;
  record_.count = b.count;
  record_.last_block = b.last_block;
  record_.sample_time_s = b.sample_time_s;
  std::copy(b.relay_output, b.relay_output + 64, record_.relay_output);
  std::copy(b.relay_input, b.relay_input + 64, record_.relay_input);
  std::copy(b.loop_input, b.loop_input + 64, record_.loop_input);
  std::copy(b.loop_output, b.loop_output + 64, record_.loop_output);
  rrlink_fw_send_record(&link_, &record_);
  controller_.record_taken();
}

// Between steps (the link calls it for a CTRL_CMD, never inside a step): the firmware's command gate
// validates and latches it for the next step boundary; the acknowledgement goes out at once. Not
// real-time safe (validation composes its reason as a std::string), as on a board's background loop.
void emulated_board::command(void* self, const relayrig_ctrl_command_t* command) {
  auto* board = static_cast<emulated_board*>(self);
  relayrig::ctrl_ack_t ack{};
  board->controller_.command(to_cpp(*command), ack);
  if (!ack.accepted) {
    ++board->refused_;
    spdlog::warn("refused command {}: {}", command->request_id, ack.reason);
  }
  relayrig_ctrl_ack_t c{};
  c.utime = realtime::wall_utime();
  c.request_id = ack.request_id;
  c.accepted = ack.accepted;
  c.effective_step = ack.effective_step;
  c.applied = to_c(ack.applied);
  c.current_sample_time_s = ack.current_sample_time_s;
  c.speed_sample_time_s = ack.speed_sample_time_s;
  c.reason = const_cast<char*>(ack.reason.c_str());  // copied (and cut at RRLINK_MAX_REASON) by the link
  rrlink_fw_send_ack(&board->link_, &c);
}

}  // namespace relayrig::fwlink
