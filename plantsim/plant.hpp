// drive_plant: the drive hardware advanced one control period at a time. Owns
// the continuous state (drive_model) and the discrete state: clutch, rotor
// lock, diode conduction, brake chopper, latched protection faults. Discrete
// changes happen between substeps (protection, diodes, chopper) or at a step
// boundary (scenario: clutch, lock, load). Losses of discrete events (clutch
// impact, diode turn-off of a residual current) are booked so that the energy
// balance stays closed.
//
// Real-time safe after construction: step(), the setters and the getters
// allocate nothing and lock nothing (tests/plantsim/zero_allocation_test.cpp).
#pragma once

#include <array>
#include <cstdint>

#include "plantsim/drive_model.hpp"
#include "plantsim/params.hpp"

namespace relayrig::plantsim {

/// The command that acts during one control period.
struct drive_command {
  inverter_command command = inverter_command::disabled;
  double vd_v = 0, vq_v = 0;    // ideal_dq
  double pole_v[3] = {0, 0, 0};  // pole_voltages, relative to the DC-link midpoint [V]
};

/// Energy account since the last reset [J].
struct energy_account {
  double terminal_in_j = 0;       // delivered into the machine terminals by the inverter
  double stator_cu_j = 0;
  double friction_j = 0;
  double load_torque_work_j = 0;
  double shaft_damping_j = 0;
  double armature_cu_j = 0;
  double load_resistor_j = 0;
  double discrete_loss_j = 0;     // clutch impacts, rotor lock, diode turn-off
  double stored_j = 0;            // magnetic + cogging + kinetic + spring now
  double stored_initial_j = 0;    // at reset (or set_state)
  double machine_residual_j = 0;  // terminal_in - losses - work - (stored - stored_initial)
  // DC link (capacitor link only)
  double source_in_j = 0, source_loss_j = 0, brake_j = 0, capacitor_delta_j = 0;
  double link_residual_j = 0;     // source_in - source_loss - brake - terminal_in - capacitor_delta
};

class drive_plant {
 public:
  explicit drive_plant(const plant_config& config);

  /// Rest: zero state, faults cleared, scenario settings from the preset. The
  /// step counter and plant time go on (docs/lcm-contract.md, lockstep rule 5:
  /// step indices never repeat within a plant process).
  void reset();

  /// Scenario settings; take effect from the next step (call at a step boundary).
  void set_load_connected(bool connected);
  void set_load_resistance(double ohm);
  void set_load_torque(double nm);
  void set_rotor_locked(bool locked);

  /// Injected faults (plantsim/faults.hpp), from the next step; reset() clears them.
  /// An open terminal on phase 0, 1 or 2 (a, b, c; -1: none): its current is
  /// forced to zero at once (the field energy that takes is booked as a discrete
  /// loss) and held there by the floating terminal's voltage.
  void set_open_phase(int phase);
  void set_dc_source_step(double v);         // [V] added to the DC source (negative: a sag)
  void set_load_torque_step(double nm);      // [N m] added to the scenario's load torque
  int open_phase() const { return open_phase_; }

  /// Advances one control period T_s with the command held (RK4 substeps).
  void step(const drive_command& cmd);

  /// Latches a fault raised outside the plant (watchdog, bad command): the
  /// inverter is disabled until reset. `cause` must be a string literal or
  /// otherwise outlive the call; it is copied into a fixed buffer.
  void latch_fault(std::int32_t bit, const char* cause);

  const drive_state& state() const { return x_; }
  /// For tests: starts from an arbitrary state (energy account restarted).
  void set_state(const drive_state& x);

  std::int64_t step_index() const { return step_; }
  double time_s() const { return static_cast<double>(step_) * config_.sample_time_s; }
  std::int32_t faults() const { return faults_; }
  const char* trip_cause() const { return trip_cause_.data(); }
  bool tripped() const { return faults_ != 0; }
  bool load_connected() const { return link_ != shaft_link::disconnected; }
  bool clutch_pending() const { return clutch_pending_; }
  bool rotor_locked() const { return rotor_locked_; }
  double load_resistance_ohm() const { return load_resistance_ohm_; }
  double load_torque_nm() const { return load_torque_nm_; }
  shaft_link link() const { return link_; }
  bool brake_on() const { return brake_on_; }
  bool diodes_blocked() const { return diodes_blocked_; }
  /// The inverter is switching this period (enabled command and no latched fault).
  bool inverter_enabled() const { return last_command_ != inverter_command::disabled; }

  /// Inertia and viscous friction the shaft presents now (rotor + load if clutched).
  double total_inertia_kgm2() const;
  double total_friction_nms() const;
  double dc_link_v() const;

  /// Phase currents a, b, c of the true state [A].
  std::array<double, 3> phase_currents_a() const;
  double electrical_angle_rad() const;
  /// Applied voltage, torque and power at the current state with the last command.
  drive_outputs outputs() const;
  energy_account energy() const;

  const plant_config& config() const { return config_; }
  const drive_model& model() const { return model_; }

 private:
  drive_input make_input(const drive_command& cmd) const;
  void after_substep(const drive_state& before);
  void check_protection();
  void trip(std::int32_t bit, const char* what, double value, double limit, const char* unit);
  void engage_rigid();
  void refresh_angle_refs();
  void advance_angle_refs();
  void hold_open_phase();
  void restart_energy_account();

  plant_config config_;
  drive_model model_;
  drive_state x_ = drive_state::Zero();
  std::int64_t step_ = 0;
  std::int32_t faults_ = 0;
  std::array<char, 160> trip_cause_{};
  shaft_link link_ = shaft_link::disconnected;
  bool clutch_pending_ = false;
  bool rotor_locked_ = false;
  bool brake_on_ = false;
  bool diodes_blocked_ = true;
  double load_resistance_ohm_ = 1;
  double load_torque_nm_ = 0;
  int open_phase_ = -1;
  double dc_source_step_v_ = 0;
  double load_torque_step_nm_ = 0;
  double discrete_loss_j_ = 0;
  double stored_initial_j_ = 0;
  double capacitor_initial_j_ = 0;
  inverter_command last_command_ = inverter_command::disabled;
  drive_input last_input_{};
  angle_ref ref_e_{};    // sin/cos of the electrical angle of x_
  angle_ref ref_cog_{};  // sin/cos of the cogging angle of x_
};

}  // namespace relayrig::plantsim
