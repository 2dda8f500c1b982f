#include "firmware/service.hpp"

#include <array>
#include <chrono>
#include <cstdio>
#include <limits>
#include <optional>
#include <pthread.h>
#include <thread>

#include <spdlog/spdlog.h>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "bus/udp_bus.hpp"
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
  sensor_calibration calibration;  // in force when it was taken (its acknowledgement reports it)
};

constexpr std::int64_t kNoDeadline = std::numeric_limits<std::int64_t>::max();
// [ns] Without sensors for this long the UDP transport stops busy-polling and
// waits (bounded) instead: an idle controller does not hold a core.
constexpr std::int64_t kBusyPollIdleNs = 200'000'000;
// [ns] While stepping, the UDP transport busy-polls from this long before the
// next sensors are due: it covers the timer's wake-up latency here (~10 us at
// p99 with 1 us timer slack, docs/realtime.md) and the plant's own lateness.
constexpr std::int64_t kBusyPollGuardNs = 30'000;

}  // namespace

struct controller_service::impl {
  impl(const service_options& o, const std::atomic<bool>& stop)
      : opt(o), stop_(stop), hk_lcm(o.lcm_url), ctrl(o.firmware), gate(o.firmware),
        ack_channel(bus::channel(o.rig_id, bus::channel_name::kCtrlAck)),
        record_channel(bus::channel(o.rig_id, bus::channel_name::kTestRecord)) {
    if ((o.realtime_plant ? o.rt_transport : o.lockstep_transport) == "udp" && bus::udp_bus::supports(o.lcm_url)) {
      udp.emplace(o.lcm_url, 50, bus::kRealtimePortOffset);
      udp_links.emplace(*udp, *this);
    } else {
      lcm.emplace(bus::realtime_channels_url(o.lcm_url));
      lcm_links.emplace(*lcm, *this);
    }
    summary_.transport = udp ? "udp" : "lcm";
    hk_lcm.subscribe<ctrl_command_t>(bus::channel(o.rig_id, bus::channel_name::kCtrlCommand),
                                     [this](const ctrl_command_t& cmd, const bus::message_info&) { on_command(cmd); });
  }

  // ---- housekeeping thread -------------------------------------------------

  std::int64_t lease_ns(const ctrl_command_t& c) const {
    return static_cast<std::int64_t>((c.lease_s > 0 ? c.lease_s : opt.lease_s) * 1e9);
  }

  void on_command(const ctrl_command_t& received) {
    ++hk_commands;
    // The trailer authenticated this message (bus/auth.hpp); it is not a setting, and
    // the acknowledgement's `applied` copy carries none.
    ctrl_command_t cmd = received;
    cmd.auth = {};
    ctrl_ack_t ack{};
    switch (gate.take(cmd, ack)) {
      case command_gate::verdict::hand_on: {
        // The lease runs from the hand-on, set before the real-time thread can take it.
        const std::int64_t before = lease_deadline_ns.load(std::memory_order_relaxed);
        lease_deadline_ns.store(
            cmd.mode == ctrl_command_t::MODE_DISABLED ? kNoDeadline : realtime::monotonic_ns() + lease_ns(cmd),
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
  }

  // Acknowledges what the controller took (housekeeping side).
  void acknowledge_taken() {
    controller_event e;
    while (from_controller.pop(e)) {
      ctrl_ack_t ack{};
      gate.calibration_in_force(e.calibration);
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
  }

  std::string heartbeat_state() const {
    const int kind = sensors_kind.load(std::memory_order_relaxed);
    std::string s = kind == 0 ? "waiting for sensors; " + state
                              : std::string(kind == 1 ? "stepping scalar" : "stepping phase") + "; " + state;
    // With a bus key, the commands it refused (docs/security.md, "The bus").
    if (const auto r = hk_lcm.auth_refused(); r.total() > 0) s += "; " + bus::auth_refusal_text(r);
    return s;
  }

  void housekeeping_loop() {
    using namespace std::chrono;
    pthread_setname_np(pthread_self(), kHousekeepingThreadName);  // as top -H and /proc show it
    bus::heartbeat_publisher heartbeat(hk_lcm, opt.rig_id, "ctrl");
    heartbeat.set_firmware_id(announced_firmware_id(opt));
    while (!rt_done.load(std::memory_order_acquire)) {
      hk_lcm.wait(milliseconds(2));
      acknowledge_taken();
      publish_records();
      heartbeat.poll(heartbeat_state());
      if (const std::string report = hk_lcm.rejections_report(); !report.empty()) spdlog::warn("{}", report);
    }
  }

  void start_housekeeping() {
    rt_done.store(false, std::memory_order_release);
    housekeeping = std::thread([this] { housekeeping_loop(); });
  }

  void stop_housekeeping() {
    if (!housekeeping.joinable()) return;
    rt_done.store(true, std::memory_order_release);
    housekeeping.join();
    acknowledge_taken();  // what was taken after the housekeeping thread's last look
    publish_records();
  }

  // ---- real-time thread ----------------------------------------------------

  // The test record goes to the orchestrator on the bus's own port, which the
  // real-time thread's transport does not send to (it carries the plant's
  // channels on port + 1): encoded here, published by the housekeeping thread.
  // Real-time safe: fixed buffers, a wait-free queue; a full queue drops the
  // block (counted; the campaign sees the gap and repeats the test).
  void publish_record() {
    if (!ctrl.record_ready()) return;
    record_packet_.size = bus::encode(ctrl.record_block(), record_packet_.bytes);
    if (record_packet_.size > 0) {
      if (records_out.push(record_packet_))
        ++summary_.record_blocks;
      else
        ++summary_.record_blocks_dropped;
    }
    ctrl.record_taken();
  }

  // Housekeeping: publishes the record blocks the real-time thread encoded.
  void publish_records() {
    // Signed here with a bus key (bus/auth.hpp), off the real-time thread.
    while (records_out.pop(record_out_))
      hk_lcm.publish_encoded<test_record_t>(record_channel.c_str(), record_out_.bytes.data(), record_out_.size);
  }

  // Commands are latched at a step boundary: before every step, and after every
  // wait when no sensors come.
  void latch_commands() {
    ctrl_command_t cmd;
    while (to_controller.pop(cmd))
      from_controller.push({cmd, cmd.request_id, ctrl.accept(cmd), ctrl.last_step(), false, ctrl.calibration()});
    // The lease: an armed mode whose renewal is overdue ends here, at a step boundary.
    if (ctrl.armed() && realtime::monotonic_ns() > lease_deadline_ns.load(std::memory_order_acquire)) {
      const std::int64_t request = ctrl.lapse();
      ++summary_.lease_lapses;
      from_controller.push({ctrl_command_t{}, request, ctrl.steps(), ctrl.last_step(), true, ctrl.calibration()});
    }
  }

  // The plant sends sensors k at its absolute deadline t0 + k T: the earliest
  // arrival relative to k (min over steps of arrival - k T) tracks t0 plus the
  // transport's floor, and late arrivals do not move it, so the next wake-up
  // (next_sensors_due_ns) follows the plant's schedule, not the last arrival's
  // lateness. It creeps later by 1 ns a step (a clock drift is followed) and
  // re-anchors when arrivals are later by more than 1 ms (a plant restarted
  // with a new t0; an arrival on time moves it back at once).
  void note_arrival(std::int64_t step) {
    const std::int64_t now = realtime::monotonic_ns();
    last_sensor_step = step;
    const std::int64_t offset = now - step * period_ns;
    if (!have_schedule || offset < schedule_ns || offset - schedule_ns > 1'000'000)
      schedule_ns = offset, have_schedule = true;
    else
      ++schedule_ns;
  }
  std::int64_t next_sensors_due_ns() const { return schedule_ns + (last_sensor_step + 1) * period_ns; }

  void step(const scalar_sensors_t& s, scalar_actuation_t& a) {
    note_arrival(s.step);
    latch_commands();
    sensors_kind.store(1, std::memory_order_relaxed);
    ctrl.step_scalar(s, a);
    publish_record();
  }
  void step(const phase_sensors_t& s, phase_actuation_t& a) {
    note_arrival(s.step);
    latch_commands();
    sensors_kind.store(2, std::memory_order_relaxed);
    ctrl.step_phase(s, a);
    publish_record();
  }

  // The lockstep links' step function: the controller step of this service.
  struct stepper {
    impl* self;
    template <class Sensors, class Actuation>
    void operator()(const Sensors& s, Actuation& a) const {
      self->step(s, a);
    }
  };

  template <class Bus>
  struct links {
    links(Bus& b, impl& self)
        : scalar(b, bus::channel(self.opt.rig_id, bus::channel_name::kScalarSensors),
                 bus::channel(self.opt.rig_id, bus::channel_name::kScalarActuation), stepper{&self}),
          phase(b, bus::channel(self.opt.rig_id, bus::channel_name::kSensors),
                bus::channel(self.opt.rig_id, bus::channel_name::kActuation), stepper{&self}) {
      if (self.opt.realtime_plant) {
        scalar.set_gap_policy(bus::gap_policy::skip_to_newest);
        phase.set_gap_policy(bus::gap_policy::skip_to_newest);
      }
    }
    bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, stepper, Bus> scalar;
    bus::lockstep_controller_link<phase_sensors_t, phase_actuation_t, stepper, Bus> phase;
  };

  bool loop_body() {
    using namespace std::chrono;
    // The one wait of the real-time thread, bounded; 5 ms also bounds how long
    // a command waits for its step boundary while no sensors come. On the UDP
    // transport, with rt_poll "spin", it is a busy-poll while the plant steps
    // (a blocked receiver on a CPU of its own wakes tens of microseconds late
    // here: docs/realtime.md); "block" waits in ppoll, woken by the plant's send.
    if (udp && !opt.realtime_plant) {
      udp->wait(milliseconds(5));  // lockstep: the next sensors follow this answer, not a schedule
    } else if (udp) {
      const bool stepping = ctrl.steps() > 0 && realtime::monotonic_ns() - last_sensor_ns < kBusyPollIdleNs;
      if (stepping && spin_for_sensors) {
        // The plant sends at absolute deadlines, one period apart: sleep to a
        // guard before the next sensors are due on its schedule (the core is
        // free meanwhile, and a thread that sleeps is scheduled at once when it
        // wakes), then busy-poll.
        realtime::sleep_until(next_sensors_due_ns() - kBusyPollGuardNs);
        udp->spin(milliseconds(5));
      } else {
        udp->wait(milliseconds(5));
      }
    } else {
      lcm->wait(milliseconds(5));
    }
    latch_commands();
    const std::int64_t n = ctrl.steps();
    const std::int64_t now = realtime::monotonic_ns();
    if (n != last_steps) last_sensor_ns = now, last_steps = n;
    if (stop_.load(std::memory_order_relaxed)) return false;
    if (opt.max_steps > 0 && n >= opt.max_steps) return false;
    if (opt.idle_exit_s > 0 && n > 0 && static_cast<double>(now - last_sensor_ns) * 1e-9 > opt.idle_exit_s)
      return false;
    return true;
  }

  service_summary run() {
    // The housekeeping thread first: a thread inherits its creator's policy and
    // CPU, and it must not take the real-time thread's SCHED_FIFO or its CPU.
    start_housekeeping();
    if (opt.realtime_plant) summary_.rt = realtime::apply_to_this_thread(opt.rt);
    if (const auto w = summary_.rt.warnings(); !w.empty()) spdlog::warn("{}", w);
    last_sensor_ns = realtime::monotonic_ns();
    while (loop_body()) {
    }
    stop_housekeeping();
    return summary();
  }

  template <class L>
  static void add_link_stats(service_summary& s, const L& l) {
    s.resent += l.scalar.stats().resent + l.phase.stats().resent;
    s.ahead += l.scalar.stats().ahead + l.phase.stats().ahead;
  }

  service_summary summary() const {
    service_summary s = summary_;
    s.steps = ctrl.steps();
    if (lcm_links) add_link_stats(s, *lcm_links);
    if (udp_links) add_link_stats(s, *udp_links);
    s.commands = hk_commands;
    s.refused = hk_refused;
    s.rejected_messages = (lcm ? lcm->total_rejections().total() : udp->total_rejections().total()) +
                          hk_lcm.total_rejections().total();
    s.bus_key = hk_lcm.key() != nullptr;
    s.auth_refused = hk_lcm.auth_refused();
    return s;
  }

  service_options opt;
  const bool spin_for_sensors = opt.rt_poll == "spin";  // rt_poll, read once: the loop compares no strings
  const std::atomic<bool>& stop_;
  bus::lcm_bus hk_lcm;  // housekeeping thread: commands, acknowledgements, heartbeat
  // Real-time thread: sensors, actuation, record, on one of the two.
  std::optional<bus::lcm_bus> lcm;
  std::optional<bus::udp_bus> udp;
  controller ctrl;
  service_summary summary_;
  realtime::spsc_queue<ctrl_command_t, 16> to_controller;
  realtime::spsc_queue<controller_event, 16> from_controller;
  std::atomic<bool> rt_done{false};
  // [ns, monotonic] until when the armed command's lease runs; written by the
  // housekeeping thread (hand-on and renewals), read by the real-time one.
  std::atomic<std::int64_t> lease_deadline_ns{kNoDeadline};
  std::atomic<int> sensors_kind{0};  // 0 none yet, 1 scalar (SENSORS1), 2 phase (SENSORS)
  std::thread housekeeping;

  // Housekeeping thread only.
  command_gate gate;
  std::string ack_channel;
  std::int64_t hk_commands = 0, hk_refused = 0;
  std::string state = "disabled";  // for the heartbeat: the mode in force, or why it ended

  // Real-time thread only.
  std::string record_channel;
  struct record_packet {
    int size = 0;
    std::array<std::uint8_t, 4096> bytes{};
  };
  record_packet record_packet_{}, record_out_{};         // real-time side, housekeeping side
  realtime::spsc_queue<record_packet, 32> records_out;  // encoded blocks, real-time -> housekeeping
  std::int64_t last_sensor_ns = 0, last_steps = 0;
  std::int64_t last_sensor_step = 0;  // their step index k
  std::int64_t schedule_ns = 0;       // [ns, monotonic] the plant's t0 plus the transport's floor (note_arrival)
  bool have_schedule = false;
  std::int64_t period_ns = static_cast<std::int64_t>(opt.firmware.current_sample_time_s * 1e9);
  std::optional<links<bus::lcm_bus>> lcm_links;
  std::optional<links<bus::udp_bus>> udp_links;
};

controller_service::controller_service(const service_options& options, const std::atomic<bool>& stop)
    : impl_(std::make_unique<impl>(options, stop)) {}
controller_service::~controller_service() { impl_->stop_housekeeping(); }
service_summary controller_service::run() { return impl_->run(); }
void controller_service::start_housekeeping() { impl_->start_housekeeping(); }
void controller_service::stop_housekeeping() { impl_->stop_housekeeping(); }
bool controller_service::loop_body() { return impl_->loop_body(); }
service_summary controller_service::summary() const { return impl_->summary(); }
bool controller_service::on_udp() const { return impl_->udp.has_value(); }

std::string announced_firmware_id(const service_options& options) {
  if (!options.firmware_id.empty()) return options.firmware_id;
  const firmware_defect d = options.firmware.defect;
  return default_firmware_id() + (d == firmware_defect::none ? "" : "+defect-" + firmware_defect_name(d));
}

service_summary run_service(const service_options& options, const std::atomic<bool>& stop) {
  controller_service service(options, stop);
  return service.run();
}

}  // namespace relayrig::firmware
