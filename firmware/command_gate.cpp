#include "firmware/command_gate.hpp"

namespace relayrig::firmware {

command_gate::command_gate(const controller_config& config)
    : cfg_(config), in_force_(initial_command()) {}

void command_gate::fill_common(const ctrl_command_t& cmd, ctrl_ack_t& ack) const {
  ack.request_id = cmd.request_id;
  ack.current_sample_time_s = cfg_.current_sample_time_s;
  ack.speed_sample_time_s = cfg_.current_sample_time_s * cfg_.speed_loop_divider;
  for (std::size_t k = 0; k < 3; ++k) ack.current_offset_a[k] = calibration_.current_offset_a[k];
  ack.angle_offset_rad = calibration_.angle_offset_rad;
}

command_gate::verdict command_gate::take(const ctrl_command_t& cmd, ctrl_ack_t& ack) {
  if (have_last_ack_ && cmd.request_id == last_ack_.request_id) {
    // A repeated command (the sender missed our acknowledgement): answer again,
    // apply nothing a second time.
    ack = last_ack_;
    return verdict::repeat;
  }
  if (have_in_flight_ && cmd.request_id == in_flight_) return verdict::in_flight;
  if (superseded(cmd.request_id)) {
    // Refused, and not cached: the answer to the command in force stays the one its renewals get.
    fill_common(cmd, ack);
    ack.accepted = 0;
    ack.reason = "request_id: " + std::to_string(cmd.request_id) + " was replaced by request " +
                 std::to_string(last_ack_.request_id) + "; a replaced command never re-arms (send a new request_id)";
    ack.effective_step = 0;
    ack.applied = in_force_;
    return verdict::answer;
  }
  const std::string reason = validate(cmd, cfg_);
  if (reason.empty()) {
    in_flight_ = cmd.request_id;
    have_in_flight_ = true;
    return verdict::hand_on;
  }
  fill_common(cmd, ack);
  ack.accepted = 0;
  ack.reason = reason;
  ack.effective_step = 0;
  ack.applied = in_force_;
  replace_last_ack(ack);
  return verdict::answer;
}

void command_gate::accepted(const ctrl_command_t& cmd, std::int64_t effective_step, ctrl_ack_t& ack) {
  fill_common(cmd, ack);
  ack.accepted = 1;
  ack.reason.clear();
  ack.effective_step = effective_step;
  ack.applied = cmd;
  in_force_ = cmd;
  replace_last_ack(ack);
  if (have_in_flight_ && in_flight_ == cmd.request_id) have_in_flight_ = false;
}

bool command_gate::lapsed(std::int64_t request_id, std::int64_t effective_step, const std::string& reason,
                          ctrl_ack_t& ack) {
  if (!have_last_ack_ || last_ack_.request_id != request_id || !last_ack_.accepted) return false;
  in_force_.mode = ctrl_command_t::MODE_DISABLED;
  in_force_.record_samples = 0;
  ack = last_ack_;
  fill_common(ack.applied, ack);
  ack.request_id = request_id;
  ack.accepted = 0;
  ack.reason = reason;
  ack.effective_step = effective_step;
  ack.applied = in_force_;
  last_ack_ = ack;
  return true;
}

void command_gate::replace_last_ack(const ctrl_ack_t& ack) {
  if (have_last_ack_ && last_ack_.request_id != ack.request_id) {
    superseded_[superseded_count_ % kSuperseded] = last_ack_.request_id;
    ++superseded_count_;
  }
  last_ack_ = ack;
  have_last_ack_ = true;
}

bool command_gate::superseded(std::int64_t request_id) const {
  const std::size_t n = superseded_count_ < kSuperseded ? superseded_count_ : kSuperseded;
  for (std::size_t i = 0; i < n; ++i)
    if (superseded_[i] == request_id) return true;
  return false;
}

}  // namespace relayrig::firmware
