#include "firmware/service.hpp"

#include <array>
#include <chrono>
#include <cstdio>
#include <limits>
#include <thread>
#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "firmware/command_gate.hpp"
#include "realtime/clock.hpp"
#include "realtime/spsc_queue.hpp"

namespace relayrig::firmware {
namespace {

// What the controller did at a step boundary (real-time -> housekeeping): took
// a command, or ended one whose lease lapsed.
struct controller_event {
  ctrl_command_t command;        // taken (lapsed = false)
  std::int64_t request_id;       // of the command that lapsed (lapsed = true)
  std::int64_t effective_step;   // controller step from which it acts
  std::int64_t plant_step;       // plant step of the last sensors stepped
  bool lapsed;
};

const char* mode_name(std::int8_t mode) {
  switch (mode) {
    case ctrl_command_t::MODE_DISABLED: return "disabled";
    case ctrl_command_t::MODE_CLOSED_LOOP: return "closed loop";
    case ctrl_command_t::MODE_RELAY: return "relay";
    case ctrl_command_t::MODE_STEP: return "step";
  }
  return "?";
}

constexpr std::int64_t kNoDeadline = std::numeric_limits<std::int64_t>::max();

}  // namespace

service_summary run_service(const service_options& opt, const std::atomic<bool>& stop) {
  using namespace std::chrono;
  namespace ch = bus::channel_name;
  bus::lcm_bus lcm(opt.lcm_url);     // real-time thread: sensors, actuation, record
  bus::lcm_bus hk_lcm(opt.lcm_url);  // housekeeping thread: commands, acknowledgements, heartbeat
  controller ctrl(opt.firmware);
  service_summary summary;
  realtime::spsc_queue<ctrl_command_t, 16> to_controller;
  realtime::spsc_queue<controller_event, 16> from_controller;
  std::atomic<std::int64_t> steps{0};
  std::atomic<bool> rt_done{false};
  // [ns, monotonic] until when the armed command's lease runs; written by the
  // housekeeping thread (hand-on and renewals), read by the real-time one.
  std::atomic<std::int64_t> lease_deadline_ns{kNoDeadline};
  std::atomic<int> sensors_kind{0};  // 0 none yet, 1 scalar (SENSORS1), 2 phase (SENSORS)
  auto lease_ns = [&](const ctrl_command_t& c) {
    return static_cast<std::int64_t>((c.lease_s > 0 ? c.lease_s : opt.lease_s) * 1e9);
  };

  // ---- housekeeping thread -------------------------------------------------
  command_gate gate(opt.firmware);
  const std::string ack_channel = bus::channel(opt.rig_id, ch::kCtrlAck);
  std::int64_t hk_commands = 0, hk_refused = 0;
  std::string state = "disabled";  // for the heartbeat: the mode in force, or why it ended
  hk_lcm.subscribe<ctrl_command_t>(
      bus::channel(opt.rig_id, ch::kCtrlCommand), [&](const ctrl_command_t& cmd, const bus::message_info&) {
        ++hk_commands;
        ctrl_ack_t ack{};
        switch (gate.take(cmd, ack)) {
          case command_gate::verdict::hand_on: {
            // The lease runs from the hand-on, set before the real-time thread can take it.
            const std::int64_t before = lease_deadline_ns.load(std::memory_order_relaxed);
            lease_deadline_ns.store(cmd.mode == ctrl_command_t::MODE_DISABLED
                                        ? kNoDeadline
                                        : realtime::monotonic_ns() + lease_ns(cmd),
                                    std::memory_order_release);
            if (to_controller.push(cmd)) return;  // answered once the controller has taken it
            lease_deadline_ns.store(before, std::memory_order_release);
            ack.request_id = cmd.request_id;
            ack.reason = "request_id: the controller's command queue is full; re-send";
            break;
          }
          case command_gate::verdict::in_flight: return;
          case command_gate::verdict::repeat:
            // A re-sent command in force renews its lease (the keep-alive).
            if (ack.accepted && ack.applied.mode != ctrl_command_t::MODE_DISABLED)
              lease_deadline_ns.store(realtime::monotonic_ns() + lease_ns(ack.applied), std::memory_order_release);
            ack.utime = realtime::wall_utime();
            hk_lcm.publish(ack_channel, ack);
            return;
          case command_gate::verdict::answer: break;
        }
        if (!ack.accepted) {
          ++hk_refused;
          spdlog::warn("refused command {}: {}", cmd.request_id, ack.reason);
        }
        ack.utime = realtime::wall_utime();
        hk_lcm.publish(ack_channel, ack);
      });
  // Acknowledges what the controller took (housekeeping side).
  auto acknowledge_taken = [&] {
    controller_event e;
    while (from_controller.pop(e)) {
      ctrl_ack_t ack{};
      if (!e.lapsed) {
        gate.accepted(e.command, e.effective_step, ack);
        state = std::string(mode_name(e.command.mode)) + " (request " + std::to_string(e.command.request_id) + ")";
      } else {
        const std::string reason = "lease: not renewed within its lease; the controller disarmed (MODE_DISABLED) at "
                                   "plant step " + std::to_string(e.plant_step);
        state = "disarmed: request " + std::to_string(e.request_id) + " " + reason;
        spdlog::warn("request {}: {}", e.request_id, reason);
        if (!gate.lapsed(e.request_id, e.effective_step, reason, ack)) continue;
      }
      ack.utime = realtime::wall_utime();
      hk_lcm.publish(ack_channel, ack);
    }
  };
  auto heartbeat_state = [&] {
    const int kind = sensors_kind.load(std::memory_order_relaxed);
    if (kind == 0) return "waiting for sensors; " + state;
    return std::string(kind == 1 ? "stepping scalar" : "stepping phase") + "; " + state;
  };
  std::thread housekeeping([&] {
    bus::heartbeat_publisher heartbeat(hk_lcm, opt.rig_id, "ctrl");
    std::int64_t reported_rejections = 0;
    auto last_log = steady_clock::now();
    while (!rt_done.load(std::memory_order_acquire)) {
      hk_lcm.wait(milliseconds(2));
      acknowledge_taken();
      heartbeat.poll(heartbeat_state());
      const auto now = steady_clock::now();
      if (now - last_log > seconds(1) && hk_lcm.total_rejections().total() != reported_rejections) {
        last_log = now;
        std::string channel, kind;
        const auto rejected = hk_lcm.take_rejections(&channel, &kind);
        reported_rejections += rejected.total();
        spdlog::warn("rejected {} message(s), last on {}: {}", rejected.total(), channel, kind);
      }
    }
  });

  // ---- real-time thread (this one) -----------------------------------------
  const std::string record_channel = bus::channel(opt.rig_id, ch::kTestRecord);
  std::array<std::uint8_t, 4096> record_buffer{};
  auto publish_record = [&] {
    // Real-time safe: fixed buffer, fixed-size type.
    if (!ctrl.record_ready()) return;
    const int n = bus::encode(ctrl.record_block(), record_buffer);
    if (n > 0) lcm.publish_raw(record_channel.c_str(), record_buffer.data(), n);
    ctrl.record_taken();
    ++summary.record_blocks;
  };
  // Commands are latched at a step boundary: before every step, and after every
  // wait when no sensors come.
  auto latch_commands = [&] {
    ctrl_command_t cmd;
    while (to_controller.pop(cmd)) from_controller.push({cmd, cmd.request_id, ctrl.accept(cmd), ctrl.last_step(), false});
    // The lease: an armed mode whose renewal is overdue ends here, at a step boundary.
    if (ctrl.armed() && realtime::monotonic_ns() > lease_deadline_ns.load(std::memory_order_acquire)) {
      const std::int64_t request = ctrl.lapse();
      ++summary.lease_lapses;
      from_controller.push({ctrl_command_t{}, request, ctrl.steps(), ctrl.last_step(), true});
    }
  };
  auto scalar_step = [&](const scalar_sensors_t& s, scalar_actuation_t& a) {
    latch_commands();
    sensors_kind.store(1, std::memory_order_relaxed);
    ctrl.step_scalar(s, a);
    publish_record();
    steps.store(ctrl.steps(), std::memory_order_relaxed);
  };
  auto phase_step = [&](const phase_sensors_t& s, phase_actuation_t& a) {
    latch_commands();
    sensors_kind.store(2, std::memory_order_relaxed);
    ctrl.step_phase(s, a);
    publish_record();
    steps.store(ctrl.steps(), std::memory_order_relaxed);
  };
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, decltype(scalar_step)> scalar_link(
      lcm, bus::channel(opt.rig_id, ch::kScalarSensors), bus::channel(opt.rig_id, ch::kScalarActuation), scalar_step);
  bus::lockstep_controller_link<phase_sensors_t, phase_actuation_t, decltype(phase_step)> phase_link(
      lcm, bus::channel(opt.rig_id, ch::kSensors), bus::channel(opt.rig_id, ch::kActuation), phase_step);
  if (opt.realtime_plant) {
    scalar_link.set_gap_policy(bus::gap_policy::skip_to_newest);
    phase_link.set_gap_policy(bus::gap_policy::skip_to_newest);
  }

  auto last_sensor = steady_clock::now();
  std::int64_t last_steps = 0;
  for (;;) {
    // The one wait of the real-time thread, bounded; 5 ms also bounds how long
    // a command waits for its step boundary while no sensors come.
    lcm.wait(milliseconds(5));
    latch_commands();
    const std::int64_t n = ctrl.steps();
    const auto now = steady_clock::now();
    if (n != last_steps) last_sensor = now, last_steps = n;
    if (stop.load(std::memory_order_relaxed)) break;
    if (opt.max_steps > 0 && n >= opt.max_steps) break;
    if (opt.idle_exit_s > 0 && n > 0 && duration<double>(now - last_sensor).count() > opt.idle_exit_s) break;
  }
  rt_done.store(true, std::memory_order_release);
  housekeeping.join();
  acknowledge_taken();  // what was taken after the housekeeping thread's last look
  summary.steps = ctrl.steps();
  summary.resent = scalar_link.stats().resent + phase_link.stats().resent;
  summary.ahead = scalar_link.stats().ahead + phase_link.stats().ahead;
  summary.commands = hk_commands;
  summary.refused = hk_refused;
  summary.rejected_messages = lcm.total_rejections().total() + hk_lcm.total_rejections().total();
  return summary;
}

}  // namespace relayrig::firmware
