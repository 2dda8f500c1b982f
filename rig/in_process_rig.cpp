#include "rig/in_process_rig.hpp"

#include <algorithm>
#include <stdexcept>

#include "bus/contract.hpp"
#include "plantsim/faults.hpp"
#include "plantsim/presets.hpp"
#include "realtime/clock.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/test_record_t.hpp"

namespace relayrig::rig {
namespace {

// The firmware `rig ctrl` runs for a plant: built for its pole pairs
// (rig/local_rig.hpp) and its current-loop period.
firmware::controller_config firmware_for(const plantsim::plant_config& plant, firmware::firmware_defect defect) {
  firmware::controller_config c;
  c.defect = defect;
  c.current_sample_time_s = plant.sample_time_s;
  if (plant.machine != plantsim::machine_kind::first_order) c.pole_pairs = plant.motor.pole_pairs;
  return c;
}

}  // namespace

in_process_rig::in_process_rig(std::string rig_id, const plantsim::plant_config& plant, std::uint64_t seed,
                               firmware::firmware_defect defect)
    : rig_id_(std::move(rig_id)),
      plant_config_(plant),
      // As `rig ctrl` announces itself (firmware/service.cpp, announced_firmware_id).
      firmware_id_(firmware::default_firmware_id() +
                   (defect == firmware::firmware_defect::none ? "" : "+defect-" + firmware::firmware_defect_name(defect))),
      ex_(plant, seed),
      ctrl_(firmware_for(plant, defect)) {
  namespace ch = bus::channel_name;
  status_channel_ = bus::channel(rig_id_, ch::kPlantStatus);
  truth_channel_ = bus::channel(rig_id_, ch::kGroundTruth);
  heartbeat_channel_ = bus::channel(rig_id_, ch::kHeartbeat);
  ack_channel_ = bus::channel(rig_id_, ch::kCtrlAck);
  record_channel_ = bus::channel(rig_id_, ch::kTestRecord);
  last_inverter_enabled_ = ex_.inverter_enabled();
}

in_process_rig::~in_process_rig() = default;

template <class Msg>
void in_process_rig::send(const std::string& channel, const Msg& m) {
  message out{channel, std::vector<std::uint8_t>(static_cast<std::size_t>(m.getEncodedSize()))};
  if (m.encode(out.bytes.data(), 0, static_cast<int>(out.bytes.size())) < 0) return;
  out_.push_back(std::move(out));
}

void in_process_rig::take(const scenario_t& s) {
  // As plantsim: checked whole, refused whole or applied at this step boundary,
  // and answered by a status at once; the truth follows an applied one.
  last_request_id_ = s.request_id;
  scenario_refusal_ = plantsim::scenario_refusal(s, plant_config_);
  if (scenario_refusal_.empty()) {
    ex_.apply_scenario(s);
    if (s.watchdog_timeouts > 0) watchdog_timeouts_ = s.watchdog_timeouts;
  }
  send_status();
  if (scenario_refusal_.empty()) send_truth();
}

void in_process_rig::take(const ctrl_command_t& c) {
  // The firmware's command_gate and the latch for the next step in one call
  // (firmware/controller.hpp); a repeated request_id gets its cached answer.
  ctrl_ack_t ack{};
  ctrl_.command(c, ack);
  if (ack.accepted && ack.request_id == c.request_id)
    ctrl_state_ = std::string(firmware::mode_name(c.mode)) + " (request " + std::to_string(c.request_id) + ")";
  ack.utime = realtime::wall_utime();
  send(ack_channel_, ack);
}

void in_process_rig::send_status() {
  plant_status_t s{};
  s.utime = realtime::wall_utime();
  s.last_request_id = last_request_id_;
  s.preset = plant_config_.name;
  s.mode = scenario_t::MODE_LOCKSTEP;
  s.step = ex_.step();
  s.time_s = ex_.time_s();
  s.sample_time_s = plant_config_.sample_time_s;
  s.fault_flags = ex_.faults();
  const auto* d = ex_.drive();
  s.trip_cause = d ? d->trip_cause() : (ex_.faults() ? "fault latched" : "");
  s.load_connected = d && d->load_connected() ? 1 : 0;
  s.inverter_enabled = ex_.inverter_enabled() ? 1 : 0;
  s.speed_rad_s = d ? d->state()[plantsim::sx::omega_m_rad_s] : 0.0;
  s.watchdog_trips = watchdog_trips_;
  s.late_commands = ex_.counters().late_commands;
  s.rejected_messages = ex_.counters().rejected + ex_.counters().stale;
  s.realtime_verdict = plant_status_t::REALTIME_NOT_JUDGED;
  s.scenario_refusal = scenario_refusal_;
  const plantsim::fault_injector& fi = ex_.faults_injected();
  s.faults_request_id = fi.request_id();
  s.num_faults = static_cast<std::int8_t>(fi.count());
  for (std::size_t i = 0; i < 16; ++i) {
    const std::int64_t k = i < fi.slots().size() ? fi.slots()[i].active_step : -1;
    s.fault_active_step[i] = k;
    s.fault_active_time_s[i] = k >= 0 ? static_cast<double>(k) * plant_config_.sample_time_s : 0.0;
  }
  send(status_channel_, s);
  last_faults_ = ex_.faults();
  last_inverter_enabled_ = ex_.inverter_enabled();
  last_fault_activations_ = fi.activations();
  next_status_step_ = steps_ + kStatusPeriodSteps;
}

void in_process_rig::send_truth() {
  const auto* d = ex_.drive();
  ground_truth_t g = plantsim::describe_ground_truth(plant_config_, ex_.converter_delay_steps(), d != nullptr,
                                                      d ? d->total_inertia_kgm2() : 0.0,
                                                      d ? d->total_friction_nms() : 0.0);
  g.utime = realtime::wall_utime();
  send(truth_channel_, g);
}

void in_process_rig::send_heartbeat() {
  heartbeat_t h{};
  h.utime = realtime::wall_utime();
  h.rig_id = rig_id_;
  h.role = "ctrl";
  h.contract_version = bus::kContractVersion;
  h.host = "in-process";
  // As `rig ctrl` says it (rig/experiment_checks.hpp reads the sensors it steps).
  h.state = std::string(ex_.scalar() ? "stepping scalar" : "stepping phase") + "; " + ctrl_state_;
  h.firmware_id = firmware_id_;
  send(heartbeat_channel_, h);
  // The plant's ground truth comes with its heartbeat, once a second of plant time.
  send_truth();
  next_heartbeat_step_ = steps_ + static_cast<std::int64_t>(1.0 / plant_config_.sample_time_s);
}

void in_process_rig::step() {
  // Lockstep (plantsim/executive.hpp): the controller answers the sensors of
  // step k at once; step k integrates with the answer to sensors k - d.
  // Injected message faults (bus::link_tap) in plant time: each send of a
  // datagram draws its copies; a lost one is sent again on the plant's timeout
  // (the sensors re-published, the controller answering again from its cache),
  // at most watchdog_timeouts times.
  auto gets_through = [this](auto copies) {
    for (int attempt = 0; attempt <= watchdog_timeouts_; ++attempt)
      if (const int n = copies(); n > 0) return n;
    return 0;
  };
  const std::int64_t k = ex_.step();
  const auto slot = static_cast<std::size_t>(k & 3);
  answered_step_[slot] = -1;
  if (gets_through([this] { return ex_.sensor_copies(); }) > 0) {
    if (ex_.scalar()) {
      ex_.fill(scalar_sensors_);
      ctrl_.step_scalar(scalar_sensors_, scalar_answers_[slot]);
    } else {
      ex_.fill(phase_sensors_);
      ctrl_.step_phase(phase_sensors_, phase_answers_[slot]);
    }
    answered_step_[slot] = k;
    if (ctrl_.record_ready()) {
      send(record_channel_, ctrl_.record_block());
      ctrl_.record_taken();
    }
  }
  const std::int64_t j = ex_.awaited_answer();
  if (j >= 0 && !ex_.command_ready()) {
    const auto answered = static_cast<std::size_t>(j & 3);
    const int copies = answered_step_[answered] == j ? gets_through([this] { return ex_.answer_copies(); }) : 0;
    for (int c = 0; c < copies; ++c) {  // a duplicate is dropped by the plant's order check
      if (ex_.scalar())
        ex_.accept(scalar_answers_[answered]);
      else
        ex_.accept(phase_answers_[answered]);
    }
    if (copies == 0) {
      // watchdog_timeouts timeouts without the answer: the plant's lockstep watchdog
      // (counted once while it stays latched).
      if ((ex_.faults() & bus::kFaultWatchdog) == 0) ++watchdog_trips_;
      ex_.watchdog();
    }
  }
  ex_.advance();
  ++steps_;
  // Reported at once, as plantsim does: a trip, an injected fault that became
  // active, the inverter switching; otherwise every status period.
  if (ex_.faults() != last_faults_ || ex_.inverter_enabled() != last_inverter_enabled_ ||
      ex_.faults_injected().activations() != last_fault_activations_ || steps_ >= next_status_step_)
    send_status();
  if (steps_ >= next_heartbeat_step_) send_heartbeat();
}

std::vector<in_process_rig::message> in_process_rig::advance() {
  if (steps_ == 0 && next_heartbeat_step_ == 0) {
    send_heartbeat();
    send_status();
  }
  for (std::int64_t n = 0; n < kMinStepsPerWait || (out_.empty() && n < kMaxStepsPerWait); ++n) step();
  std::vector<message> out;
  out.swap(out_);
  return out;
}

plantsim::plant_config in_process_preset(const std::string& name) {
  const std::vector<std::string> known = plantsim::preset_names();
  if (std::find(known.begin(), known.end(), name) == known.end()) {
    std::string list;
    for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
    throw std::invalid_argument("preset: expected one of " + list + ", got \"" + name + "\"");
  }
  return plantsim::load_preset(name);
}

in_process_rig& in_process_rigs::add(const std::string& rig_id, const plantsim::plant_config& plant, std::uint64_t seed,
                                     firmware::firmware_defect defect) {
  std::lock_guard lock(mutex_);
  auto [it, inserted] = rigs_.try_emplace(rig_id);
  if (!inserted) throw std::invalid_argument("rig_id: '" + rig_id + "' is already an in-process rig");
  it->second = std::make_unique<in_process_rig>(rig_id, plant, seed, defect);
  return *it->second;
}

in_process_rig* in_process_rigs::find(const std::string& rig_id) {
  std::lock_guard lock(mutex_);
  const auto it = rigs_.find(rig_id);
  return it == rigs_.end() ? nullptr : it->second.get();
}

int in_process_port::wait(std::chrono::microseconds) {
  int n = 0;
  for (const auto& m : rig_.advance()) {
    const bus::message_info info{m.channel.c_str(), realtime::wall_utime()};
    for (const auto& sub : dispatch_.subscriptions())
      if (sub->channel == m.channel) dispatch_.deliver(*sub, m.bytes.data(), m.bytes.size(), info), ++n;
  }
  return n;
}

}  // namespace relayrig::rig
