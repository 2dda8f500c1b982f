#include "plantsim/run.hpp"

#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>
#include <ostream>
#include <string>
#include <thread>
#include <type_traits>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "bus/codec.hpp"
#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "bus/udp_bus.hpp"
#include "plantsim/executive.hpp"
#include "realtime/clock.hpp"
#include "realtime/spsc_queue.hpp"
#include "realtime/thread_setup.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"

namespace relayrig::plantsim {
namespace {

using realtime::monotonic_ns;
using realtime::wall_utime;

/// Durations (lateness of period starts, execution times), 1 us bins up to
/// 20 ms (fixed storage: no allocation in the loop).
struct duration_histogram {
  static constexpr int kBins = 20000;
  std::array<std::int64_t, kBins + 1> bins{};
  std::int64_t count = 0;
  std::int64_t max_ns = 0;
  std::int64_t min_ns = 0;
  void add(std::int64_t ns) {
    if (ns < 0) ns = 0;
    min_ns = count == 0 ? ns : std::min(min_ns, ns);
    max_ns = std::max(max_ns, ns);
    ++count;
    ++bins[static_cast<std::size_t>(std::min<std::int64_t>(ns / 1000, kBins))];
  }
  double quantile_us(double q) const {
    if (count == 0) return 0;
    const auto target = static_cast<std::int64_t>(std::ceil(q * static_cast<double>(count)));
    std::int64_t acc = 0;
    for (int i = 0; i <= kBins; ++i) {
      acc += bins[static_cast<std::size_t>(i)];
      if (acc >= target) return i;  // lower edge of the bin [us]
    }
    return kBins;
  }
};

/// The counts a realtime verdict judges (plain data: the real-time thread
/// keeps them, the housekeeping thread and the summary judge them).
struct realtime_tally {
  std::int64_t judged = 0;               // periods judged (after the allowance; skipped ones included)
  std::int64_t lateness_samples = 0;     // judged period starts measured
  std::int64_t lateness_over_limit = 0;  // of which later than the contract's p99 limit
  std::int64_t missed = 0;               // judged periods that started a whole period late, or were skipped
  std::int64_t late_commands = 0;        // judged periods that began without their command
  std::int64_t max_consecutive_overruns = 0;

  double pct(std::int64_t n) const {
    return judged > 0 ? 100.0 * static_cast<double>(n) / static_cast<double>(judged) : 0.0;
  }

  /// The clauses of `k` these counts break, each with its figure and limit;
  /// empty when the contract is met. The one rule of the verdict, for the
  /// status while the run goes on and for the summary at its end. Lateness:
  /// p99 <= limit exactly when no more than count - ceil(0.99 count) period
  /// starts are later than the limit (the quantile of duration_histogram);
  /// `p99_us` (< 0 while the run goes on) only words the clause. Not
  /// real-time (builds strings).
  std::vector<std::string> violations(const realtime_contract& k, double p99_us) const {
    std::vector<std::string> v;
    char text[160];
    const auto allowed_over =
        lateness_samples - static_cast<std::int64_t>(std::ceil(0.99 * static_cast<double>(lateness_samples)));
    if (lateness_over_limit > allowed_over) {
      if (p99_us >= 0)
        std::snprintf(text, sizeof text, "lateness p99 %.0f us > %.0f us", p99_us, k.lateness_p99_us_max);
      else
        std::snprintf(text, sizeof text, "lateness p99 > %.0f us (%lld of %lld period starts later)",
                      k.lateness_p99_us_max, static_cast<long long>(lateness_over_limit),
                      static_cast<long long>(lateness_samples));
      v.emplace_back(text);
    }
    if (pct(missed) > k.missed_deadlines_pct_max) {
      std::snprintf(text, sizeof text, "missed deadlines %.3f %% > %.3f %%", pct(missed), k.missed_deadlines_pct_max);
      v.emplace_back(text);
    }
    if (pct(late_commands) > k.late_commands_pct_max) {
      std::snprintf(text, sizeof text, "late commands %.3f %% > %.3f %%", pct(late_commands), k.late_commands_pct_max);
      v.emplace_back(text);
    }
    if (max_consecutive_overruns > k.consecutive_overruns_max) {
      std::snprintf(text, sizeof text, "%lld consecutive overruns > %d",
                    static_cast<long long>(max_consecutive_overruns), k.consecutive_overruns_max);
      v.emplace_back(text);
    }
    if (judged == 0) v.emplace_back("no period judged: the run ended within the start-up allowance");
    return v;
  }
};

/// What the real-time loop tells the housekeeping thread: a snapshot of the
/// plant at a step boundary (plain data, copied through a wait-free queue).
struct plant_report {
  std::int64_t step = 0;
  double time_s = 0.0;                // [s] plant time
  std::int32_t faults = 0;
  std::array<char, 160> trip_cause{};
  bool drive = false;                 // a drive plant (else first-order)
  bool load_connected = false;
  bool inverter_enabled = false;
  double speed_rad_s = 0.0;           // [rad/s] mechanical speed
  double inertia_kgm2 = 0.0;          // [kg m^2] total on the shaft now
  double friction_nms = 0.0;          // [N m s/rad] total viscous friction now
  std::int64_t last_request_id = 0;   // of the last scenario applied
  std::int64_t lockstep_timeouts = 0, retransmits = 0, watchdog_trips = 0, deadline_misses = 0;
  std::int64_t late_commands = 0, rejected_messages = 0;
  realtime_tally realtime{};          // realtime: the counts the verdict judges so far
  double lateness_p99_us = -1;        // realtime: the p99 once the loop has ended (-1 while it runs)
  bool urgent = false;                // faults changed or a scenario was applied: publish status now
  bool truth_changed = false;         // a scenario was applied or the shaft changed: publish the truth
  // The answer to scenario last_request_id: empty, or why it was refused (nothing of it applied).
  std::array<char, 240> scenario_refusal{};
  // The injected faults in force and when each became active (-1: not yet).
  std::int64_t faults_request_id = 0;
  int num_faults = 0;
  std::array<scenario_fault_t, bus::kMaxScenarioFaults> injected{};
  std::array<std::int64_t, bus::kMaxScenarioFaults> fault_active_step{};
};

/// A scenario on its way to the real-time thread, checked by the housekeeping
/// thread: a refused one (refusal not empty) is only answered, never applied.
struct scenario_entry {
  scenario_t scenario{};
  std::array<char, 240> refusal{};
};

/// The plant process: a real-time thread that only steps (the lockstep or
/// wall-clock loop, on its own LCM instance carrying nothing but sensors and
/// actuation), and a housekeeping thread on a second LCM instance that takes
/// scenario commands in and publishes status, heartbeat and ground truth. They
/// meet in two wait-free queues: scenarios in (applied at a step boundary),
/// reports out (~100 Hz and at every change). Nothing on the real-time thread
/// allocates, locks or logs.
}  // namespace

struct plant_process::impl {
  explicit impl(const run_options& o)
      : o_(o),
        hk_bus_(o.lcm_url),
        ex_(o.config, o.seed),
        heartbeat_(hk_bus_, o.rig_id, "plantsim"),
        status_channel_(bus::channel(o.rig_id, bus::channel_name::kPlantStatus)),
        truth_channel_(bus::channel(o.rig_id, bus::channel_name::kGroundTruth)) {
    hk_bus_.subscribe<scenario_t>(bus::channel(o.rig_id, bus::channel_name::kScenario),
                                  [this](const scenario_t& s, const bus::message_info&) { take_scenario(s); });
    status_.preset = o.config.name;
    status_.trip_cause.reserve(200);
    status_.scenario_refusal.reserve(240);
    status_.injected_faults.reserve(1200);
    status_.sample_time_s = o.config.sample_time_s;
    status_.realtime_violations.reserve(400);
    // The real-time channels: on a udpm bus, a socket of the loop's own
    // (bus/udp_bus.hpp) in realtime mode by default, and in lockstep when asked
    // (--lockstep-transport udp: the exchange's round trip is then the socket's,
    // not liblcm's); otherwise, and always on memq://, liblcm.
    const std::string& transport = o.realtime ? o.rt_transport : o.lockstep_transport;
    if (transport == "udp" && bus::udp_bus::supports(o.lcm_url))
      udp_.emplace(o.lcm_url, 50, bus::kRealtimePortOffset);
    else
      bus_.emplace(bus::realtime_channels_url(o.lcm_url));
  }

  void start_housekeeping() {
    const plant_report initial = report(true, true);
    rt_done_.store(false, std::memory_order_release);
    housekeeping_ = std::thread([this, initial] { housekeeping_loop(initial); });
  }

  void stop_housekeeping() {
    if (!housekeeping_.joinable()) return;
    rt_done_.store(true, std::memory_order_release);
    housekeeping_.join();
    // The last word after the loop, from this thread now that it is alone:
    // in realtime, the run's verdict.
    plant_report last = report(true, false);
    if (o_.realtime) last.lateness_p99_us = lateness_.quantile_us(0.99);
    publish_status(last);
  }

  int run(std::ostream& out) {
    start_housekeeping();
    const auto t0 = std::chrono::steady_clock::now();
    if (o_.realtime) {
      begin_realtime();
      while (!done()) realtime_period();
    } else {
      begin_lockstep();
      while (!done()) lockstep_step();
      end_lockstep();
    }
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    stop_housekeeping();
    out << summary(elapsed).dump(2) << "\n";
    return 0;
  }

  void begin_lockstep() {
    if (udp_)
      begin_lockstep_on(*udp_);
    else
      begin_lockstep_on(*bus_);
  }
  template <class Bus>
  void begin_lockstep_on(Bus& b) {
    namespace ch = bus::channel_name;
    if (ex_.scalar())
      begin(ls_.template emplace<lockstep_session<Bus, scalar_sensors_t, scalar_actuation_t>>(
          b, bus::channel(o_.rig_id, ch::kScalarSensors), bus::channel(o_.rig_id, ch::kScalarActuation),
          lockstep_config(), ex_));
    else
      begin(ls_.template emplace<lockstep_session<Bus, phase_sensors_t, phase_actuation_t>>(
          b, bus::channel(o_.rig_id, ch::kSensors), bus::channel(o_.rig_id, ch::kActuation), lockstep_config(), ex_));
  }
  void lockstep_step() {
    std::visit(
        [this](auto& ls) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(ls)>, std::monostate>) step(ls);
        },
        ls_);
  }
  void end_lockstep() {
    std::visit(
        [this](auto& ls) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(ls)>, std::monostate>) end(ls);
        },
        ls_);
  }
  std::int64_t steps_done() const { return steps_done_; }
  bool channels_on_udp() const { return udp_.has_value(); }
  nlohmann::json summary_now() const { return summary(0.0); }

  // Everything below is the impl's own (the impl itself is private to plant_process).
  std::int64_t rt_bus_rejections() const {
    return bus_ ? bus_->total_rejections().total() : udp_->total_rejections().total();
  }
  bool done() const {
    return halted_ || (o_.stop && o_.stop->load(std::memory_order_relaxed)) ||
           (o_.steps >= 0 && steps_done_ >= o_.steps);
  }

  // ---- real-time thread ----------------------------------------------------

  /// A snapshot of the plant now. Real-time safe.
  plant_report report(bool urgent, bool truth_changed) {
    plant_report r;
    r.step = ex_.step();
    r.time_s = ex_.time_s();
    r.faults = ex_.faults();
    const auto* d = ex_.drive();
    copy_text(d ? d->trip_cause() : (ex_.faults() ? "fault latched" : ""), r.trip_cause);
    r.drive = d != nullptr;
    r.load_connected = d && d->load_connected();
    r.inverter_enabled = ex_.inverter_enabled();
    r.speed_rad_s = d ? d->state()[sx::omega_m_rad_s] : 0.0;
    r.inertia_kgm2 = d ? d->total_inertia_kgm2() : 0.0;
    r.friction_nms = d ? d->total_friction_nms() : 0.0;
    r.last_request_id = last_request_id_;
    r.lockstep_timeouts = timeouts_;
    r.retransmits = retransmits_;
    r.watchdog_trips = watchdog_trips_;
    r.deadline_misses = deadline_misses_;
    r.late_commands = ex_.counters().late_commands;
    r.rejected_messages = rt_bus_rejections() + ex_.counters().rejected + ex_.counters().stale +
                          link_rejected_;
    r.realtime = tally();
    copy_text(scenario_refusal_.data(), r.scenario_refusal);
    const fault_injector& fi = ex_.faults_injected();
    r.faults_request_id = fi.request_id();
    r.num_faults = fi.count();
    for (std::size_t i = 0; i < fi.slots().size(); ++i) {
      r.injected[i] = fi.slots()[i].spec;
      r.fault_active_step[i] = fi.slots()[i].active_step;
    }
    r.urgent = urgent;
    r.truth_changed = truth_changed || r.inertia_kgm2 != reported_inertia_ || r.friction_nms != reported_friction_;
    reported_inertia_ = r.inertia_kgm2;
    reported_friction_ = r.friction_nms;
    return r;
  }

  /// Everything at a step boundary that is not the exchange: scenario commands
  /// (latched here, in order) and a report to the housekeeping thread every
  /// 10 ms and at every change. Real-time safe.
  template <std::size_t N>
  static void copy_text(const char* from, std::array<char, N>& to) {
    std::size_t i = 0;
    for (; i + 1 < N && from[i] != 0; ++i) to[i] = from[i];
    to[i] = 0;
  }

  void between_steps() {
    bool changed = false, scenario_applied = false;
    while (scenarios_.pop(entry_)) {
      const scenario_t& s = entry_.scenario;
      changed = true;
      last_request_id_ = s.request_id;
      copy_text(entry_.refusal.data(), scenario_refusal_);
      if (entry_.refusal[0] != 0) continue;  // refused whole: answered, nothing applied
      scenario_applied = true;
      ex_.apply_scenario(s);
      // The scenario's lockstep settings, for the link at this step boundary
      // (zero or negative fields keep the current ones).
      if (s.lockstep_timeout_us > 0 || s.watchdog_timeouts > 0) {
        if (s.lockstep_timeout_us > 0) o_.timeout_us = s.lockstep_timeout_us;
        if (s.watchdog_timeouts > 0) o_.watchdog_timeouts = s.watchdog_timeouts;
        lockstep_config_changed_ = true;
      }
      if (s.mode != (o_.realtime ? scenario_t::MODE_REALTIME : scenario_t::MODE_LOCKSTEP)) ++mode_mismatches_;
      changed = true;
    }
    if (ex_.faults() != last_faults_) {
      last_faults_ = ex_.faults();
      changed = true;
    }
    // An injected fault that became active is reported at once (with its step).
    if (ex_.faults_injected().activations() != last_fault_activations_) {
      last_fault_activations_ = ex_.faults_injected().activations();
      changed = true;
    }
    // The inverter switching on or off is reported at once: an orchestrator
    // that disables the controller waits for it (docs/lcm-contract.md, "Lease").
    if (ex_.inverter_enabled() != last_inverter_enabled_) {
      last_inverter_enabled_ = ex_.inverter_enabled();
      changed = true;
    }
    const std::int64_t now = monotonic_ns();
    if (changed || now - last_report_ns_ >= 10'000'000) {
      last_report_ns_ = now;
      reports_.push(report(changed, scenario_applied));
    }
  }

  bus::lockstep_config lockstep_config() const {
    return {std::chrono::microseconds(o_.timeout_us), o_.watchdog_timeouts};
  }

  template <class Bus, class Sensors, class Actuation>
  struct lockstep_session {
    lockstep_session(Bus& b, std::string sensors_channel, std::string actuation_channel, bus::lockstep_config config,
                     bus::link_tap& tap)
        : bus(b), link(b, std::move(sensors_channel), std::move(actuation_channel), config) {
      link.set_tap(&tap);  // injected message faults on the plant's side
    }
    Bus& bus;
    bus::lockstep_plant_link<Sensors, Actuation, Bus> link;
    Sensors sensors{};
    Actuation answer{};
  };

  template <class Session>
  void begin(Session& ls) {
    ex_.fill(ls.sensors);
    ls.link.publish(ls.sensors);
  }

  /// One step of the lockstep loop: the bounded wait for the command the step
  /// needs, the step, the step boundary, the next sensors. Real-time safe.
  template <class Session>
  void step(Session& ls) {
    const std::int64_t j = ex_.awaited_answer();
    if (j >= 0 && !ex_.command_ready()) {
      // The single bounded wait of the step (retransmits inside on timeout).
      if (ls.link.wait_for_answer(j, ls.answer) == bus::wait_status::watchdog) {
        ++watchdog_trips_;
        ex_.watchdog();
      } else {
        ex_.accept(ls.answer);
      }
    } else {
      ls.bus.wait(std::chrono::microseconds(0));  // nothing to wait for: only dispatch
    }
    ex_.advance();
    ++steps_done_;
    timeouts_ = ls.link.stats().timeouts;
    retransmits_ = ls.link.stats().retransmits;
    link_rejected_ = ls.link.stats().stale + ls.link.stats().unexpected;
    between_steps();
    if (lockstep_config_changed_) {
      lockstep_config_changed_ = false;
      ls.link.set_config(lockstep_config());
    }
    ex_.fill(ls.sensors);
    ls.link.publish(ls.sensors);
  }

  template <class Session>
  void end(const Session& ls) {
    const auto& st = ls.link.stats();
    link_answers_ = st.answers;
    link_duplicates_ = st.duplicates;
    link_stale_ = st.stale;
    link_unexpected_ = st.unexpected;
  }

  // ---- realtime: one period at a time (real-time thread) --------------------

  /// A realtime run's state on one transport and message pair.
  template <class Bus, class Sensors, class Actuation>
  struct realtime_session {
    using actuation_type = Actuation;
    realtime_session(Bus& b, std::string channel) : bus(b), sensors_channel(std::move(channel)) {}
    Bus& bus;
    std::string sensors_channel;
    Sensors sensors{};
    std::array<std::uint8_t, 512> encoded{};
    std::int64_t deadline_ns = 0;  // [ns, monotonic] end of the current period
  };

  // At setup, before the first period: the only place of the run that logs.
  void setup_realtime() {
    realtime::thread_request r;
    r.fifo_priority = o_.rt_priority;
    r.lock_memory = o_.lock_memory;
    r.cpu = o_.rt_cpu;
    rt_grant_ = realtime::apply_to_this_thread(r);
    if (const auto w = rt_grant_.warnings(); !w.empty()) spdlog::warn("{}", w);
    if (udp_ && !udp_->setup().busy_poll_granted && udp_->setup().busy_poll_us_asked > 0)
      spdlog::debug("SO_BUSY_POLL refused ({}): the loop polls its socket itself",
                    std::strerror(udp_->setup().busy_poll_errno));
    period_ns_ = std::llround(o_.config.sample_time_s * 1e9);
    spin_ns_ = static_cast<std::int64_t>(o_.spin_us) * 1000;
    allowance_periods_ = std::llround(o_.contract.allowance_s / o_.config.sample_time_s);
    watchdog_periods_ = std::max<std::int64_t>(1, std::llround(o_.rt_watchdog_s / o_.config.sample_time_s));
    // The lateness clause is judged by counting period starts later than the
    // limit (the histogram's 1 us bins): p99 <= limit exactly when at most
    // 1 % of them are (realtime_tally::violations).
    lateness_limit_bin_ = static_cast<std::int64_t>(
        std::floor(std::min(o_.contract.lateness_p99_us_max, static_cast<double>(duration_histogram::kBins + 1))));
  }

  void begin_realtime() {
    setup_realtime();
    if (udp_)
      begin_realtime_on(*udp_);
    else
      begin_realtime_on(*bus_);
  }

  template <class Bus>
  void begin_realtime_on(Bus& b) {
    namespace ch = bus::channel_name;
    if (ex_.scalar())
      begin_periods(rt_.template emplace<realtime_session<Bus, scalar_sensors_t, scalar_actuation_t>>(
                        b, bus::channel(o_.rig_id, ch::kScalarSensors)),
                    ch::kScalarActuation);
    else
      begin_periods(rt_.template emplace<realtime_session<Bus, phase_sensors_t, phase_actuation_t>>(
                        b, bus::channel(o_.rig_id, ch::kSensors)),
                    ch::kActuation);
  }

  template <class Session>
  void begin_periods(Session& rt, std::string_view actuation_name) {
    using Actuation = typename Session::actuation_type;
    rt.bus.template subscribe<Actuation>(bus::channel(o_.rig_id, actuation_name),
                                         [this](const Actuation& a, const bus::message_info&) {
                                           // Injected message faults: an answer ignored, or taken in twice.
                                           for (int c = ex_.answer_copies(); c > 0; --c) ex_.accept(a);
                                         });
    publish_sensors(rt);
    ex_.latch();  // period 0 starts now
    rt.deadline_ns = monotonic_ns() + period_ns_;
  }

  void realtime_period() {
    std::visit(
        [this](auto& rt) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(rt)>, std::monostate>) period(rt);
        },
        rt_);
  }

  template <class Session>
  void publish_sensors(Session& rt) {
    ex_.fill(rt.sensors);
    const int n = bus::encode(rt.sensors, rt.encoded);
    if (n > 0)  // injected message faults: sensors dropped, or sent twice
      for (int c = ex_.sensor_copies(); c > 0; --c) rt.bus.publish_raw(rt.sensors_channel.c_str(), rt.encoded.data(), n);
  }

  /// One period of the realtime loop. Real-time safe: no allocation, no lock;
  /// the one wait is the sleep to an absolute time.
  template <class Session>
  void period(Session& rt) {
    // Sleep to an absolute time shortly before the deadline (answers queue on
    // the socket meanwhile), then drain the socket and spin until the
    // deadline: absolute deadlines, no drift.
    realtime::sleep_until(rt.deadline_ns - spin_ns_);
    rt.bus.wait(std::chrono::microseconds(0));
    while (monotonic_ns() < rt.deadline_ns) rt.bus.wait(std::chrono::microseconds(0));
    const std::int64_t started = monotonic_ns();
    const std::int64_t late = started - rt.deadline_ns;
    const bool judged = steps_done_ >= allowance_periods_;
    if (judged) {
      lateness_.add(late);
      if (std::min<std::int64_t>(std::max<std::int64_t>(late, 0) / 1000, duration_histogram::kBins) >
          lateness_limit_bin_)
        ++lateness_over_limit_;
    }
    if (late >= period_ns_) {
      ++deadline_misses_;
      if (judged) ++judged_misses_;
    }
    // Period k ends now: integrate it with the command latched at its start,
    // then period k + 1 starts: latch its command (the answer to sensors k,
    // which had one period to arrive), publish its sensors.
    ex_.advance();
    ++steps_done_;
    watch_controller();
    between_steps();
    // The first judged period's command is latched next: late ones count from here.
    if (steps_done_ == allowance_periods_) late_commands_at_allowance_ = ex_.counters().late_commands;
    if (!done()) ex_.latch();
    publish_sensors(rt);
    rt.deadline_ns += period_ns_;
    const std::int64_t finished = monotonic_ns();
    if (judged) {
      execution_.add(finished - started);
      // An overrun: this period's work ended after the next deadline.
      consecutive_overruns_ = finished > rt.deadline_ns ? consecutive_overruns_ + 1 : 0;
      max_consecutive_overruns_ = std::max(max_consecutive_overruns_, consecutive_overruns_);
      if (o_.contract.halt_on_overruns && consecutive_overruns_ > o_.contract.consecutive_overruns_max) {
        halted_ = true;
        return;
      }
    }
    // After a stall (hypervisor, page fault) do not catch up by running the
    // lost periods back to back: skip them, counted as misses, and keep the
    // schedule. Catching up made every stall of 0.6-0.8 ms a run of 11-15
    // overruns; this way a stall is one overrun, and a run of overruns means a
    // period's work that does not fit in its period.
    const std::int64_t behind = finished - rt.deadline_ns;
    if (behind >= period_ns_) {
      const std::int64_t skipped = behind / period_ns_;
      deadline_misses_ += skipped;
      if (judged) {
        judged_misses_ += skipped;
        judged_skipped_ += skipped;
      }
      rt.deadline_ns += skipped * period_ns_;
    }
  }

  /// The realtime watchdog: a controller none of whose answers was taken in for
  /// watchdog_periods_ (dead, or silenced by a controller_silent fault) trips
  /// it, as the lockstep watchdog does after its timeouts; counted each time
  /// the silence lasts another such span. Real-time safe.
  void watch_controller() {
    const std::int64_t accepted = ex_.counters().accepted;
    if (accepted != accepted_at_watch_) {
      accepted_at_watch_ = accepted;
      silent_periods_ = 0;
      return;
    }
    if (++silent_periods_ < watchdog_periods_) return;
    silent_periods_ = 0;
    ++watchdog_trips_;
    ex_.watchdog();
  }

  /// The counts the verdict judges, now. Real-time safe.
  realtime_tally tally() const {
    realtime_tally t;
    t.judged = std::max<std::int64_t>(0, steps_done_ - allowance_periods_) + judged_skipped_;
    t.lateness_samples = lateness_.count;
    t.lateness_over_limit = lateness_over_limit_;
    t.missed = judged_misses_;
    t.late_commands = steps_done_ > allowance_periods_
                          ? std::max<std::int64_t>(0, ex_.counters().late_commands - late_commands_at_allowance_)
                          : 0;
    t.max_consecutive_overruns = max_consecutive_overruns_;
    return t;
  }

  /// The realtime verdict: every figure of the judged periods against the contract.
  nlohmann::json realtime_verdict() const {
    const auto& k = o_.contract;
    const realtime_tally t = tally();
    const double p99 = lateness_.quantile_us(0.99);
    const std::vector<std::string> violations = t.violations(k, p99);
    auto grant_json = [](const realtime::grant& g) {
      nlohmann::json j = {{"asked", g.asked}, {"granted", g.granted}};
      if (!g.refused.empty()) j["refused"] = g.refused;
      return j;
    };
    nlohmann::json setup = {
        {"transport", udp_ ? "udp" : "lcm"},
        {"spin_us", o_.spin_us},
        {"timer_slack_ns", rt_grant_.timer_slack_ns},
        {"timer_slack", grant_json(rt_grant_.timer_slack)},
        {"sched_fifo", grant_json(rt_grant_.fifo)},
        {"sched_fifo_priority", rt_grant_.fifo_priority},
        {"mlockall", grant_json(rt_grant_.memory)},
        {"cpu_affinity", grant_json(rt_grant_.affinity)},
        {"cpu", rt_grant_.cpu},
    };
    if (udp_) {
      const auto& u = udp_->setup();
      setup["busy_poll"] = {{"asked_us", u.busy_poll_us_asked},
                            {"granted", u.busy_poll_granted},
                            {"refused", u.busy_poll_granted ? "" : std::strerror(u.busy_poll_errno)}};
      setup["recv_buffer_bytes"] = {{"asked", u.recv_buffer_asked}, {"granted", u.recv_buffer_granted}};
    }
    return {{"met", violations.empty()},
            {"violations", violations},
            {"halted", halted_},
            {"judged_periods", t.judged},
            {"allowance_periods", allowance_periods_},
            {"lateness_us", {{"p50", lateness_.quantile_us(0.5)}, {"p99", p99},
                             {"max", static_cast<double>(lateness_.max_ns) / 1000.0}}},
            {"execution_us", {{"min", static_cast<double>(execution_.min_ns) / 1000.0},
                              {"p50", execution_.quantile_us(0.5)},
                              {"p99", execution_.quantile_us(0.99)},
                              {"max", static_cast<double>(execution_.max_ns) / 1000.0}}},
            {"missed_deadlines", t.missed},
            {"missed_deadlines_pct", t.pct(t.missed)},
            {"late_commands", t.late_commands},
            {"late_commands_pct", t.pct(t.late_commands)},
            {"max_consecutive_overruns", t.max_consecutive_overruns},
            {"setup", setup},
            {"contract", {{"allowance_s", k.allowance_s},
                          {"lateness_p99_us_max", k.lateness_p99_us_max},
                          {"missed_deadlines_pct_max", k.missed_deadlines_pct_max},
                          {"late_commands_pct_max", k.late_commands_pct_max},
                          {"consecutive_overruns_max", k.consecutive_overruns_max},
                          {"halt_on_overruns", k.halt_on_overruns}}}};
  }

  // ---- housekeeping thread (normal priority; allocates, publishes, logs) ----

  void housekeeping_loop(plant_report latest) {
    using clock = std::chrono::steady_clock;
    publish_status(latest);
    publish_ground_truth(latest);
    heartbeat_.publish(heartbeat_state(latest));
    auto last_status = clock::now(), last_heartbeat = clock::now();
    plant_report r;
    while (!rt_done_.load(std::memory_order_acquire)) {
      // Scenario commands are taken in here (2 ms keeps a scenario's latency
      // far below one status period without a busy thread).
      hk_bus_.wait(std::chrono::microseconds(2000));
      bool urgent = false, truth = false;
      while (reports_.pop(r)) {
        latest = r;
        urgent |= r.urgent;
        truth |= r.truth_changed;
      }
      const auto now = clock::now();
      if (urgent || now - last_status >= std::chrono::milliseconds(100)) {
        last_status = now;
        publish_status(latest);
        // Also after every scenario: an orchestrator that joined after the start
        // sends one before each experiment and so always learns the truth.
        if (truth) publish_ground_truth(latest);
      } else if (truth) {
        publish_ground_truth(latest);
      }
      if (now - last_heartbeat >= std::chrono::seconds(1)) {
        last_heartbeat = now;
        heartbeat_.publish(heartbeat_state(latest));
        // Also once a second: a server that joined after the start learns the
        // plant (and can refuse a request that cannot work on it) without
        // sending a scenario that would move anything.
        publish_ground_truth(latest);
      }
    }
  }

  /// A scenario from the bus (housekeeping thread): checked whole here, where a
  /// refusal may allocate, and handed to the real-time thread either way, so
  /// that its answer keeps the order of the scenarios.
  void take_scenario(const scenario_t& s) {
    scenario_entry e;
    e.scenario = s;
    const std::string refusal = scenario_refusal(s, o_.config);
    if (!refusal.empty()) {
      spdlog::warn("scenario {} refused: {}", s.request_id, refusal);
      copy_text(refusal.c_str(), e.refusal);
    }
    scenarios_.push(e);
  }

  /// plant_status_t.injected_faults: the active faults with their step and time.
  std::string injected_faults_text(const plant_report& r) const {
    std::string text;
    for (int i = 0; i < r.num_faults; ++i) {
      const std::int64_t k = r.fault_active_step[static_cast<std::size_t>(i)];
      if (k < 0) continue;
      char at[96];
      std::snprintf(at, sizeof at, " at step %lld (t = %.6f s)", static_cast<long long>(k),
                    static_cast<double>(k) * o_.config.sample_time_s);
      if (!text.empty()) text += "; ";
      text += "fault " + std::to_string(i) + " " + bus::describe_fault(r.injected[static_cast<std::size_t>(i)]) + at;
    }
    return text;
  }

  std::string heartbeat_state(const plant_report& r) const {
    return std::string(o_.realtime ? "realtime" : "lockstep") + " step " + std::to_string(r.step);
  }

  void publish_status(const plant_report& r) {
    status_.utime = wall_utime();
    status_.mode = o_.realtime ? scenario_t::MODE_REALTIME : scenario_t::MODE_LOCKSTEP;
    status_.step = r.step;
    status_.time_s = r.time_s;
    status_.fault_flags = r.faults;
    status_.trip_cause.assign(r.trip_cause.data());
    status_.load_connected = r.load_connected ? 1 : 0;
    status_.inverter_enabled = r.inverter_enabled ? 1 : 0;
    status_.speed_rad_s = r.speed_rad_s;
    status_.last_request_id = r.last_request_id;
    status_.lockstep_timeouts = r.lockstep_timeouts;
    status_.retransmits = r.retransmits;
    status_.watchdog_trips = r.watchdog_trips;
    status_.deadline_misses = r.deadline_misses;
    status_.late_commands = r.late_commands;
    status_.rejected_messages = r.rejected_messages + hk_bus_.total_rejections().total();
    // A rejected message (with --bus-key: a refused scenario) is logged with its channel (docs/security.md, "The bus").
    if (const std::string report = hk_bus_.rejections_report(); !report.empty()) spdlog::warn("{}", report);
    status_.realtime_verdict = plant_status_t::REALTIME_NOT_JUDGED;
    status_.judged_periods = 0;
    status_.realtime_violations.clear();
    if (o_.realtime && r.realtime.judged > 0) {
      const std::vector<std::string> v = r.realtime.violations(o_.contract, r.lateness_p99_us);
      status_.realtime_verdict = v.empty() ? plant_status_t::REALTIME_MET : plant_status_t::REALTIME_BROKEN;
      status_.judged_periods = r.realtime.judged;
      for (const auto& clause : v)
        status_.realtime_violations += (status_.realtime_violations.empty() ? "" : "; ") + clause;
    }
    status_.scenario_refusal.assign(r.scenario_refusal.data());
    status_.faults_request_id = r.faults_request_id;
    status_.num_faults = static_cast<std::int8_t>(r.num_faults);
    for (std::size_t i = 0; i < r.fault_active_step.size(); ++i) {
      const std::int64_t k = r.fault_active_step[i];
      status_.fault_active_step[i] = k;
      status_.fault_active_time_s[i] = k >= 0 ? static_cast<double>(k) * o_.config.sample_time_s : 0.0;
    }
    status_.injected_faults = injected_faults_text(r);
    hk_bus_.publish(status_channel_, status_);
  }

  void publish_ground_truth(const plant_report& r) {
    ground_truth_t g = describe_ground_truth(o_.config, ex_.converter_delay_steps(),  // the delay is fixed at construction
                                             r.drive, r.inertia_kgm2, r.friction_nms);
    g.utime = wall_utime();
    hk_bus_.publish(truth_channel_, g);
  }

  nlohmann::json summary(double elapsed_s) const {
    const auto& c = ex_.counters();
    nlohmann::json j = {
        {"mode", o_.realtime ? "realtime" : "lockstep"},
        {"preset", o_.config.name},
        {"rig_id", o_.rig_id},
        {"steps", steps_done_},
        {"elapsed_s", elapsed_s},
        {"steps_per_s", elapsed_s > 0 ? static_cast<double>(steps_done_) / elapsed_s : 0.0},
        {"converter_delay_steps", ex_.converter_delay_steps()},
        {"answers_accepted", c.accepted},
        {"late_commands", c.late_commands},
        {"rejected_commands", c.rejected},
        {"bus_rejected_messages", rt_bus_rejections() + hk_bus_.total_rejections().total()},
        // With --bus-key: the scenarios it refused, by kind (in bus_rejected_messages too).
        {"bus_auth", {{"key", hk_bus_.key() != nullptr},
                      {"refused", nlohmann::json::parse(bus::auth_refusals_json(hk_bus_.auth_refused()))}}},
        {"faults", ex_.faults()},
        {"injected_faults_activated", ex_.faults_injected().activations()},
        {"messages_dropped", ex_.faults_injected().messages_dropped()},
        {"messages_duplicated", ex_.faults_injected().messages_duplicated()},
        {"trip_cause", ex_.drive() ? ex_.drive()->trip_cause() : ""},
        {"scenario_mode_mismatches", mode_mismatches_},
        {"scenarios_dropped", scenarios_.dropped()},
        {"reports_dropped", reports_.dropped()},
    };
    if (o_.realtime) {
      j["deadline_misses"] = deadline_misses_;  // over the whole run, start-up included
      j["realtime"] = realtime_verdict();
      j["sched_fifo"] = rt_grant_.fifo.granted;
      j["stale_answers"] = c.stale;
      j["duplicate_answers"] = c.duplicates;
      j["watchdog_trips"] = watchdog_trips_;
    } else {
      j["transport"] = udp_ ? "udp" : "lcm";
      j["duplicate_answers"] = link_duplicates_;
      j["reordered_answers"] = link_stale_ + link_unexpected_ + c.stale;
      j["lost_answers"] = watchdog_trips_;
      j["timeouts"] = timeouts_;
      j["retransmits"] = retransmits_;
      j["watchdog_trips"] = watchdog_trips_;
    }
    return j;
  }

  run_options o_;
  bus::lcm_bus hk_bus_;  // housekeeping thread: scenario, status, truth, heartbeat
  // Real-time thread: sensors and actuation only, on one of the two.
  std::optional<bus::lcm_bus> bus_;
  std::optional<bus::udp_bus> udp_;
  plant_executive ex_;
  bus::heartbeat_publisher heartbeat_;
  std::string status_channel_, truth_channel_;
  realtime::spsc_queue<scenario_entry, 16> scenarios_;  // housekeeping -> real-time
  realtime::spsc_queue<plant_report, 256> reports_;     // real-time -> housekeeping
  std::atomic<bool> rt_done_{false};
  std::thread housekeeping_;
  plant_status_t status_{};  // housekeeping thread only (strings)

  // Real-time thread only.
  bool lockstep_config_changed_ = false;  // a scenario changed timeout_us / watchdog_timeouts
  std::int64_t last_report_ns_ = 0;
  std::int64_t last_request_id_ = 0;
  std::array<char, 240> scenario_refusal_{};  // of last_request_id_
  scenario_entry entry_{};                    // the scenario being taken from the queue
  std::int64_t last_fault_activations_ = 0;
  std::int32_t last_faults_ = 0;
  bool last_inverter_enabled_ = false;
  double reported_inertia_ = 0, reported_friction_ = 0;
  std::int64_t steps_done_ = 0;
  std::int64_t timeouts_ = 0, retransmits_ = 0, watchdog_trips_ = 0, deadline_misses_ = 0;
  std::int64_t link_answers_ = 0, link_duplicates_ = 0, link_stale_ = 0, link_unexpected_ = 0;
  std::int64_t mode_mismatches_ = 0;
  std::int64_t link_rejected_ = 0;  // lockstep: stale or never-published answers the link dropped
  duration_histogram lateness_{};   // judged periods' start lateness
  duration_histogram execution_{};  // judged periods' execution time
  std::int64_t judged_misses_ = 0, judged_skipped_ = 0, late_commands_at_allowance_ = 0;
  std::int64_t lateness_over_limit_ = 0;  // judged period starts later than the p99 limit
  std::int64_t lateness_limit_bin_ = 0;   // [us] the limit, floored to the histogram's bins
  std::int64_t period_ns_ = 0, spin_ns_ = 0, allowance_periods_ = 0;
  std::int64_t watchdog_periods_ = 1, silent_periods_ = 0, accepted_at_watch_ = 0;  // realtime watchdog
  realtime::thread_grant rt_grant_{};
  std::int64_t consecutive_overruns_ = 0, max_consecutive_overruns_ = 0;
  bool halted_ = false;
  std::variant<std::monostate, lockstep_session<bus::lcm_bus, phase_sensors_t, phase_actuation_t>,
               lockstep_session<bus::lcm_bus, scalar_sensors_t, scalar_actuation_t>,
               lockstep_session<bus::udp_bus, phase_sensors_t, phase_actuation_t>,
               lockstep_session<bus::udp_bus, scalar_sensors_t, scalar_actuation_t>>
      ls_;
  std::variant<std::monostate, realtime_session<bus::udp_bus, phase_sensors_t, phase_actuation_t>,
               realtime_session<bus::udp_bus, scalar_sensors_t, scalar_actuation_t>,
               realtime_session<bus::lcm_bus, phase_sensors_t, phase_actuation_t>,
               realtime_session<bus::lcm_bus, scalar_sensors_t, scalar_actuation_t>>
      rt_;
};

plant_process::plant_process(const run_options& o) : impl_(std::make_unique<impl>(o)) {}
plant_process::~plant_process() { impl_->stop_housekeeping(); }
int plant_process::run(std::ostream& out) { return impl_->run(out); }
void plant_process::start_housekeeping() { impl_->start_housekeeping(); }
void plant_process::stop_housekeeping() { impl_->stop_housekeeping(); }
void plant_process::begin_lockstep() { impl_->begin_lockstep(); }
void plant_process::lockstep_step() { impl_->lockstep_step(); }
void plant_process::end_lockstep() { impl_->end_lockstep(); }
std::int64_t plant_process::steps_done() const { return impl_->steps_done(); }
void plant_process::begin_realtime() { impl_->begin_realtime(); }
void plant_process::realtime_period() { impl_->realtime_period(); }
bool plant_process::channels_on_udp() const { return impl_->channels_on_udp(); }
nlohmann::json plant_process::summary() const { return impl_->summary_now(); }

int run_plant(const run_options& o, std::ostream& out) {
  plant_process p(o);
  return p.run(out);
}

}  // namespace relayrig::plantsim
