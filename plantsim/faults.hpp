// Injected faults (scenario_t.faults, docs/lcm-contract.md, "Injected faults"):
// the plant's side of them. A scenario's faults are checked whole on the
// housekeeping thread (scenario_refusal); the real-time thread loads them at a
// step boundary into fixed slots, activates each when its trigger holds (at a
// step boundary: armed at_s after the scenario, and its condition), and turns
// the active ones into effects the executive hands on: reading faults to the
// sensors, copies of messages to the link, an open phase, a DC source step and
// a load-torque step to the physics.
//
// Real-time safe: load(), update() and the effect getters allocate nothing.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "bus/scenario_faults.hpp"
#include "plantsim/params.hpp"
#include "plantsim/rng.hpp"
#include "plantsim/sensors.hpp"
#include "relayrig/scenario_t.hpp"

namespace relayrig::plantsim {

/// Why plantsim cannot apply scenario `s` on the plant of `config`, as
/// "<field>: expected <what>, got <value>", or "" when it can: the contract's
/// check of its faults (bus::scenario_faults_refusal), then what this plant
/// cannot have (a sensor, physics or condition fault on the single-channel
/// plant; a DC-link step to 0 V or below). A refused scenario is applied in no
/// part. Not real-time (housekeeping thread).
std::string scenario_refusal(const scenario_t& s, const plant_config& config);

/// One fault of the scenario in force and what became of it.
struct fault_slot {
  scenario_fault_t spec{};
  std::int64_t armed_step = 0;    // first step boundary at which it may become active
  std::int64_t active_step = -1;  // step at which it became active; -1 = not (yet)
};

class fault_injector {
 public:
  /// `link_seed`: the stream of message drop and duplicate draws.
  explicit fault_injector(std::uint64_t link_seed = 0) : link_rng_(link_seed) {}

  /// Replaces the faults with the first num_faults of `s` (checked by
  /// scenario_refusal), armed relative to step `now`. Real-time safe.
  void load(const scenario_t& s, std::int64_t now, double sample_time_s);
  void reseed(std::uint64_t link_seed) { link_rng_.reseed(link_seed); }

  /// At the step boundary `step`: faults armed by now whose condition holds
  /// (|omega_m| [rad/s], largest |phase current| [A] of the true state) become
  /// active. Returns how many did. Real-time safe.
  int update(std::int64_t step, double speed_rad_s, double peak_current_a);
  /// Whether a condition needs the plant's speed and current this boundary.
  bool awaits_condition() const { return awaiting_condition_ > 0; }

  // ---- effects of the active faults ----
  const sensor_faults& sensors() const { return sensors_; }
  int latency_steps() const { return latency_steps_; }
  bool controller_silent() const { return silent_; }
  int open_phase() const { return open_phase_; }  // 0, 1, 2 = a, b, c; -1 none
  double dc_source_step_v() const { return dc_step_v_; }
  double load_torque_step_nm() const { return torque_step_nm_; }
  /// Copies of a message the plant sends (0 dropped, 2 duplicated); draws from the link stream.
  int sensor_copies() { return copies(); }
  /// Times an answer that arrived is taken in (0: ignored, dropped or a silent controller).
  int answer_copies() { return silent_ ? 0 : copies(); }

  std::int64_t request_id() const { return request_id_; }
  int count() const { return count_; }
  const std::array<fault_slot, bus::kMaxScenarioFaults>& slots() const { return slots_; }
  std::int64_t activations() const { return activations_; }  // faults activated since construction
  std::int64_t messages_dropped() const { return dropped_; }
  std::int64_t messages_duplicated() const { return duplicated_; }

 private:
  void recompute_effects();
  int copies();

  std::array<fault_slot, bus::kMaxScenarioFaults> slots_{};
  int count_ = 0;
  int awaiting_condition_ = 0;  // loaded, not yet active, with a condition
  std::int64_t request_id_ = 0;
  std::int64_t activations_ = 0;
  noise_rng link_rng_;
  // effects
  sensor_faults sensors_{};
  int latency_steps_ = 0;
  bool silent_ = false;
  int open_phase_ = -1;
  double dc_step_v_ = 0, torque_step_nm_ = 0;
  double drop_p_ = 0, duplicate_p_ = 0;
  std::int64_t dropped_ = 0, duplicated_ = 0;
};

}  // namespace relayrig::plantsim
