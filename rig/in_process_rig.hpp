#pragma once
// A rig simulated inside the orchestrator's process (`rig tune --in-process`):
// plantsim's plant executive and the emulated firmware's controller, stepped
// in lockstep by the campaign's own thread, with no bus and no other process.
// The campaign talks to it through the same rig_link (rig/rig_link.hpp) as to
// a rig on the bus: an in_process_port stands where the LCM instance does, and
// the rig answers with the messages plantsim and `rig ctrl` send (ctrl_ack_t,
// plant_status_t, ground_truth_t, heartbeat_t, test_record_t), encoded and
// decoded as on the bus. The fast path for sweeps: the plant advances only
// while the campaign waits, as fast as one core steps it.
//
// The same plant and firmware code runs as over the bus, with the same
// presets, seeds and lockstep pipeline (plantsim/executive.hpp: the answer to
// sensors k acts during step k + d), so a campaign gives the same points.
// Injected faults act as in lockstep over the bus, in plant time: a datagram
// the link's faults drop is re-sent on the plant's timeout until it gets
// through, and watchdog_timeouts losses in a row (controller_silent: the first)
// trip the plant's watchdog while its clock stands still. What does not exist
// here: the lease (the campaign and the controller cannot lose each other) and
// the wall-clock timeouts themselves. Not real-time; one thread.
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "bus/dispatch.hpp"
#include "firmware/config.hpp"
#include "firmware/controller.hpp"
#include "plantsim/executive.hpp"
#include "plantsim/params.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "relayrig/scenario_t.hpp"

namespace relayrig::rig {

class in_process_rig {
 public:
  // A plant of `plant` (seed `seed`, as `plantsim run --seed`) and the emulated
  // firmware built as `rig ctrl` builds it for that preset.
  // firmware `defect` as `rig ctrl --defect` builds it in (its firmware id says so).
  in_process_rig(std::string rig_id, const plantsim::plant_config& plant, std::uint64_t seed = 1,
                 firmware::firmware_defect defect = firmware::firmware_defect::none);
  ~in_process_rig();
  in_process_rig(const in_process_rig&) = delete;
  in_process_rig& operator=(const in_process_rig&) = delete;

  const std::string& rig_id() const { return rig_id_; }
  const plantsim::plant_config& plant_config() const { return plant_config_; }
  std::int64_t steps() const { return steps_; }
  std::int64_t watchdog_trips() const { return watchdog_trips_; }

  // What the campaign sends: a scenario (checked whole, then applied at the
  // step boundary, as plantsim does) and a controller command (validated and
  // latched for the next step by the firmware's own command_gate).
  void take(const scenario_t& s);
  void take(const ctrl_command_t& c);

  // One message for the campaign: its channel and its encoded bytes.
  struct message {
    std::string channel;
    std::vector<std::uint8_t> bytes;
  };
  // Steps the plant and the controller in lockstep for at least
  // kMinStepsPerWait steps and until a message for the campaign is out (at most
  // kMaxStepsPerWait steps: one status period always gives one), and hands over
  // what is out.
  std::vector<message> advance();

  // Plant steps per status report: 10 ms of plant time, as plantsim reports.
  static constexpr std::int64_t kStatusPeriodSteps = 125;
  static constexpr std::int64_t kMaxStepsPerWait = kStatusPeriodSteps;
  // The plant goes on stepping while the campaign and the controller exchange
  // a command and its answer: over the bus that takes milliseconds, and a plant
  // reset keeps the commands already in the converter's pipeline (lockstep rule
  // 5, plantsim/executive.cpp), which the disabled controller's answers flush
  // meanwhile. Without these steps a test would start with the previous test's
  // last voltage still in flight (its step measured 11 points above the bus's).
  // 2 ms of plant time, the order of one handshake over LCM.
  static constexpr std::int64_t kMinStepsPerWait = 25;

 private:
  void step();
  void send_status();
  void send_truth();
  void send_heartbeat();
  template <class Msg>
  void send(const std::string& channel, const Msg& m);

  std::string rig_id_;
  plantsim::plant_config plant_config_;
  std::string firmware_id_;
  plantsim::plant_executive ex_;
  firmware::controller ctrl_;
  std::vector<message> out_;
  std::string status_channel_, truth_channel_, heartbeat_channel_, ack_channel_, record_channel_;
  // The controller's answers by the step of the sensors they answer (two in flight at most).
  phase_sensors_t phase_sensors_{};
  scalar_sensors_t scalar_sensors_{};
  phase_actuation_t phase_answers_[4]{};
  scalar_actuation_t scalar_answers_[4]{};
  std::int64_t answered_step_[4] = {-1, -1, -1, -1};  // the sensors each slot's answer answers (-1: none)
  int watchdog_timeouts_ = 25;                          // scenario_t.watchdog_timeouts in force
  std::int64_t watchdog_trips_ = 0;
  std::int64_t steps_ = 0;
  std::int64_t last_request_id_ = 0;
  std::string scenario_refusal_;
  std::int32_t last_faults_ = 0;
  bool last_inverter_enabled_ = false;
  std::int64_t last_fault_activations_ = 0;
  std::int64_t next_status_step_ = 0, next_heartbeat_step_ = 0;
  std::string ctrl_state_ = "disabled";
};

// The plant of a shipped preset, for an in-process rig; throws
// std::invalid_argument "preset: expected one of <names>, got \"<name>\"" for
// one plantsim does not ship (the CLIs' bad input, before anything starts).
plantsim::plant_config in_process_preset(const std::string& name);

// The local rigs of `rig tune --in-process` and `rig accept --in-process`, by rig id. Thread-safe: a campaign
// on several rigs runs one thread per rig, each on its own rig.
class in_process_rigs {
 public:
  // Adds a rig; throws std::invalid_argument if the id is taken.
  in_process_rig& add(const std::string& rig_id, const plantsim::plant_config& plant, std::uint64_t seed = 1,
                      firmware::firmware_defect defect = firmware::firmware_defect::none);
  // The rig of that id, or null.
  in_process_rig* find(const std::string& rig_id);

 private:
  std::mutex mutex_;
  std::map<std::string, std::unique_ptr<in_process_rig>> rigs_;
};

// Where rig_link's LCM instance stands for an in-process rig: the same
// subscribe / publish / wait, delivered through the bus's own message_dispatch
// (decoded from bytes as on the bus).
class in_process_port {
 public:
  explicit in_process_port(in_process_rig& rig) : rig_(rig) {}

  template <class Msg, class Handler>
  void subscribe(const std::string& channel, Handler on_message) {
    dispatch_.add<Msg>(channel, std::move(on_message));
  }
  // Commands and scenarios go to the rig; everything else (the campaign's
  // events) has no listener here.
  template <class Msg>
  bool publish(const std::string&, const Msg& msg) {
    if constexpr (std::is_same_v<Msg, scenario_t> || std::is_same_v<Msg, ctrl_command_t>) rig_.take(msg);
    return true;
  }
  // Advances the rig (in_process_rig::advance) and dispatches what it sent;
  // the timeout is of no use to a plant that steps only now.
  int wait(std::chrono::microseconds timeout);

 private:
  in_process_rig& rig_;
  bus::message_dispatch dispatch_;
};

}  // namespace relayrig::rig
