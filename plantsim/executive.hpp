// The I/O-free core of `plantsim run`: one plant (drive or first-order), its
// sensors, the converter's command pipeline and the gate that validates
// actuation. The LCM loop (run.hpp) only moves messages in and out of it.
//
// Pipeline: the answer to sensors of step j acts during step j + d, where d is
// the preset's converter_delay_steps (1 for a drive, 0 for the first-order
// plant). advance() integrates step k with the command held for k; when none
// arrived (a late controller in realtime mode) the last command is held.
//
// Injected faults (faults.hpp) act here: the sensor faults and message latency
// in fill(), the message faults as the link's tap (sensor_copies,
// answer_copies), the physics faults on the drive plant; each is activated at a
// step boundary (advance(), apply_scenario()).
//
// Real-time safe: fill(), accept(), advance(), apply_scenario() and the tap
// allocate nothing and lock nothing.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>

#include "bus/lockstep.hpp"
#include "plantsim/faults.hpp"
#include "plantsim/first_order.hpp"
#include "plantsim/params.hpp"
#include "plantsim/plant.hpp"
#include "plantsim/sensors.hpp"
#include "relayrig/ground_truth_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "relayrig/scenario_t.hpp"

namespace relayrig::plantsim {

enum class actuation_verdict {
  accepted,
  duplicate,     // an answer to a step whose answer is already held (retransmit echo): dropped
  stale,         // an answer older than one already accepted (reordered on the bus): dropped
  future_step,   // an answer to a step never published: bad-command fault, dropped
  non_finite,    // NaN or Inf in a command: bad-command fault, never integrated
  out_of_range,  // unknown command_kind or a duty outside [0, 1]: bad-command fault, dropped
};
const char* to_string(actuation_verdict v);

struct executive_counters {
  std::int64_t accepted = 0;
  std::int64_t duplicates = 0;
  std::int64_t stale = 0;
  std::int64_t rejected = 0;       // future, non-finite, out-of-range (each also a fault)
  std::int64_t late_commands = 0;  // periods that began without their command (last one held)
  std::int64_t experiments = 0;    // resets so far (the experiment index of the noise seed)
};

class plant_executive final : public bus::link_tap {
 public:
  plant_executive(const plant_config& config, std::uint64_t run_seed);
  ~plant_executive();

  bool scalar() const { return fo_ != nullptr; }
  int converter_delay_steps() const { return delay_; }
  std::int64_t step() const;
  double time_s() const;
  std::int32_t faults() const;
  /// The inverter (or the single-channel plant's input) is switching: the
  /// command in force enables it and no fault is latched.
  bool inverter_enabled() const;

  /// Sensors of the current step k (the plant's state at the start of period k).
  void fill(phase_sensors_t& s);
  void fill(scalar_sensors_t& s);

  /// Validates an answer to sensors of step `answers_step`; an accepted answer
  /// becomes the command of step answers_step + delay.
  actuation_verdict accept(const phase_actuation_t& a);
  actuation_verdict accept(const scalar_actuation_t& a);

  /// True when the command that acts during the current step is held.
  bool command_ready() const { return latched_step_ == step() || slot_for(step()).acts_on_step == step(); }
  /// The step whose answer the current step needs (step - delay), or -1 at the start.
  std::int64_t awaited_answer() const { return step() - delay_; }

  /// Takes the command of the current step now, at the start of its period:
  /// a command that arrives later is too late for this period (a real
  /// inverter loads its compare registers at the period start). Without an
  /// answer the last command is held and counted late. Called by the realtime
  /// loop at each deadline; advance() calls it if it was not.
  void latch();

  /// Integrates the current step with its latched command and moves on.
  void advance();

  /// Latches the watchdog fault (controller silent): inverter disabled.
  void watchdog();

  /// Applies a scenario at a step boundary (reset, clutch, load, lock, seed, and
  /// its faults, which replace those in force; at_s counts from now). The
  /// scenario must have passed scenario_refusal(s, config()).
  void apply_scenario(const scenario_t& s);

  /// The link's message faults (bus::link_tap): copies of a sensor message to
  /// send, times an arrived answer is taken in. Real-time safe.
  int sensor_copies() override { return faults_.sensor_copies(); }
  int answer_copies() override { return faults_.answer_copies(); }
  const fault_injector& faults_injected() const { return faults_; }

  const executive_counters& counters() const { return counters_; }
  drive_plant* drive() { return drive_.get(); }
  const drive_plant* drive() const { return drive_.get(); }
  first_order_plant* first_order() { return fo_.get(); }
  const plant_config& config() const { return config_; }

 private:
  struct held_command {
    std::int64_t acts_on_step = -1;
    drive_command drive{};
    double u = 0;
    bool enabled = false;  // single-channel plant: scalar_actuation_t.enable
  };
  void bad_command(const char* cause);
  /// Activates the faults whose trigger holds now and hands their effects on.
  void update_faults();
  void hand_on_fault_effects();
  /// accepted if answer j is the next one in order; otherwise the verdict (counted).
  actuation_verdict check_order(std::int64_t j);
  // Answers may arrive one step ahead of their use (two in flight): a small ring
  // of held commands keyed by the step they act on.
  held_command& slot_for(std::int64_t k) { return pending_[static_cast<std::size_t>(k & 3)]; }
  const held_command& slot_for(std::int64_t k) const { return pending_[static_cast<std::size_t>(k & 3)]; }

  plant_config config_;
  std::unique_ptr<drive_plant> drive_;
  std::unique_ptr<first_order_plant> fo_;
  std::unique_ptr<drive_sensors> sensors_;
  int delay_ = 1;
  std::uint64_t run_seed_ = 0;
  std::array<held_command, 4> pending_{};
  held_command last_{};    // the command in force
  held_command newest_{};  // the newest accepted command (for a late period)
  std::int64_t newest_published_ = -1;
  std::int64_t latched_step_ = -1;
  std::int64_t newest_accepted_ = -1;
  std::int32_t fo_faults_ = 0;
  executive_counters counters_{};
  fault_injector faults_;
  // The last samples as measured, by step modulo the size, for message_latency:
  // sensors of step k report the sample of step k - N.
  static constexpr std::size_t kHistory = 128;
  static_assert(kHistory > bus::kMaxFaultLatencySteps);
  std::array<std::int64_t, kHistory> history_step_{};
  std::array<phase_sample, kHistory> phase_history_{};
  std::array<double, kHistory> scalar_history_{};
};

/// The plant's ground truth as plantsim publishes it (ground_truth_t; never a
/// sensor): the preset's parameters, with the inertia and friction in force
/// (the load machine's share while it is clutched). utime is left 0.
ground_truth_t describe_ground_truth(const plant_config& c, int converter_delay_steps, bool drive, double inertia_kgm2,
                                     double friction_nms);

}  // namespace relayrig::plantsim
