#pragma once
// The controller's answer to ctrl_command_t, outside the real-time step
// (docs/lcm-contract.md, "Commands"): a repeated request_id gets the cached
// acknowledgement again and is applied only once; a request_id that another
// command has replaced (a late lease renewal of a stopped test, from this
// orchestrator or another) is refused and never re-arms; an invalid command is refused
// with "<field>: <what was expected>"; a valid one is handed to
// controller::accept() (real-time safe, at a step boundary), and its
// acknowledgement is composed once the controller has taken it. Not real-time
// safe (validation builds strings): the controller service runs it on its
// housekeeping thread.
#include <array>
#include <cstdint>
#include <string>

#include "firmware/config.hpp"
#include "relayrig/ctrl_ack_t.hpp"

namespace relayrig::firmware {

class command_gate {
 public:
  explicit command_gate(const controller_config& config);

  enum class verdict {
    hand_on,    // new and valid: give it to controller::accept(), then call accepted()
    answer,     // `ack` holds the answer to publish (a refusal)
    repeat,     // a repeated request_id: `ack` holds the cached answer; an accepted one renews its lease
    in_flight,  // a repeat of a command handed on but not yet accepted: its answer is coming
  };
  verdict take(const ctrl_command_t& cmd, ctrl_ack_t& ack);

  // The controller's sensor calibration, which every acknowledgement from now on
  // reports (contract 5): set before accepted() and lapsed() with what the
  // controller had in force when it took the command.
  void calibration_in_force(const sensor_calibration& c) { calibration_ = c; }

  // The acknowledgement of `cmd`, accepted by the controller from `effective_step`.
  void accepted(const ctrl_command_t& cmd, std::int64_t effective_step, ctrl_ack_t& ack);

  // The lease of `request_id` lapsed and the controller disarmed from
  // `effective_step` (docs/lcm-contract.md, "Lease"): `ack` refuses it with
  // `reason` and shows MODE_DISABLED in force. It becomes the cached answer, so
  // a late renewal is answered with it and never re-arms. Ignored (false) if
  // another command has been acknowledged since.
  bool lapsed(std::int64_t request_id, std::int64_t effective_step, const std::string& reason, ctrl_ack_t& ack);

 private:
  void fill_common(const ctrl_command_t& cmd, ctrl_ack_t& ack) const;

  controller_config cfg_;
  ctrl_command_t in_force_;     // the settings after the last accepted command
  sensor_calibration calibration_;
  ctrl_ack_t last_ack_{};       // answer to the last command, re-sent for a repeated request_id
  bool have_last_ack_ = false;
  std::int64_t in_flight_ = 0;  // request_id handed on and not yet accepted (0 = none)
  bool have_in_flight_ = false;
  // Request ids whose answer was replaced by a later command's, newest kSuperseded
  // of them (a ring). Request ids are random per campaign (rig/campaign.cpp), so a
  // new command does not collide with them.
  static constexpr std::size_t kSuperseded = 32;
  std::array<std::int64_t, kSuperseded> superseded_{};
  std::size_t superseded_count_ = 0;
  void replace_last_ack(const ctrl_ack_t& ack);
  bool superseded(std::int64_t request_id) const;
};

}  // namespace relayrig::firmware
