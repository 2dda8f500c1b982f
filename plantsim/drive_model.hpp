// The drive hardware as one continuous-time model: two-level inverter (average
// model) on a DC link, synchronous machine in the rotor dq frame (PMSM, or a
// PMFSM with back-EMF harmonics and cogging from one co-energy), optional DC
// load machine behind a clutch (rigid or compliant two-mass shaft), and the
// energy terms as extra states so that one stepper integrates them all.
//
// derivative() is a const, pure function of (state, input, params, t): it
// allocates nothing, locks nothing and is real-time safe. Steppers are separate
// (integrators.hpp); discrete events (clutch, diodes blocking, trips) are
// applied between substeps by drive_plant (plant.hpp).
//
// Conventions: amplitude-invariant Park transform, d axis on the magnet north
// pole, theta_e = p theta_m, omega_e = p omega_m. Power into the machine
// terminals P = 1.5 (v_d i_d + v_q i_q). Phase currents positive into the machine.
#pragma once

#include <cmath>
#include <utility>

#include <Eigen/Core>

#include "plantsim/params.hpp"

namespace relayrig::plantsim {

/// Indices of drive_state. The energies are integrals of power flows [J].
namespace sx {
enum : int {
  id_a,            // [A] d-axis stator current
  iq_a,            // [A] q-axis stator current
  theta_m_rad,     // [rad] mechanical rotor angle (wrapped to [0, 2 pi) at step boundaries)
  omega_m_rad_s,   // [rad/s] rotor mechanical speed
  omega_l_rad_s,   // [rad/s] load (DC machine) speed
  twist_rad,       // [rad] compliant shaft twist theta_m - theta_l
  ia_a,            // [A] DC machine armature current (positive when generating into the resistor)
  vdc_v,           // [V] DC-link capacitor voltage (constant for a stiff link)
  // --- energy terms [J] ---
  e_terminal_j,    // int 1.5 (v_d i_d + v_q i_q): delivered by the inverter into the machine
  e_stator_cu_j,   // int 1.5 R_s (i_d^2 + i_q^2)
  e_friction_j,    // rotor and load-machine viscous + Coulomb friction
  e_load_torque_j, // work done against the scenario's load torque
  e_shaft_damp_j,  // compliant coupling damping
  e_armature_cu_j, // int R_a i_a^2
  e_load_res_j,    // int R_load i_a^2
  e_source_j,      // DC source into the rectifier (capacitor link only)
  e_source_loss_j, // rectifier source resistance loss
  e_brake_j,       // brake chopper resistor
  count
};
}  // namespace sx

using drive_state = Eigen::Matrix<double, sx::count, 1>;

/// What drives the inverter during a period.
enum class inverter_command {
  ideal_dq,       // v_d, v_q applied exactly (open-loop tests: no limit, dead time or delay)
  pole_voltages,  // switching: leg voltages relative to the DC-link midpoint, clamped to +-V_dc/2
  disabled,       // all switches off: the freewheeling diodes form a rectifier
  short_circuit,  // active short circuit: all lower switches on, v_dq = 0
};

enum class shaft_link { disconnected, rigid, compliant };

/// sin and cos of an angle known at the start of a substep, so that the RK4
/// stages (which move the angle by at most w h) rotate it instead of calling
/// the trigonometric functions again (drive_model::sincos_near).
struct angle_ref {
  double angle = 0, c = 1, s = 0;
  static angle_ref at(double a) { return {a, std::cos(a), std::sin(a)}; }
};

struct drive_input {
  inverter_command command = inverter_command::disabled;
  angle_ref theta_e_ref{};                  // electrical angle at the substep start
  angle_ref cogging_ref{};                  // N theta_m + phi at the substep start
  double vd_v = 0, vq_v = 0;                // ideal_dq
  double pole_v[3] = {0, 0, 0};             // pole_voltages [V]
  double load_torque_nm = 0;                // constant torque opposing positive speed
  double load_resistance_ohm = 1;           // [ohm] DC machine load resistor
  shaft_link link = shaft_link::disconnected;
  bool rotor_locked = false;
  bool brake_on = false;                    // brake chopper state (hysteresis kept by the plant)
  bool diodes_blocked = false;              // disabled inverter: rectifier not conducting
  // Injected faults (plantsim/faults.hpp)
  int open_phase = -1;                      // 0, 1, 2: phase a, b, c has an open terminal; -1 none
  double dc_source_step_v = 0;              // [V] added to the DC source voltage (negative: a sag)
};

/// Quantities derived from a state and input (for outputs, checks and tests).
struct drive_outputs {
  double vd_v = 0, vq_v = 0;        // applied dq voltage
  double torque_nm = 0;             // electromagnetic torque incl. cogging
  double cogging_nm = 0;            // cogging part of torque_nm
  double shaft_torque_nm = 0;       // torque transmitted to the load machine
  double p_link_w = 0;              // power drawn from the DC link by the inverter
  double emf_magnitude_v = 0;       // |open-circuit back-EMF| in dq
};

class drive_model {
 public:
  explicit drive_model(plant_config c);

  /// d(state)/dt. Real-time safe.
  drive_state derivative(const drive_state& x, const drive_input& u, double t_s, drive_outputs* out = nullptr) const;

  /// Energy stored in the fields, masses, spring and capacitor [J]: with the
  /// energy states, the balance  e_terminal = losses + work + d(stored)  holds.
  double stored_machine_energy(const drive_state& x, shaft_link link) const;
  double capacitor_energy(const drive_state& x) const;

  /// PM flux linkage in dq with its derivative w.r.t. theta_e, and the cogging
  /// co-energy: the single source of the PMFSM's EMF harmonics and cogging.
  struct pm_flux {
    double psi_d, psi_q, dpsi_d, dpsi_q;
  };
  pm_flux pm_flux_at(double theta_e) const;
  double cogging_energy_j(double theta_m) const;
  double cogging_torque_nm(double theta_m) const;

  /// Open-circuit limit of the diode rectifier seen by the machine [V]: with
  /// all switches off a current flows only while the back-EMF exceeds V_dc/sqrt 3
  /// (the line-to-line peak exceeds V_dc).
  static double diode_limit_v(double vdc_v);

  const plant_config& config() const { return c_; }

  /// cos and sin of `a`, from `ref` by the angle-sum formulas with a Taylor
  /// series of the small difference (|a - ref| <= 0.2 rad: truncation < 1e-17),
  /// else by std::cos/std::sin. Same result as the library to rounding.
  static void sincos_near(const angle_ref& ref, double a, double& c, double& s);

  /// The direction c in the dq plane of phase `phase`'s current, i_x = c . i_dq
  /// (i_x = i_d cos th_x - i_q sin th_x, th_x = th_e - 2 pi x / 3), from cos and
  /// sin of th_e.
  static void phase_direction(int phase, double c0, double s0, double& cd, double& cq);

  /// The reference angles of a state (electrical angle, cogging angle).
  angle_ref theta_e_ref(const drive_state& x) const;
  angle_ref cogging_ref(const drive_state& x) const;

 private:
  pm_flux pm_flux_from(double c1, double s1) const;

  plant_config c_;
  // reciprocals of the parameters the derivative divides by (divisions are slow)
  double inv_ld_, inv_lq_, inv_jr_, inv_jl_, inv_jrl_, inv_la_, inv_band_, inv_coulomb_band_, dead_time_ratio_;
};

}  // namespace relayrig::plantsim
