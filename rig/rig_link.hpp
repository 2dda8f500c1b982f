#pragma once
// The orchestrator's view of one rig on the bus, shared by tuning campaigns
// (rig/campaign.hpp) and acceptance runs (rig/accept/runner.hpp): scenarios sent
// and answered, commands acknowledged and armed under a lease that the link
// renews while it waits, the full-rate test record collected block by block,
// and the way out that de-energises the rig (docs/lcm-contract.md, "Lease" and
// "Faults end experiments"). Not real-time; one thread.
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "firmware/config.hpp"
#include "realtime/clock.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scenario_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "rig/campaign.hpp"
#include "rig/experiment_checks.hpp"
#include "rig/in_process_rig.hpp"
#include "rig/relay_point.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::rig {

// A failure of an experiment with the reason a user reads.
struct campaign_failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct campaign_stopped {};
// A request that cannot work on this plant: refused before anything moved.
struct campaign_refused : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// How an experiment (a campaign, a preparation step) ended: "finished",
// "stopped" (the stop flag; the observer's reason), "refused" (did not fit the
// plant; nothing moved) or "failed", with the reason a user reads.
struct experiment_end {
  std::string status = "finished";
  std::string error;
};
template <class Body>
experiment_end run_experiment(Body&& body, const campaign_observer& observer) {
  try {
    body();
    return {};
  } catch (const campaign_stopped&) {
    return {"stopped", observer.stop_reason ? observer.stop_reason() : std::string()};
  } catch (const campaign_refused& e) {
    return {"refused", e.what()};
  } catch (const std::exception& e) {
    return {"failed", e.what()};
  } catch (...) {
    return {"failed", "unexpected exception"};
  }
}

// The plant at rest for the next test: reset (seed 1), lockstep with the
// plant's watchdog (25 timeouts of 20 ms), the rotor locked (current loops) or
// free, the DC load machine clutched in (seed 1 Fig. 17) or out, through
// kLoadResistanceOhm (rig/relay_point.hpp).
inline scenario_t rest_scenario(bool rotor_locked, bool load_connected) {
  scenario_t s{};
  s.reset = 1;
  s.rotor_locked = rotor_locked ? 1 : 0;
  s.load_connected = load_connected ? 1 : 0;
  s.load_resistance_ohm = kLoadResistanceOhm;
  s.mode = scenario_t::MODE_LOCKSTEP;
  s.lockstep_timeout_us = 20000;
  s.watchdog_timeouts = 25;
  s.seed = 1;
  return s;
}
struct record_gap : campaign_failure {
  using campaign_failure::campaign_failure;
};

// ctrl_command_t.LOOP_* of "scalar", "current_d", "current_q", "speed" (LOOP_SPEED for anything else).
std::int8_t loop_code(const std::string& loop);

// Names of the fault bits joined by "+" ("over_current+watchdog"; "fault" for none known).
std::string fault_names(std::int32_t flags);
// "over_current: phase current 31.25 A > 30 A at step 5593 (t = 0.447 s) (plant fault_flags 0x01)".
std::string plant_fault_reason(const plant_status_t& status);

namespace link_detail {
using namespace std::chrono;
using json = nlohmann::json;

// A number with every digit, for messages.
inline std::string text(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

// A duration for a message, to 10 ms.
inline std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f s", s);
  return buf;
}
// How the campaign watches an armed experiment (docs/lcm-contract.md, "Lease"
// and "Faults end experiments"). The keep-alive re-sends the command in force at
// 10 Hz. Ten unanswered renewals in a row make the controller silent: fewer
// are lost in bursts on a loaded host (every LCM udpm socket receives the
// whole group's traffic, and a starved reader drops datagrams), and a lockstep
// plant's watchdog (25 timeouts of 20 ms = 0.5 s) has disabled the inverter by
// then; this is the guard for a plant without one (realtime, a real bench).
inline constexpr auto kKeepAlivePeriod = milliseconds(100);
inline constexpr double kControllerSilenceS = 1.0;
// A plant that stops reporting for 20 status periods (a lockstep plant that
// stopped cannot move anything, but a real bench's bridge can fail while its
// inverter runs). Shorter limits ended campaigns on a loaded host (soak: 1 in 50
// at 0.5 s) when the campaign's socket dropped status datagrams.
inline constexpr double kPlantSilenceS = 2.0;
// After a trip, the controller's last block of the record follows the plant's
// status at once (lockstep: the next sensors carry the fault); this bounds the wait.
inline constexpr double kTripRecordWaitS = 0.5;
inline constexpr double kDeEnergiseS = 2.0;    // bound of the wait for MODE_DISABLED's acknowledgement and the inverter off

// The campaign's own view of one rig on the bus.
class rig_link {
 public:
  // The rig `rig_id` at `at`: on the bus (throws bus::bus_error if LCM refuses
  // the URL), or in this process (throws std::invalid_argument if there is no
  // in-process rig of that id).
  rig_link(const rig_endpoint& at, const std::string& rig_id, const campaign_observer& obs,
           const std::atomic<bool>& stop, std::function<void()> on_poll)
      : rig_(rig_id), observer_(obs), stop_(stop), on_poll_(std::move(on_poll)) {
    if (at.in_process) {
      in_process_rig* rig = at.in_process->find(rig_id);
      if (!rig) throw std::invalid_argument("rig_id: no in-process rig '" + rig_id + "'");
      port_ = std::make_unique<in_process_port>(*rig);
    } else {
      lcm_ = std::make_unique<bus::lcm_bus>(at.lcm_url);
    }
    namespace ch = bus::channel_name;
    subscribe<ctrl_ack_t>(bus::channel(rig_, ch::kCtrlAck), [this](const ctrl_ack_t& a, const bus::message_info&) {
      if (a.request_id == awaited_request_) ack_ = a, have_ack_ = true;
      if (armed_ && a.request_id == armed_->request_id) {
        last_armed_ack_ = steady_clock::now();
        if (!a.accepted && lease_refusal_.empty()) lease_refusal_ = a.reason;
      }
    });
    subscribe<plant_status_t>(bus::channel(rig_, ch::kPlantStatus),
                                   [this](const plant_status_t& s, const bus::message_info&) {
                                     status_ = s, have_status_ = true, ++statuses_;
                                     last_status_ = steady_clock::now();
                                     if (mark_status_step_) record_floor_step_ = s.step, mark_status_step_ = false;
                                   });
    subscribe<ground_truth_t>(bus::channel(rig_, ch::kGroundTruth),
                                   [this](const ground_truth_t& g, const bus::message_info&) { truth_ = g; });
    subscribe<heartbeat_t>(bus::channel(rig_, ch::kHeartbeat), [this](const heartbeat_t& h, const bus::message_info&) {
      if (h.role == "ctrl")
        ctrl_state_ = h.state, ctrl_firmware_id_ = h.firmware_id, last_ctrl_heartbeat_ = steady_clock::now(),
        have_ctrl_heartbeat_ = true;
    });
    subscribe<test_record_t>(bus::channel(rig_, ch::kTestRecord),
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
      publish(scenario_channel_, s);
      ok = wait_until([&] { return have_status_ && status_.last_request_id == s.request_id; },
                      std::min(1.0, timeout_s - waited));
    }
    if (!ok)
      throw campaign_failure("plant: no plant_status_t answering scenario " + std::to_string(s.request_id) + " on " +
                             bus::channel(rig_, bus::channel_name::kPlantStatus) + " within " + text(timeout_s) +
                             " s: is plantsim running for rig '" + rig_ + "'?" + silence_hints());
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
      publish(command_channel_, c);
      acked = wait_until([&] { return have_ack_; }, std::min(1.0, timeout_s - waited));
    }
    if (!acked)
      throw campaign_failure("controller: no ctrl_ack_t for command " + std::to_string(c.request_id) + " on " +
                             bus::channel(rig_, bus::channel_name::kCtrlAck) + " within " + text(timeout_s) +
                             " s: is the controller under test (rig ctrl) running?" + silence_hints());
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
        if (steady_clock::now() >= next_send) publish(command_channel_, off), next_send += kKeepAlivePeriod;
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
                             std::to_string(record_.plant_output.size()) + " samples)" + silence_hints());
    if (!record_error_.empty()) {
      // A record ended short may have been ended by a trip (contract 4: the
      // controller ends it at the first sensors that carry a fault), whose status
      // can come after the last block: then the trip ends the experiment, not a gap.
      wait_until([&] { return plant_tripped(); }, kTripRecordWaitS);
      if (plant_tripped()) throw campaign_failure(plant_fault_reason(status_));
      throw record_gap(record_error_);
    }
    return record_;
  }

  // The plant has latched a fault since the last reset scenario.
  bool plant_tripped() const {
    return have_status_ && reset_request_ >= 0 && status_.last_request_id == reset_request_ && status_.fault_flags != 0;
  }

  // collect_record() for a test that may end in a trip (an acceptance case that
  // expects one): a plant fault ends the wait instead of the experiment, and the
  // controller ends its record at the first sensors that carry the fault
  // (contract 4), so the record holds the samples up to the trip: its last block
  // is waited for (bounded; a trip on a block boundary sends none). Throws on a
  // timeout, or on a gap in a record that was not ended by a trip.
  tuner::relay_record collect_record_or_trip(double timeout_s) {
    struct restore {
      bool& flag;
      ~restore() { flag = false; }
    } guard{trips_end_waits_};
    trips_end_waits_ = true;
    if (!wait_until([&] { return record_done_ || plant_tripped() || record_end_overdue(); }, timeout_s))
      throw campaign_failure("controller: test record of command " + std::to_string(record_request_) +
                             " incomplete after " + text(timeout_s) + " s (" +
                             std::to_string(record_.plant_output.size()) + " samples)" + silence_hints());
    if (plant_tripped()) {
      wait_until([&] { return record_done_; }, kTripRecordWaitS);
      return record_;
    }
    // A record ended short by a trip can come before the plant's status that
    // reports the trip (another process, another socket): wait for it, bounded.
    if (!record_error_.empty() && wait_until([&] { return plant_tripped(); }, kTripRecordWaitS)) return record_;
    if (!record_error_.empty()) throw record_gap(record_error_);
    return record_;
  }

  // The controller's firmware id (heartbeat_t.firmware_id, contract 4), once a
  // heartbeat of role "ctrl" came (bounded wait; they come once a second); "" if
  // none came or it announces none.
  std::string controller_firmware_id(double timeout_s) {
    wait_until([&] { return have_ctrl_heartbeat_; }, timeout_s);
    return ctrl_firmware_id_;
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
    publish(events_channel_, e);
    if (observer_.on_event) observer_.on_event(kind, point, payload);
  }

  const std::optional<ground_truth_t>& truth() const { return truth_; }
  const plant_status_t* status() const { return have_status_ ? &status_ : nullptr; }

 private:
  // The transport: liblcm, or the in-process rig's port (the same calls).
  template <class Msg, class Handler>
  void subscribe(const std::string& channel, Handler on_message) {
    if (port_) port_->subscribe<Msg>(channel, std::move(on_message));
    else lcm_->subscribe<Msg>(channel, std::move(on_message));
  }
  template <class Msg>
  void publish(const std::string& channel, const Msg& msg) {
    if (port_) port_->publish(channel, msg);
    else lcm_->publish(channel, msg);
  }
  void poll() {
    if (port_) {
      port_->wait(milliseconds(10));
    } else {
      lcm_->wait(milliseconds(10));
      // A rejected message (with a bus key: a refused record) is logged with its channel; rig tune's output counts them.
      if (const std::string report = lcm_->rejections_report(); !report.empty()) spdlog::warn("rig '{}': {}", rig_, report);
    }
    if (on_poll_) on_poll_();
  }
  // What the rig's peers said that may explain a silence: a bus key one end
  // lacks or does not share shows here, not only as the timeout it causes.
  std::string silence_hints() const {
    std::string s;
    if (!ctrl_state_.empty()) s += "; rig ctrl's heartbeat says: " + ctrl_state_;
    if (have_status_ && status_.rejected_messages > 0)
      s += "; the plant rejected " + std::to_string(status_.rejected_messages) + " messages";
    if (lcm_)
      if (const bus::auth_refusals r = lcm_->auth_refused(); r.total() > 0) s += "; here, " + bus::auth_refusal_text(r);
    return s;
  }

  // Renews the lease of the armed command and ends the experiment on a fault.
  void watch_experiment() {
    if (!armed_) return;
    const auto now = steady_clock::now();
    if (now - last_keep_alive_ >= kKeepAlivePeriod) {
      last_keep_alive_ = now;
      publish(command_channel_, *armed_);  // same request_id: the gate answers from its cache
    }
    if (!trips_end_waits_ && have_status_ && status_.last_request_id == reset_request_ && status_.fault_flags != 0)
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

  std::unique_ptr<bus::lcm_bus> lcm_;      // on the bus
  std::unique_ptr<in_process_port> port_;  // or in this process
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
  std::string ctrl_firmware_id_;
  bool have_ctrl_heartbeat_ = false;
  bool trips_end_waits_ = false;  // collect_record_or_trip: a plant fault ends the wait, not the experiment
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

}  // namespace link_detail

using link_detail::rig_link;

}  // namespace relayrig::rig
