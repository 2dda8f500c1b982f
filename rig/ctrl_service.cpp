#include "rig/ctrl_service.hpp"

#include <array>
#include <chrono>
#include <cstdio>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"

namespace relayrig::rig {
namespace {
std::int64_t wall_utime() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}
}  // namespace

ctrl_service_summary run_ctrl_service(const ctrl_service_options& opt, const std::atomic<bool>& stop) {
  using namespace std::chrono;
  namespace ch = bus::channel_name;
  bus::lcm_bus lcm(opt.lcm_url);
  firmware::controller ctrl(opt.firmware);
  ctrl_service_summary summary;

  const std::string record_channel = bus::channel(opt.rig_id, ch::kTestRecord);
  const std::string ack_channel = bus::channel(opt.rig_id, ch::kCtrlAck);
  std::array<std::uint8_t, 4096> record_buffer{};
  auto publish_record = [&] {
    // Real-time safe: fixed buffer, fixed-size type.
    if (!ctrl.record_ready()) return;
    const int n = bus::encode(ctrl.record_block(), record_buffer);
    if (n > 0) lcm.publish_raw(record_channel.c_str(), record_buffer.data(), n);
    ctrl.record_taken();
    ++summary.record_blocks;
  };

  auto scalar_step = [&](const scalar_sensors_t& s, scalar_actuation_t& a) {
    ctrl.step_scalar(s, a);
    publish_record();
  };
  auto phase_step = [&](const phase_sensors_t& s, phase_actuation_t& a) {
    ctrl.step_phase(s, a);
    publish_record();
  };
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, decltype(scalar_step)> scalar_link(
      lcm, bus::channel(opt.rig_id, ch::kScalarSensors), bus::channel(opt.rig_id, ch::kScalarActuation), scalar_step);
  bus::lockstep_controller_link<phase_sensors_t, phase_actuation_t, decltype(phase_step)> phase_link(
      lcm, bus::channel(opt.rig_id, ch::kSensors), bus::channel(opt.rig_id, ch::kActuation), phase_step);

  if (opt.realtime_plant) {
    scalar_link.set_gap_policy(bus::gap_policy::skip_to_newest);
    phase_link.set_gap_policy(bus::gap_policy::skip_to_newest);
  }
  lcm.subscribe<ctrl_command_t>(bus::channel(opt.rig_id, ch::kCtrlCommand),
                                [&](const ctrl_command_t& cmd, const bus::message_info&) {
                                  ctrl_ack_t ack{};
                                  ctrl.command(cmd, ack);
                                  ack.utime = wall_utime();
                                  ++summary.commands;
                                  if (!ack.accepted) {
                                    ++summary.refused;
                                    std::fprintf(stderr, "rig ctrl: refused command %lld: %s\n",
                                                 static_cast<long long>(cmd.request_id), ack.reason.c_str());
                                  }
                                  lcm.publish(ack_channel, ack);
                                });

  bus::heartbeat_publisher heartbeat(lcm, opt.rig_id, "ctrl");
  auto last_sensor = steady_clock::now();
  auto last_housekeeping = steady_clock::time_point{};
  std::int64_t last_steps = 0;
  for (;;) {
    lcm.wait(milliseconds(20));
    const std::int64_t steps = ctrl.steps();
    const auto now = steady_clock::now();
    if (steps != last_steps) last_sensor = now, last_steps = steps;
    if (now - last_housekeeping > milliseconds(100)) {
      // Non-real-time housekeeping between steps, at a low rate.
      last_housekeeping = now;
      heartbeat.poll(steps == 0 ? "waiting for sensors" : "stepping");
      if (lcm.total_rejections().total() != summary.rejected_messages) {
        std::string channel, kind;
        const auto rejected = lcm.take_rejections(&channel, &kind);
        summary.rejected_messages += rejected.total();
        std::fprintf(stderr, "rig ctrl: rejected %lld message(s), last on %s: %s\n",
                     static_cast<long long>(rejected.total()), channel.c_str(), kind.c_str());
      }
    }
    if (stop.load()) break;
    if (opt.max_steps > 0 && steps >= opt.max_steps) break;
    if (opt.idle_exit_s > 0 && steps > 0 && duration<double>(now - last_sensor).count() > opt.idle_exit_s) break;
  }
  summary.steps = ctrl.steps();
  summary.resent = scalar_link.stats().resent + phase_link.stats().resent;
  summary.ahead = scalar_link.stats().ahead + phase_link.stats().ahead;
  return summary;
}

}  // namespace relayrig::rig
