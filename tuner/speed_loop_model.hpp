#pragma once
// The true speed-loop plant of a PM drive as the firmware samples it (seed 1
// section 3.2, Figs. 13-17: the speed loop is tuned with the current loop's
// gains closed, "the current loop first, then speed"): from the q-axis current
// reference i_q*[n], held over one speed period T_v = N T_s, to the speed
// estimate w[n] the firmware computes from resolver angle differences.
//
// It is the small-signal model about an operating speed w_0 > 0 (dry friction
// only sets the operating current there; a relay about w = 0 would see the
// friction's sign and the resolver's quantisation instead), built from:
//  - the machine in the rotor dq frame (seed 1 section 2.1, eq. 1, with the
//    errata of docs/method.md: the coupling uses w_e = p w_m and the d-axis term
//    is -L_q w_e i_q): L_d i_d' = v_d - R i_d + w_e L_q i_q,
//    L_q i_q' = v_q - R i_q - w_e L_d i_d - w_e psi, linearised about
//    (i_d = 0, i_q0, w_e0 = p w_0): the back-EMF p psi w couples the shaft into
//    the current loop, which its PI has to reject;
//  - the shaft J w' = 3/2 p (psi i_q + (L_d - L_q) i_d i_q) - B w - T_load, with
//    the DC load machine when clutched: its inertia and friction added, and its
//    armature L_a i_a' = k_e w - (R_a + R_load) i_a braking with k_e i_a (at low
//    frequency the damping k_e k_t/(R_a + R_load), k_t = k_e in SI);
//  - the current loops as the firmware runs them at T_s: the Tustin PI of
//    control/pi_controller.hpp on each axis (d reference 0), the converter's
//    delay of converter_delay_steps periods, the plant ZOH-discretised exactly;
//  - the speed estimate w[n] = (theta_m[n N] - theta_m[(n-1) N]) / (N T_s), and
//    i_q*[n] acting from plant step n N (firmware/controller.cpp).
// The model is lifted to T_v exactly (N steps of the T_s model with i_q* held),
// so its frequency response is the one a relay test or a sine test on the rig
// measures, to what it leaves out: the rotation of the dq frame within one
// period (a relative effect of (w_e T_s)^2/24) and the small-signal effect of
// the firmware's angle advance on the operating voltage; the sine test against
// plantsim (tests/tuner/test_speed_loop_model.cpp) bounds both.
// Not real-time: built once per campaign point (matrix exponentials).
#include <complex>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "tuner/closed_loop.hpp"

namespace relayrig::tuner {

struct speed_loop_truth {
  // Machine (ground_truth_t).
  double rs_ohm = 0.0;        // [ohm]
  double ld_h = 0.0;          // [H]
  double lq_h = 0.0;          // [H]
  double flux_wb = 0.0;       // [Wb] PM flux linkage, peak per phase
  int pole_pairs = 0;
  double inertia_kgm2 = 0.0;  // [kg m^2] total on the shaft (rotor + load machine if clutched)
  double friction_nms = 0.0;  // [N m s/rad] total viscous friction
  double coulomb_friction_nm = 0.0;  // [N m] dry friction (sets i_q0 only)
  int converter_delay_steps = 1;     // 0 or 1
  // DC load machine, when clutched (rigid coupling).
  bool load_connected = false;
  double load_ke_vs_rad = 0.0;       // [V s/rad] = k_t [N m/A]
  double load_ra_ohm = 0.0;          // [ohm]
  double load_la_h = 0.0;            // [H] 0: the armature current follows the speed at once
  double load_resistance_ohm = 0.0;  // [ohm]
  // Firmware (ctrl_ack_t: sample times; applied command: current gains).
  double current_sample_time_s = 0.0;  // [s] T_s
  int speed_loop_divider = 0;          // N: T_v = N T_s
  double current_kp = 0.0;             // [V/A]
  double current_ki = 0.0;             // [V/(A s)]
  // Operating point.
  double speed_rad_s = 0.0;  // [rad/s] mechanical w_0 > 0
  // [rad] electrical: how far the controller's d axis leads the rotor's (the
  // resolver's mounting offset less the offset the controller subtracts,
  // ctrl_ack_t.angle_offset_rad; 0 for an aligned drive). The controller reads
  // its currents in a frame turned by it and applies its voltages there.
  double frame_error_rad = 0.0;

  // "<field>: <what was expected>, got <value>", empty if the model can be built.
  std::string why_invalid() const;
  double torque_constant_nm_a() const { return 1.5 * pole_pairs * flux_wb; }  // k_t = 3/2 p psi
  // Viscous damping the shaft sees at low frequency [N m s/rad]: B plus the
  // clutched DC machine's k_e k_t/(R_a + R_load).
  double equivalent_damping_nms() const;
  // The controller's i_q* that holds w_0 (its frame; the controller holds its
  // i_d at 0): the torque 3/2 p (psi i_q + (L_d - L_q) i_d i_q) of the rotor's
  // i_d = -sin(delta) I, i_q = cos(delta) I equals T_c + B_eq w_0 [A]; for an
  // aligned drive (T_c + B_eq w_0)/k_t.
  double operating_current_a() const;
};

class speed_loop_model {
 public:
  // Throws std::invalid_argument with why_invalid() for parameters that do not describe a drive.
  explicit speed_loop_model(const speed_loop_truth& truth);

  double sample_time_s() const { return ts_speed_; }  // T_v
  const speed_loop_truth& truth() const { return truth_; }

  // P_v(e^{j w T_v}): speed estimate over current reference [rad/s per A].
  std::complex<double> response(double omega_rad_s) const;

  // The sampled speed loop closed by the firmware's Tustin PI at T_v
  // (speed_kp [A s/rad], speed_ki [A/rad]): stability (eigenvalues of the
  // lifted loop), margins of C(z) P_v(z), -3 dB bandwidth and the unit step of
  // the reference sampled at T_v (figures as tuner::measure_unit_step), and
  // the peak |i_q*| per unit step (curves: step.u is i_q* - i_q0).
  struct evaluation {
    loop_evaluation loop;
    double peak_current_per_unit_step = 0.0;  // [A per rad/s] max |i_q*[n] - i_q0| of the unit step
  };
  evaluation evaluate_pi(double speed_kp, double speed_ki, double horizon_s, bool curves = false) const;

 private:
  speed_loop_truth truth_;
  double ts_speed_ = 0.0;
  // Lifted model z[n+1] = phi z[n] + gamma i_q*[n], w[n] = c z[n].
  Eigen::MatrixXd phi_;
  Eigen::VectorXd gamma_;
  Eigen::RowVectorXd c_;
};

}  // namespace relayrig::tuner
