#include "rig/campaign.hpp"

#include <algorithm>
#include <chrono>
#include <memory>
#include <cstdio>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

#include "bus/contract.hpp"
#include "control/delay_line.hpp"
#include "firmware/config.hpp"
#include "bus/lcm_bus.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "rig/campaign_json.hpp"
#include "rig/campaign_results.hpp"
#include "rig/experiment_checks.hpp"
#include "rig/step_metrics.hpp"
#include "tuner/closed_loop.hpp"
#include "tuner/discrete_plant.hpp"
#include "tuner/nyquist_design.hpp"
#include "tuner/relay_analysis.hpp"
#include "tuner/speed_loop_model.hpp"
#include "realtime/clock.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;
using namespace std::chrono;

std::string text(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

// A duration for a message, to 10 ms.
std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f s", s);
  return buf;
}

std::int8_t loop_code(const std::string& loop) {
  if (loop == "scalar") return ctrl_command_t::LOOP_SCALAR;
  if (loop == "current_d") return ctrl_command_t::LOOP_CURRENT_D;
  if (loop == "current_q") return ctrl_command_t::LOOP_CURRENT_Q;
  return ctrl_command_t::LOOP_SPEED;
}

// A failure of the campaign with the reason a user reads.
struct campaign_failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct campaign_stopped {};
struct record_gap : campaign_failure {
  using campaign_failure::campaign_failure;
};
// A request that cannot work on this plant: refused before anything moved.
struct campaign_refused : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// How the campaign watches an armed experiment (docs/lcm-contract.md, "Lease"
// and "Faults end experiments"). The keep-alive re-sends the command in force at
// 10 Hz. Ten unanswered renewals in a row make the controller silent: fewer
// are lost in bursts on a loaded host (every LCM udpm socket receives the
// whole group's traffic, and a starved reader drops datagrams), and a lockstep
// plant's watchdog (25 timeouts of 20 ms = 0.5 s) has disabled the inverter by
// then; this is the guard for a plant without one (realtime, a real bench).
constexpr auto kKeepAlivePeriod = milliseconds(100);
constexpr double kControllerSilenceS = 1.0;
// A plant that stops reporting for 20 status periods (a lockstep plant that
// stopped cannot move anything, but a real bench's bridge can fail while its
// inverter runs). Shorter limits ended campaigns on a loaded host (soak: 1 in 50
// at 0.5 s) when the campaign's socket dropped status datagrams.
constexpr double kPlantSilenceS = 2.0;
constexpr double kDeEnergiseS = 2.0;    // bound of the wait for MODE_DISABLED's acknowledgement and the inverter off

// Names of the fault bits (docs/lcm-contract.md, "Fault bits").
std::string fault_names(std::int32_t flags) {
  static const std::pair<std::int32_t, const char*> names[] = {
      {bus::kFaultOverCurrent, "over_current"}, {bus::kFaultOverSpeed, "over_speed"},
      {bus::kFaultOverVoltage, "over_voltage"}, {bus::kFaultWatchdog, "watchdog"},
      {bus::kFaultBadCommand, "bad_command"},   {bus::kFaultUnderVoltage, "under_voltage"}};
  std::string out;
  for (const auto& [bit, name] : names)
    if (flags & bit) out += (out.empty() ? "" : "+") + std::string(name);
  return out.empty() ? "fault" : out;
}

std::string plant_fault_reason(const plant_status_t& s) {
  char flags[16];
  std::snprintf(flags, sizeof flags, "0x%02x", static_cast<unsigned>(s.fault_flags));
  // plantsim's trip_cause reads "over-current: phase current 31.25 A > 30 A at step 5593 (t = 0.447 s)":
  // its first protection's name is replaced by the fault bits' names.
  std::string cause = s.trip_cause.empty() ? std::string("(no cause given)") : s.trip_cause;
  if (const auto colon = cause.find(": "); colon != std::string::npos && colon < 16) cause.erase(0, colon + 2);
  return fault_names(s.fault_flags) + ": " + cause + " (plant fault_flags " + flags + ")";
}

// What was lost on the bus during a campaign, for its output.
struct loss_count {
  int tests_repeated = 0;
  int record_gaps = 0;
  std::int64_t samples_lost = 0;
  json to_json() const {
    return {{"tests_repeated", tests_repeated},
            {"record_gaps", record_gaps},
            {"samples_lost", samples_lost},
            {"blocks_lost", (samples_lost + 63) / 64}};
  }
};

// The campaign's own view of one rig on the bus.
class rig_link {
 public:
  rig_link(const std::string& url, const std::string& rig_id, const campaign_observer& obs,
           const std::atomic<bool>& stop, std::function<void()> on_poll)
      : lcm_(url), rig_(rig_id), observer_(obs), stop_(stop), on_poll_(std::move(on_poll)) {
    namespace ch = bus::channel_name;
    lcm_.subscribe<ctrl_ack_t>(bus::channel(rig_, ch::kCtrlAck), [this](const ctrl_ack_t& a, const bus::message_info&) {
      if (a.request_id == awaited_request_) ack_ = a, have_ack_ = true;
      if (armed_ && a.request_id == armed_->request_id) {
        last_armed_ack_ = steady_clock::now();
        if (!a.accepted && lease_refusal_.empty()) lease_refusal_ = a.reason;
      }
    });
    lcm_.subscribe<plant_status_t>(bus::channel(rig_, ch::kPlantStatus),
                                   [this](const plant_status_t& s, const bus::message_info&) {
                                     status_ = s, have_status_ = true, ++statuses_;
                                     last_status_ = steady_clock::now();
                                     if (mark_status_step_) record_floor_step_ = s.step, mark_status_step_ = false;
                                   });
    lcm_.subscribe<ground_truth_t>(bus::channel(rig_, ch::kGroundTruth),
                                   [this](const ground_truth_t& g, const bus::message_info&) { truth_ = g; });
    lcm_.subscribe<heartbeat_t>(bus::channel(rig_, ch::kHeartbeat), [this](const heartbeat_t& h, const bus::message_info&) {
      if (h.role == "ctrl") ctrl_state_ = h.state, last_ctrl_heartbeat_ = steady_clock::now();
    });
    lcm_.subscribe<test_record_t>(bus::channel(rig_, ch::kTestRecord),
                                  [this](const test_record_t& r, const bus::message_info&) { on_record(r); });
    events_channel_ = bus::channel(rig_, ch::kEvents);
    command_channel_ = bus::channel(rig_, ch::kCtrlCommand);
    scenario_channel_ = bus::channel(rig_, ch::kScenario);
    std::random_device rd;
    next_request_ = (static_cast<std::int64_t>(rd()) << 20) & 0x7fffffffffffLL;
  }

  // Waits until pred() holds or the timeout; meanwhile renews the lease of the
  // command in force and ends the experiment (throws) on a stop request, a
  // plant fault, a lapsed lease, a silent controller or a silent plant.
  template <class Pred>
  bool wait_until(Pred pred, double timeout_s) {
    const auto deadline = steady_clock::now() + duration<double>(timeout_s);
    while (!pred()) {
      if (stop_.load()) throw campaign_stopped{};
      watch_experiment();
      if (steady_clock::now() > deadline) return false;
      poll();
    }
    return true;
  }

  // Sends a scenario and waits until the plant reports it applied.
  void scenario(scenario_t s, double timeout_s) {
    s.utime = realtime::wall_utime();
    s.request_id = ++next_request_;
    // Re-sent once a second until the plant reports it (a plant still starting
    // misses the first copy; applying a reset twice is harmless).
    bool ok = false;
    for (double waited = 0.0; !ok && waited < timeout_s; waited += 1.0) {
      lcm_.publish(scenario_channel_, s);
      ok = wait_until([&] { return have_status_ && status_.last_request_id == s.request_id; },
                      std::min(1.0, timeout_s - waited));
    }
    if (!ok)
      throw campaign_failure("plant: no plant_status_t answering scenario " + std::to_string(s.request_id) + " on " +
                             bus::channel(rig_, bus::channel_name::kPlantStatus) + " within " + text(timeout_s) +
                             " s: is plantsim running for rig '" + rig_ + "'?");
    if (s.reset) reset_request_ = s.request_id;
  }

  // Sends a command and waits for its acknowledgement; throws if refused. A
  // command other than MODE_DISABLED is then armed: its lease is renewed while
  // the campaign waits, until the next command.
  ctrl_ack_t command(ctrl_command_t c, double timeout_s) {
    armed_.reset();
    c.utime = realtime::wall_utime();
    c.request_id = ++next_request_;
    awaited_request_ = c.request_id;
    have_ack_ = false;
    reset_record(c);
    // Re-sent once a second until acknowledged: a controller that is still
    // starting misses the first copy; one that acknowledged it already answers
    // the same request_id again without re-applying it.
    bool acked = false;
    for (double waited = 0.0; !acked && waited < timeout_s; waited += 1.0) {
      lcm_.publish(command_channel_, c);
      acked = wait_until([&] { return have_ack_; }, std::min(1.0, timeout_s - waited));
    }
    if (!acked)
      throw campaign_failure("controller: no ctrl_ack_t for command " + std::to_string(c.request_id) + " on " +
                             bus::channel(rig_, bus::channel_name::kCtrlAck) + " within " + text(timeout_s) +
                             " s: is the controller under test (rig ctrl) running?");
    if (!ack_.accepted) throw campaign_failure("controller refused the command: " + ack_.reason);
    if (c.mode != ctrl_command_t::MODE_DISABLED) {
      armed_ = c;
      last_armed_ack_ = last_keep_alive_ = steady_clock::now();
      lease_refusal_.clear();
      mark_status_step_ = true;  // the first status after the acknowledgement bounds the record's start
      record_floor_step_ = -1;
    }
    return ack_;
  }

  // De-energises the rig on every way out of a campaign: MODE_DISABLED, re-sent
  // until acknowledged, then the plant's report that its inverter is off;
  // bounded, never throws. Returns what was confirmed, for the outcome.
  json de_energise(const ctrl_command_t& base) noexcept {
    try {
      const bool silent = controller_silent_;
      armed_.reset();
      ctrl_command_t off = base;
      off.mode = ctrl_command_t::MODE_DISABLED;
      off.record_samples = 0;
      off.utime = realtime::wall_utime();
      off.request_id = ++next_request_;
      awaited_request_ = off.request_id;
      have_ack_ = false;
      const std::int64_t statuses_before = statuses_;
      bool inverter_off = false;
      const auto deadline = steady_clock::now() + duration<double>(kDeEnergiseS);
      auto next_send = steady_clock::now();
      while (steady_clock::now() < deadline) {
        if (steady_clock::now() >= next_send) lcm_.publish(command_channel_, off), next_send += kKeepAlivePeriod;
        if (statuses_ > statuses_before && !status_.inverter_enabled) inverter_off = true;
        // The controller's acknowledgement and the plant's inverter off; or the
        // plant's word alone when the controller will not answer (silent) or a
        // protection has latched the inverter off (a dead controller cannot
        // re-arm it, and a live one disarms when its lease lapses).
        // (A latched fault holds the inverter off until a reset: the status that
        // reported it needs no successor.)
        const bool plant_holds_off = have_status_ && status_.fault_flags != 0 && !status_.inverter_enabled;
        if (plant_holds_off) inverter_off = true;
        if ((have_ack_ || silent) && (inverter_off || !have_status_)) break;
        if (plant_holds_off) break;
        poll();
      }
      json r{{"acknowledged", have_ack_ && ack_.accepted}, {"inverter_off", inverter_off}};
      // A fault latched since this campaign's reset (one from before it is not this campaign's).
      if (have_status_ && status_.fault_flags != 0 && reset_request_ >= 0 && status_.last_request_id == reset_request_)
        r["plant_fault"] = plant_fault_reason(status_);
      return r;
    } catch (const std::exception& e) {
      return {{"acknowledged", false}, {"inverter_off", false}, {"error", e.what()}};
    }
  }

  // Collects the test record of the last command until its last block. The
  // record's length is known, so a record whose end never comes while the plant
  // steps past it is a gap as much as a missing block in the middle.
  tuner::relay_record collect_record(double timeout_s) {
    if (!wait_until([&] { return record_done_ || record_end_overdue(); }, timeout_s))
      throw campaign_failure("controller: test record of command " + std::to_string(record_request_) +
                             " incomplete after " + text(timeout_s) + " s (" +
                             std::to_string(record_.plant_output.size()) + " samples)");
    if (!record_error_.empty()) throw record_gap(record_error_);
    return record_;
  }
  double record_sample_time_s() const { return record_ts_; }
  // Waits (renewing the lease) until the plant's clock has advanced by `steps`
  // from its last report: a time on the plant's clock, the same in lockstep on
  // a loaded host as in real time. Throws on a timeout.
  void wait_plant_steps(std::int64_t steps, double timeout_s) {
    if (!have_status_) throw campaign_failure("plant: no plant_status_t yet");
    const std::int64_t until = status_.step + steps;
    if (!wait_until([&] { return status_.step >= until; }, timeout_s))
      throw campaign_failure("plant: did not advance " + std::to_string(steps) + " steps within " + text(timeout_s) +
                             " s (at step " + std::to_string(status_.step) + ")");
  }
  // Samples of the last record that never arrived (0 when complete).
  std::int64_t record_samples_missing() const {
    return std::max<std::int64_t>(0, record_length_ - static_cast<std::int64_t>(record_.plant_output.size()));
  }
  // The controller's current-loop period and the tested loop's (from its acknowledgement).
  void set_sample_times(double current_s, double tested_s) { current_ts_ = current_s, tested_ts_ = tested_s; }

  // Listens (bounded) until the plant's description is known: its ground truth
  // (plantsim) or what the controller's heartbeat says it steps.
  plant_facts learn_plant(double timeout_s) {
    // Both come once a second (ground truth with the plant's heartbeat); either
    // tells the plant's kind, the ground truth also its DC link.
    wait_until([&] { return truth_.has_value() && !sensors_of_controller_state(ctrl_state_).empty(); }, timeout_s);
    plant_facts f;
    f.rig_id = rig_;
    if (have_status_) f.preset = status_.preset;
    if (truth_) f.machine = truth_->machine, f.dc_link_v = truth_->dc_link_v, f.preset = truth_->preset;
    f.sensors = sensors_of_controller_state(ctrl_state_);
    return f;
  }

  void event(const std::string& campaign_id, const std::string& kind, int point, const json& payload) {
    tuning_event_t e{};
    e.utime = realtime::wall_utime();
    e.campaign_id = campaign_id;
    e.point_index = point;
    e.kind = kind;
    e.payload_json = payload.dump();
    lcm_.publish(events_channel_, e);
    if (observer_.on_event) observer_.on_event(kind, point, payload);
  }

  const std::optional<ground_truth_t>& truth() const { return truth_; }
  const plant_status_t* status() const { return have_status_ ? &status_ : nullptr; }

 private:
  void poll() {
    lcm_.wait(milliseconds(10));
    if (on_poll_) on_poll_();
  }

  // Renews the lease of the armed command and ends the experiment on a fault.
  void watch_experiment() {
    if (!armed_) return;
    const auto now = steady_clock::now();
    if (now - last_keep_alive_ >= kKeepAlivePeriod) {
      last_keep_alive_ = now;
      lcm_.publish(command_channel_, *armed_);  // same request_id: the gate answers from its cache
    }
    if (have_status_ && status_.last_request_id == reset_request_ && status_.fault_flags != 0)
      throw campaign_failure(plant_fault_reason(status_));
    if (!lease_refusal_.empty()) throw campaign_failure("controller: " + lease_refusal_);
    const double ack_age = duration<double>(now - last_armed_ack_).count();
    if (ack_age > kControllerSilenceS) {
      controller_silent_ = true;
      const double hb_age = duration<double>(now - last_ctrl_heartbeat_).count();
      throw campaign_failure("controller silent: no ctrl_ack_t to the lease renewals of request " +
                             std::to_string(armed_->request_id) + " for " + seconds_text(ack_age) + " (last heartbeat " +
                             (ctrl_state_.empty() ? std::string("never") : seconds_text(hb_age) + " ago") + ")");
    }
    const double status_age = duration<double>(now - last_status_).count();
    if (have_status_ && status_age > kPlantSilenceS)
      throw campaign_failure("plant silent: no plant_status_t on " + bus::channel(rig_, bus::channel_name::kPlantStatus) +
                             " for " + seconds_text(status_age));
  }

  // Plant steps per period of the tested loop (50 for the speed loop): the
  // record numbers its samples in periods of the tested loop
  // (test_record_t.first_step), and sample n of a loop that runs every N plant
  // steps is taken at plant step n N.
  std::int64_t steps_per_sample() const {
    return tested_ts_ > 0 && current_ts_ > 0 ? std::max<std::int64_t>(1, std::llround(tested_ts_ / current_ts_)) : 1;
  }

  // True (and a gap recorded) once the plant has stepped well past the end the
  // record must have had, for a grace period, without its last block.
  bool record_end_overdue() {
    if (record_done_ || record_length_ <= 0 || !have_status_) return false;
    const std::int64_t sps = steps_per_sample();
    // A bound of the record's last step: from the first block received (later
    // than the true start if earlier blocks were lost), else from the first plant
    // status after the acknowledgement (at most one report period, 10 ms, early).
    // A speed-loop relay test first brings the shaft to its operating speed: its
    // record starts later, by a bounded approach (firmware/controller.cpp).
    std::int64_t end;
    if (!record_.plant_output.empty()) end = (record_first_step_ + record_length_) * sps;
    else if (record_floor_step_ >= 0) end = record_floor_step_ + 256 + (record_length_ + approach_samples_) * sps;
    else return false;
    const std::int64_t margin = 128 * sps;
    if (status_.step <= end + margin) {
      overdue_since_.reset();
      return false;
    }
    const auto now = steady_clock::now();
    if (!overdue_since_) overdue_since_ = now;
    if (now - *overdue_since_ < milliseconds(250)) return false;
    record_error_ = "test record: the plant is at step " + std::to_string(status_.step) + ", past the record's end (by step " +
                    std::to_string(end) + "), and its last block never came (" +
                    std::to_string(record_.plant_output.size()) + " of " + std::to_string(record_length_) + " samples)";
    record_done_ = true;
    return true;
  }

  void on_record(const test_record_t& r) {
    if (r.request_id != record_request_ || record_done_) return;
    if (r.count < 1 || r.count > 64) {
      record_error_ = "test record: block count " + std::to_string(r.count) + ", expected 1..64";
      record_done_ = true;
      return;
    }
    if (record_.plant_output.empty()) {
      record_first_step_ = r.first_step;
      record_ts_ = r.sample_time_s;
    } else {
      const auto expected_step = record_first_step_ + static_cast<std::int64_t>(record_.plant_output.size());
      if (r.first_step != expected_step && record_error_.empty())
        record_error_ = "test record: block starts at step " + std::to_string(r.first_step) + ", expected " +
                        std::to_string(expected_step) + " (a block was lost)";
    }
    for (int i = 0; i < r.count; ++i) {
      record_.relay_output.push_back(r.relay_output[i]);
      record_.relay_input.push_back(r.relay_input[i]);
      record_.plant_input.push_back(r.loop_input[i]);
      record_.plant_output.push_back(r.loop_output[i]);
    }
    if (r.last_block) {
      record_done_ = true;
      // A lost first block leaves no gap between the blocks received: the length tells.
      if (record_error_.empty() && static_cast<std::int64_t>(record_.plant_output.size()) != record_length_)
        record_error_ = "test record: " + std::to_string(record_.plant_output.size()) + " of " +
                        std::to_string(record_length_) + " samples (a block was lost)";
    }
  }

  void reset_record(const ctrl_command_t& c) {
    record_ = {};
    record_done_ = false;
    record_error_.clear();
    record_request_ = c.request_id;
    record_length_ = c.record_samples;
    approach_samples_ = c.mode == ctrl_command_t::MODE_RELAY && c.loop == ctrl_command_t::LOOP_SPEED
                            ? firmware::kSpeedRelayMaxApproachPeriods
                            : 0;
    overdue_since_.reset();
  }

  bus::lcm_bus lcm_;
  std::string rig_;
  const campaign_observer& observer_;
  const std::atomic<bool>& stop_;
  std::function<void()> on_poll_;
  std::string events_channel_, command_channel_, scenario_channel_;
  std::int64_t next_request_ = 0;
  std::int64_t awaited_request_ = -1;
  ctrl_ack_t ack_{};
  bool have_ack_ = false;
  // The armed command (its lease renewed while waiting) and what the campaign heard of it.
  std::optional<ctrl_command_t> armed_;
  steady_clock::time_point last_keep_alive_{}, last_armed_ack_{};
  std::string lease_refusal_;
  bool controller_silent_ = false;
  std::string ctrl_state_;
  steady_clock::time_point last_ctrl_heartbeat_{};
  plant_status_t status_{};
  bool have_status_ = false;
  steady_clock::time_point last_status_{};
  std::int64_t reset_request_ = -1;  // the last reset scenario: faults in statuses answering it are new
  std::optional<ground_truth_t> truth_;
  double current_ts_ = 0.0, tested_ts_ = 0.0;
  std::int64_t statuses_ = 0;  // plant_status_t received
  tuner::relay_record record_;
  std::int64_t record_request_ = -1;
  std::int64_t record_length_ = 0;
  std::int64_t approach_samples_ = 0;  // samples of the tested loop before its record may start
  std::int64_t record_first_step_ = 0;
  bool mark_status_step_ = false;
  std::int64_t record_floor_step_ = -1;
  std::optional<steady_clock::time_point> overdue_since_;
  double record_ts_ = 0.0;
  bool record_done_ = false;
  std::string record_error_;
};

// The loop the campaign tunes, as the plant's ground truth describes it:
// first-order plants directly; a machine's current loop at standstill as
// 1/(L s + R) with the converter's delay as dead time. Null when unknown
// (the speed loop depends on the current loop's design).
std::optional<tuner::first_order_plant> true_loop_plant(const ground_truth_t& g, const std::string& loop) {
  const double delay = g.converter_delay_steps * g.sample_time_s;
  if (g.machine == "first-order") return tuner::first_order_plant{g.k, g.p, g.dead_time_s + delay};
  if (loop == "current_d" && g.ld_h > 0) return tuner::first_order_plant{1.0 / g.ld_h, g.rs_ohm / g.ld_h, delay};
  if (loop == "current_q" && g.lq_h > 0) return tuner::first_order_plant{1.0 / g.lq_h, g.rs_ohm / g.lq_h, delay};
  return std::nullopt;
}

// The load resistor on the DC machine's armature in every campaign's scenario.
constexpr double kLoadResistanceOhm = 10.0;

// A speed-loop request without an operating speed (run_campaign takes typed
// requests too, not only parsed ones).
std::string speed_request_refusal(const campaign_request& r) {
  if (r.loop != "speed") return {};
  if (!std::isfinite(r.speed_rad_s) || !(r.speed_rad_s > 0.0))
    return "speed_rad_s: the speed loop's relay runs about an operating speed: expected a value > 0 [rad/s], got " +
           text(r.speed_rad_s);
  return {};
}

// The true speed loop (tuner/speed_loop_model.hpp) from the plant's ground truth
// (its parameters, the clutch in the plant's status, the scenario's load
// resistor) and the controller's acknowledged settings: its sample times and
// the command in force (current gains, reference w_0). Null for a machine
// without the fields, or a compliant coupling (not modelled).
std::optional<tuner::speed_loop_model> true_speed_loop(const ground_truth_t& g, const plant_status_t* status,
                                                       const ctrl_ack_t& ack) {
  if (g.machine != "pmsm" && g.machine != "pmfsm") return std::nullopt;
  const json p = json::parse(g.parameters_json, nullptr, false);
  if (!p.is_object()) return std::nullopt;
  tuner::speed_loop_truth t;
  t.rs_ohm = g.rs_ohm;
  t.ld_h = g.ld_h;
  t.lq_h = g.lq_h;
  t.flux_wb = g.flux_wb;
  t.pole_pairs = g.pole_pairs;
  t.inertia_kgm2 = g.inertia_kgm2;  // rotor + load machine if clutched
  t.friction_nms = g.friction_nms;
  t.coulomb_friction_nm = p.value("coulomb_friction_nm", 0.0);
  t.converter_delay_steps = g.converter_delay_steps;
  t.load_connected = status && status->load_connected && p.contains("load_ke_vs_rad");
  if (t.load_connected) {
    if (p.value("load_coupling", std::string("rigid")) != "rigid") return std::nullopt;
    t.load_ke_vs_rad = p.value("load_ke_vs_rad", 0.0);
    t.load_ra_ohm = p.value("load_ra_ohm", 0.0);
    t.load_la_h = p.value("load_la_h", 0.0);
    t.load_resistance_ohm = kLoadResistanceOhm;
  }
  t.current_sample_time_s = ack.current_sample_time_s;
  t.speed_loop_divider = ack.current_sample_time_s > 0
                             ? static_cast<int>(std::llround(ack.speed_sample_time_s / ack.current_sample_time_s))
                             : 0;
  t.current_kp = ack.applied.current_kp;
  t.current_ki = ack.applied.current_ki;
  t.speed_rad_s = ack.applied.reference;
  if (!t.why_invalid().empty()) return std::nullopt;
  return tuner::speed_loop_model(t);
}

}  // namespace

campaign_request campaign_request::from_json(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("request: expected a JSON object");
  static const char* known[] = {"rig_id", "loop", "delays_samples", "phase_margins_deg", "relay_amplitude",
                                "relay_bias", "filter_tc_s", "estimator", "record_samples", "current_limit_a",
                                "voltage_limit_v", "validate", "step_amplitude", "validation_samples",
                                "experiment_timeout_s", "inner_kp", "inner_ki", "speed_rad_s"};
  for (const auto& [key, value] : j.items()) {
    bool ok = false;
    for (const char* k : known) ok = ok || key == k;
    if (!ok) throw std::invalid_argument(key + ": unknown field");
  }
  campaign_request r;
  auto number = [&](const char* field, double& out, double lo, double hi, bool lo_open) {
    if (!j.contains(field)) return;
    const auto& v = j.at(field);
    if (!v.is_number()) throw std::invalid_argument(std::string(field) + ": expected a number, got " + v.dump());
    const double x = v.get<double>();
    if (!std::isfinite(x) || (lo_open ? x <= lo : x < lo) || x > hi)
      throw std::invalid_argument(std::string(field) + ": expected a value in " + (lo_open ? "(" : "[") + text(lo) +
                                  ", " + text(hi) + "], got " + v.dump());
    out = x;
  };
  auto integer = [&](const char* field, int& out, int lo, int hi) {
    if (!j.contains(field)) return;
    const auto& v = j.at(field);
    if (!v.is_number_integer() || v.get<long long>() < lo || v.get<long long>() > hi)
      throw std::invalid_argument(std::string(field) + ": expected an integer in [" + std::to_string(lo) + ", " +
                                  std::to_string(hi) + "], got " + v.dump());
    out = v.get<int>();
  };
  if (!j.contains("rig_id") || !j.at("rig_id").is_string())
    throw std::invalid_argument("rig_id: expected a string");
  r.rig_id = j.at("rig_id").get<std::string>();
  if (!bus::valid_rig_id(r.rig_id))
    throw std::invalid_argument("rig_id: " + bus::rig_id_expectation(r.rig_id));
  if (j.contains("loop")) {
    const auto& v = j.at("loop");
    const std::string l = v.is_string() ? v.get<std::string>() : "";
    if (l != "scalar" && l != "current_d" && l != "current_q" && l != "speed")
      throw std::invalid_argument("loop: expected scalar, current_d, current_q or speed, got " + v.dump());
    r.loop = l;
  }
  if (j.contains("delays_samples")) {
    const auto& v = j.at("delays_samples");
    if (!v.is_array() || v.empty() || v.size() > 64)
      throw std::invalid_argument("delays_samples: expected an array of 1..64 whole sample counts, got " + v.dump());
    r.delays_samples.clear();
    for (const auto& d : v) {
      if (!d.is_number_integer() || d.get<long long>() < 0 || d.get<long long>() > control::kMaxDelaySamples)
        throw std::invalid_argument("delays_samples: expected whole samples in [0, " +
                                    std::to_string(control::kMaxDelaySamples) + "], got " + d.dump());
      r.delays_samples.push_back(d.get<int>());
    }
  }
  if (j.contains("phase_margins_deg")) {
    const auto& v = j.at("phase_margins_deg");
    if (!v.is_array() || v.empty() || v.size() > 64)
      throw std::invalid_argument("phase_margins_deg: expected an array of 1..64 angles, got " + v.dump());
    r.phase_margins_deg.clear();
    for (const auto& d : v) {
      if (!d.is_number() || !(d.get<double>() > 0.0) || !(d.get<double>() < 90.0))
        throw std::invalid_argument("phase_margins_deg: expected degrees in (0, 90), got " + d.dump());
      r.phase_margins_deg.push_back(d.get<double>());
    }
  }
  number("relay_amplitude", r.relay_amplitude, 0.0, 1e6, true);
  number("relay_bias", r.relay_bias, -1e6, 1e6, false);
  if (j.contains("filter_tc_s")) {
    double tf = 0.0;
    number("filter_tc_s", tf, 0.0, 10.0, false);
    r.filter_tc_s = tf;
  }
  if (j.contains("estimator")) {
    const auto& v = j.at("estimator");
    if (!v.is_string() || (v.get<std::string>() != "fourier" && v.get<std::string>() != "df"))
      throw std::invalid_argument("estimator: expected \"fourier\" or \"df\", got " + v.dump());
    r.estimator = v.get<std::string>();
  }
  integer("record_samples", r.record_samples, 256, 1'000'000);
  number("current_limit_a", r.current_limit_a, 0.0, 1e4, true);
  number("voltage_limit_v", r.voltage_limit_v, 0.0, 1e5, true);
  if (j.contains("validate")) {
    if (!j.at("validate").is_boolean()) throw std::invalid_argument("validate: expected true or false, got " + j.at("validate").dump());
    r.validate = j.at("validate").get<bool>();
  }
  number("step_amplitude", r.step_amplitude, -1e6, 1e6, false);
  if (r.step_amplitude == 0.0) throw std::invalid_argument("step_amplitude: expected a non-zero step");
  integer("validation_samples", r.validation_samples, 64, 1'000'000);
  number("experiment_timeout_s", r.experiment_timeout_s, 0.0, 3600.0, true);
  number("inner_kp", r.inner_kp, 0.0, 1e6, false);
  number("inner_ki", r.inner_ki, 0.0, 1e9, false);
  if (j.contains("speed_rad_s")) {
    const auto& v = j.at("speed_rad_s");
    if (!v.is_number() || !std::isfinite(v.get<double>()) || !(v.get<double>() > 0.0) || v.get<double>() > 1e5)
      throw std::invalid_argument("speed_rad_s: expected an operating speed in (0, 1e5] rad/s, got " + v.dump());
    r.speed_rad_s = v.get<double>();
  }
  // The speed loop's step is, unless asked for, the largest the limits allow
  // (kSpeedStepKickShare); a step asked for is bounded by them too.
  if (r.loop == "speed" && !j.contains("step_amplitude")) r.step_amplitude = 1e6;
  // A relay beyond the loop's own limit is clamped by the controller: its point
  // would describe the clamp, not the plant (the plant's own limits, e.g. the
  // inverter's linear range, are checked against the plant: refusal_on_plant).
  const bool current_loop = r.loop == "current_d" || r.loop == "current_q";
  const double relay_peak = r.relay_amplitude + std::abs(r.relay_bias);
  if (current_loop && relay_peak > r.voltage_limit_v)
    throw std::invalid_argument("relay_amplitude: expected relay_amplitude + |relay_bias| <= voltage_limit_v = " +
                                text(r.voltage_limit_v) + " V (the controller clamps above it), got " + text(relay_peak));
  if (r.loop == "speed" && relay_peak > r.current_limit_a)
    throw std::invalid_argument("relay_amplitude: expected relay_amplitude + |relay_bias| <= current_limit_a = " +
                                text(r.current_limit_a) + " A (the controller clamps above it), got " + text(relay_peak));
  if (r.loop == "speed" && !(r.inner_kp > 0.0))
    throw std::invalid_argument("inner_kp: the speed loop is tuned with the current loop closed: expected the current "
                                "loop's K_p > 0 (tune loop current_q first)");
  if (const std::string why = speed_request_refusal(r); !why.empty()) throw std::invalid_argument(why);
  return r;
}

json campaign_request::to_json() const {
  json j{{"rig_id", rig_id},
          {"loop", loop},
          {"delays_samples", delays_samples},
          {"phase_margins_deg", phase_margins_deg},
          {"relay_amplitude", relay_amplitude},
          {"relay_bias", relay_bias},
          {"estimator", estimator},
          {"record_samples", record_samples},
          {"current_limit_a", current_limit_a},
          {"voltage_limit_v", voltage_limit_v},
          {"validate", validate},
          {"step_amplitude", step_amplitude},
          {"validation_samples", validation_samples},
          {"experiment_timeout_s", experiment_timeout_s},
          {"inner_kp", inner_kp},
          {"inner_ki", inner_ki}};
  if (speed_rad_s > 0.0) j["speed_rad_s"] = speed_rad_s;
  if (filter_tc_s) j["filter_tc_s"] = *filter_tc_s;
  return j;
}

std::string new_campaign_id() {
  std::ostringstream id;
  id << "c-" << std::hex << (realtime::wall_utime() & 0xffffffffffLL);
  return id.str();
}

namespace {

// The campaign engine's runner on the bus (tuner/campaign.hpp, "experiment-
// runner seam"): each relay test and each validation step is a test on the
// rig from rest; the truth comes from the plant's ground truth and the
// controller's acknowledged settings.
class bus_relay_runner {
 public:
  using point = bus_relay_point;
  using validation = step_validation;

  struct context {
    const campaign_request& request;
    rig_link& link;
    store::run_store* store;
    std::int64_t run_id;
    double sample_time_s;      // of the tested loop
    double current_sample_time_s;
    double filter_tc_s;
    // Runs one test from rest and returns its record (see run_campaign).
    std::function<tuner::relay_record(const ctrl_command_t&, int index, int& retries, const ctrl_command_t* settle,
                                      std::int64_t settle_steps)>
        run_test;
    std::function<ctrl_command_t()> base_command;
    const ctrl_ack_t& test_ack;  // the acknowledgement of the last test: the settings it ran with
  };

  explicit bus_relay_runner(context c) : c_(std::move(c)) {}

  bus_relay_point identify(int delay) {
    const campaign_request& req = c_.request;
    const bool speed_loop = req.loop == "speed";
    bus_relay_point p;
    p.index = next_index_++;
    p.delay_samples = delay;
    p.filter_tc_s = c_.filter_tc_s;
    p.estimator = req.estimator == "df" ? tuner::nyquist_estimator::describing_function : tuner::nyquist_estimator::fourier;
    validations_ = 0;
    ctrl_command_t relay = c_.base_command();
    relay.mode = ctrl_command_t::MODE_RELAY;
    relay.relay_amplitude = req.relay_amplitude;
    relay.relay_bias = req.relay_bias;
    relay.relay_delay_samples = delay;
    relay.record_samples = req.record_samples;
    relay.relay_filter_tc_s = c_.filter_tc_s;
    // The speed loop's relay runs about w_0: i_q* = i_q0 +- U (firmware/controller.cpp).
    if (speed_loop) relay.reference = req.speed_rad_s;
    c_.link.event(campaign_id_, "experiment_started", p.index,
                  {{"delay_samples", delay}, {"filter_tc_s", c_.filter_tc_s}, {"relay_amplitude", req.relay_amplitude},
                   {"sample_time_s", c_.sample_time_s}});
    const tuner::relay_record rec = c_.run_test(relay, p.index, p.experiment_retries, nullptr, 0);
    p.sample_time_s = c_.link.record_sample_time_s() > 0 ? c_.link.record_sample_time_s() : c_.sample_time_s;
    if (c_.store)
      c_.store->add_record(c_.run_id, p.index, "relay",
                           {{"sample_time_s", p.sample_time_s}, {"relay_output", rec.relay_output},
                            {"relay_input", rec.relay_input}, {"loop_input", rec.plant_input},
                            {"loop_output", rec.plant_output}});
    tuner::relay_analysis_options opt;
    opt.sample_time_s = p.sample_time_s;
    opt.loop_delay_s = delay * p.sample_time_s;
    opt.filter_tc_s = c_.filter_tc_s;
    p.analysis = tuner::analyze_relay_record(rec, opt);
    if (!p.identified()) return p;
    const tuner::nyquist_point& chosen = *p.chosen();
    // Ground truth (never used to tune): the plant's exact sampled response
    // (the speed loop's: the sampled loop as the firmware runs it, built from
    // the ground truth and the settings the relay test was acknowledged with).
    if (const auto& g = c_.link.truth()) {
      if (speed_loop) {
        if (auto m = true_speed_loop(*g, c_.link.status(), c_.test_ack)) {
          const auto& t = m->truth();
          speed_operating_point op{req.speed_rad_s, t.operating_current_a(), t.inertia_kgm2,
                                   t.equivalent_damping_nms(), t.load_connected, std::nullopt};
          if (!rec.relay_output.empty()) {
            const auto [lo, hi] = std::minmax_element(rec.relay_output.begin(), rec.relay_output.end());
            op.iq0_a_measured = 0.5 * (*lo + *hi);
          }
          p.operating_point = op;
          p.truth_loop = std::make_shared<tuner::sampled_speed_loop>(std::move(*m));
        }
      } else if (const auto plant = true_loop_plant(*g, req.loop)) {
        p.truth_loop = std::make_shared<tuner::sampled_plant_loop>(*plant, p.sample_time_s);
      }
    }
    if (p.truth_loop)
      p.truth = tuner::to_nyquist_point(chosen.omega_rad_s, p.truth_loop->response(chosen.omega_rad_s));
    // A relay that saturated in practice identifies a point of the clipped
    // loop, not of the plant: flagged, and nothing designed on it. The speed
    // loop's relay runs about (i_q0, w_0): symmetric about them.
    tuner::relay_record about_operating_point;
    if (speed_loop) {
      about_operating_point = rec;
      for (double& y : about_operating_point.plant_output) y -= req.speed_rad_s;
    }
    p.saturation =
        check_relay_saturation(speed_loop ? about_operating_point : rec, p.analysis, speed_loop ? 0.0 : req.relay_bias);
    if (p.usable()) {
      omega_min_ = std::min(omega_min_, chosen.omega_rad_s);
      omega_max_ = std::max(omega_max_, chosen.omega_rad_s);
      last_truth_ = p.truth_loop;
    }
    return p;
  }

  const tuner::true_loop* truth(const bus_relay_point& p) const { return p.truth_loop.get(); }
  bool predict_step() const { return true; }

  std::optional<step_validation> validate(const bus_relay_point& p, const bus_design& d) {
    const campaign_request& req = c_.request;
    ctrl_command_t step = c_.base_command();
    step.mode = ctrl_command_t::MODE_STEP;
    step.current_kp = d.design.gains.kp;
    step.current_ki = d.design.gains.ki;
    if (req.loop == "speed") {
      step.speed_kp = d.design.gains.kp;
      step.speed_ki = d.design.gains.ki;
      step.current_kp = req.inner_kp;
      step.current_ki = req.inner_ki;
    }
    step.step_amplitude = req.step_amplitude;
    step.record_samples = req.validation_samples;
    int retries = 0;
    tuner::relay_record srec;
    if (req.loop == "speed") {
      // The step runs about w_0: the designed loop first holds w_0 (from rest,
      // for five periods of the identified point, about its crossover), then
      // the reference steps by dw, bumpless. dw keeps the proportional kick
      // within kSpeedStepKickShare of the relay amplitude.
      const double dw_max = kSpeedStepKickShare * req.relay_amplitude / d.design.gains.kp;
      step.reference = req.speed_rad_s;
      step.step_amplitude = std::copysign(std::min(std::abs(req.step_amplitude), dw_max), req.step_amplitude);
      ctrl_command_t hold = step;
      hold.mode = ctrl_command_t::MODE_CLOSED_LOOP;
      hold.step_amplitude = 0.0;
      hold.record_samples = 0;
      const double settle_s = std::max(0.3, 5.0 * 2.0 * std::numbers::pi / p.chosen()->omega_rad_s);
      const auto settle_steps = static_cast<std::int64_t>(std::ceil(settle_s / c_.current_sample_time_s));
      srec = c_.run_test(step, p.index, retries, &hold, settle_steps);
      for (double& y : srec.plant_output) y -= req.speed_rad_s;  // the step about w_0
    } else {
      srec = c_.run_test(step, p.index, retries, nullptr, 0);
    }
    step_validation v;
    v.measured = measure_step(srec.plant_output, step.step_amplitude, p.sample_time_s);
    v.step_amplitude = step.step_amplitude;
    if (req.loop == "speed" && !srec.plant_input.empty()) {
      double peak = 0.0;
      for (const double i : srec.plant_input) peak = std::max(peak, std::abs(i - srec.plant_input.front()));
      v.peak_current_step_a = peak;
      if (d.scored && d.scored->peak_input_per_unit_step)
        v.predicted_peak_current_step_a = *d.scored->peak_input_per_unit_step * std::abs(step.step_amplitude);
    }
    if (c_.store)
      c_.store->add_record(c_.run_id, p.index * 100 + validations_, "step",
                           {{"sample_time_s", p.sample_time_s}, {"loop_output", srec.plant_output},
                            {"loop_input", srec.plant_input}});
    ++validations_;
    return v;
  }

  void set_campaign_id(const std::string& id) { campaign_id_ = id; }
  // The identified band and the last usable point's truth (the Nyquist plot's true curve).
  double omega_min() const { return omega_min_; }
  double omega_max() const { return omega_max_; }
  const std::shared_ptr<const tuner::true_loop>& last_truth() const { return last_truth_; }

 private:
  context c_;
  std::string campaign_id_;
  int next_index_ = 0;
  int validations_ = 0;  // of the current point (its step records' ids)
  double omega_min_ = 1e300, omega_max_ = 0.0;
  std::shared_ptr<const tuner::true_loop> last_truth_;
};

// The campaign's events and stored points, as the engine reports them.
struct bus_campaign_observer {
  rig_link& link;
  const std::string& campaign_id;
  store::run_store* store;
  std::int64_t run_id;
  json& points;
  void identified(const bus_relay_point& p) { link.event(campaign_id, "point_identified", p.index, point_json(p)); }
  void designed(const bus_relay_point& p, const bus_design& d) {
    link.event(campaign_id, "gains_designed", p.index, design_json(d, p));
  }
  void validated(const bus_relay_point& p, const bus_design& d) {
    link.event(campaign_id, "validation_result", p.index, design_json(d, p));
  }
  void finished(const bus_campaign_point& pt) {
    json point = finished_point_json(pt);
    if (store) store->add_point(run_id, pt.identification.index, point);
    points.push_back(std::move(point));
  }
};

}  // namespace

campaign_outcome run_campaign(const campaign_request& req, const std::string& lcm_url, store::run_store* store,
                              const campaign_observer& observer, const std::atomic<bool>& stop,
                              const std::string& campaign_id) {
  campaign_outcome out;
  out.campaign_id = campaign_id.empty() ? new_campaign_id() : campaign_id;
  // The run's owner shows it is alive (store/run_store.hpp, "interrupted runs").
  auto last_touch = steady_clock::now();
  auto touch_run = [&] {
    if (!store || !out.run_id || steady_clock::now() - last_touch < seconds(1)) return;
    last_touch = steady_clock::now();
    try {
      store->touch_run(out.run_id);
    } catch (const std::exception&) {
      // A busy store is no reason to stop an experiment; the next touch follows.
    }
  };
  rig_link link(lcm_url, req.rig_id, observer, stop, touch_run);
  loss_count losses;
  const std::int8_t loop = loop_code(req.loop);
  const bool current_loop = req.loop == "current_d" || req.loop == "current_q";
  const double t_exp = req.experiment_timeout_s;

  auto base_command = [&] {
    ctrl_command_t c{};
    c.loop = loop;
    if (req.loop == "speed") c.current_kp = req.inner_kp, c.current_ki = req.inner_ki;
    c.current_limit_a = req.current_limit_a;
    c.voltage_limit_v = req.voltage_limit_v;
    return c;
  };
  // Disables the controller; returns its acknowledgement (it carries the
  // loops' sample times).
  auto disable = [&] {
    ctrl_command_t off = base_command();
    off.mode = ctrl_command_t::MODE_DISABLED;
    return link.command(off, 5.0);
  };
  // Disables the controller and resets the plant.
  auto plant_at_rest = [&] {
    const ctrl_ack_t ack = disable();
    scenario_t s{};
    s.reset = 1;
    s.rotor_locked = current_loop ? 1 : 0;
    s.load_resistance_ohm = kLoadResistanceOhm;
    s.mode = scenario_t::MODE_LOCKSTEP;
    s.lockstep_timeout_us = 20000;
    s.watchdog_timeouts = 25;
    s.seed = 1;
    link.scenario(s, 10.0);
    return ack;
  };

  // Runs one test from rest and returns its record. A lost block (a datagram
  // dropped by a starved receiver on a loaded host) makes a record useless for
  // identification: the test is repeated, at most twice, and counted. A lost
  // last block is a gap too: the record's length is known.
  // `settle` (optional): a closed loop run first, for `settle_steps` plant
  // steps, from which `command` continues bumpless (a speed step from w_0).
  ctrl_ack_t test_ack{};  // the acknowledgement of the last test: the settings it ran with
  auto run_test = [&](const ctrl_command_t& command, int index, int& retries, const ctrl_command_t* settle,
                      std::int64_t settle_steps) {
    for (retries = 0;; ++retries) {
      plant_at_rest();
      if (settle) {
        link.command(*settle, 5.0);
        link.wait_plant_steps(settle_steps, t_exp);
      }
      test_ack = link.command(command, 5.0);
      try {
        return link.collect_record(t_exp);
      } catch (const record_gap& gap) {
        ++losses.record_gaps;
        losses.samples_lost += link.record_samples_missing();
        if (retries >= 2) throw campaign_failure(gap.what());
        ++losses.tests_repeated;
        link.event(out.campaign_id, "error", index, {{"error", std::string(gap.what()) + "; repeating the test"}});
      }
    }
  };

  try {
    // Nothing moves before the request is known to fit the plant: the
    // controller is only disabled (its acknowledgement carries the sample
    // times) and the plant is listened to, not reset.
    const ctrl_ack_t first = disable();
    // The filter's default needs the tested loop's sample time, which the
    // controller reports in its acknowledgement.
    const double ts = req.loop == "speed" ? first.speed_sample_time_s : first.current_sample_time_s;
    link.set_sample_times(first.current_sample_time_s, ts);
    const double tf = req.filter_tc_s.value_or(ts / 0.3);
    if (const std::string why = speed_request_refusal(req); !why.empty()) throw campaign_refused(why);
    const plant_facts facts = link.learn_plant(2.5);  // two periods of the ground truth and the heartbeat
    const std::string plant_name = !facts.preset.empty() ? facts.preset : "unknown";
    if (store) out.run_id = store->begin_run({out.campaign_id, req.rig_id, req.loop, plant_name, req.to_json()});
    if (const std::string why = refusal_on_plant(req, facts); !why.empty()) throw campaign_refused(why);
    link.event(out.campaign_id, "campaign_started", -1, {{"request", req.to_json()}, {"run_id", out.run_id}, {"plant", plant_name}});

    bus_relay_runner runner({req, link, store, out.run_id, ts, first.current_sample_time_s, tf, run_test,
                             base_command, test_ack});
    runner.set_campaign_id(out.campaign_id);
    const tuner::campaign_grid grid{req.delays_samples, req.phase_margins_deg,
                                    req.estimator == "df" ? tuner::nyquist_estimator::describing_function
                                                          : tuner::nyquist_estimator::fourier,
                                    req.validate, true};
    tuner::run_relay_campaign(runner, grid, bus_campaign_observer{link, out.campaign_id, store, out.run_id, out.points});
    // The true Nyquist curve around the identified band, for the plot (ground truth).
    if (runner.last_truth() && runner.omega_max() > 0.0)
      out.truth_nyquist = truth_curve_json(*runner.last_truth(), runner.omega_min(), runner.omega_max());
    out.status = "finished";
  } catch (const campaign_stopped&) {
    out.status = "stopped";
    if (observer.stop_reason) out.error = observer.stop_reason();
  } catch (const campaign_refused& e) {
    out.status = "refused";
    out.error = e.what();
  } catch (const std::exception& e) {
    out.status = "failed";
    out.error = e.what();
  } catch (...) {
    out.status = "failed";
    out.error = "unexpected exception";
  }
  // Every way out de-energises the rig, and says what was confirmed. A fault the
  // plant reports meanwhile (its watchdog acting on a silent controller) is
  // named beside the reason the experiment ended.
  out.de_energised = link.de_energise(base_command());
  if (out.de_energised.contains("plant_fault")) {
    const std::string fault = out.de_energised["plant_fault"].get<std::string>();
    if (!out.error.empty() && out.error.find(fault) == std::string::npos) out.error += "; then the plant: " + fault;
  }
  out.losses = losses.to_json();
  if (!out.error.empty()) link.event(out.campaign_id, "error", -1, {{"error", out.error}});
  const json summary{{"status", out.status},
                     {"error", out.error},
                     {"truth_nyquist", out.truth_nyquist},
                     {"losses", out.losses},
                     {"de_energised", out.de_energised}};
  try {
    if (store && out.run_id) store->finish_run(out.run_id, out.status, summary);
  } catch (const std::exception& e) {
    out.error += (out.error.empty() ? "" : "; ") + std::string(e.what());
  }
  link.event(out.campaign_id, "campaign_finished", -1,
             {{"status", out.status}, {"error", out.error}, {"run_id", out.run_id}, {"losses", out.losses}});
  return out;
}

}  // namespace relayrig::rig
