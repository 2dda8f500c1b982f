#pragma once
// The emulated DSP firmware: field-oriented current and speed control of a PMSM
// (or one loop on a single-channel plant), the relay test of seed 1 Fig. 5 on any
// of its loops, step tests, and the full-rate test record. It only sees what the
// sensors report. Commands are validated when they arrive and take effect at the
// next step boundary. step_*() are real-time safe: no allocation, no locks, no I/O.
#include <array>
#include <cstdint>
#include <string>

#include "control/pi_controller.hpp"
#include "control/relay.hpp"
#include "control/smith_predictor.hpp"
#include "firmware/command_gate.hpp"
#include "firmware/config.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "relayrig/test_record_t.hpp"

namespace relayrig::firmware {

class controller {
 public:
  explicit controller(controller_config config);

  // Latches a command that passed validate() for the next step; returns the
  // step from which it acts. Real-time safe (the service calls it at a step
  // boundary with what its command_gate handed on).
  std::int64_t accept(const ctrl_command_t& valid_command);

  // A mode other than MODE_DISABLED is in force, or latched for the next step.
  bool armed() const;
  // The lease of the command in force lapsed (docs/lcm-contract.md, "Lease"):
  // MODE_DISABLED from the next step, under the same request_id. The controller
  // keeps no clock; the service decides when (time is an argument of the
  // service, not of the control law). Returns the request_id that ended.
  // Real-time safe.
  std::int64_t lapse();

  // In-process use (tests, harnesses; not real-time): the command_gate and
  // accept() in one call; fills `ack` (accepted or refused with a reason).
  void command(const ctrl_command_t& cmd, ctrl_ack_t& ack);

  // One current-loop period of the single-channel plant / of the drive.
  void step_scalar(const scalar_sensors_t& sensors, scalar_actuation_t& actuation);
  void step_phase(const phase_sensors_t& sensors, phase_actuation_t& actuation);

  // A full block of the test record is ready (or the record ended): publish it
  // and call record_taken(). Real-time safe.
  bool record_ready() const { return record_ready_; }
  const test_record_t& record_block() const { return block_; }
  void record_taken();
  // Ends the test record in progress at the samples taken so far (the last
  // block flagged), at a plant fault. Real-time safe.
  void end_record();

  const ctrl_command_t& active() const { return active_; }
  std::int64_t steps() const { return steps_; }
  std::int64_t last_step() const { return last_step_; }  // plant step of the last sensors stepped (-1 = none)
  double speed_estimate_rad_s() const { return speed_rad_s_; }  // mechanical [rad/s]
  double id_a() const { return id_a_; }
  double iq_a() const { return iq_a_; }
  // The speed relay's i_q0 [A]: measured once its approach ended, the command's
  // relay_bias before.
  double speed_relay_bias_a() const { return speed_relay_bias_a_; }
  const sensor_calibration& calibration() const { return calibration_; }

 private:
  void apply_pending(std::int64_t step);
  void record(double relay_output, double relay_input, double loop_input, double loop_output, double utime_us,
              std::int64_t step, double sample_time_s);
  double tested_reference(std::int64_t step) const;
  // The speed loop's relay: i_q* = i_q0 +- U about the operating speed (below).
  double speed_relay(double speed_error, double& relay_input, bool& recording);
  // A new command that only moves the reference of a closed loop (same mode
  // family, loop, gains and limits) keeps the loops' states: bumpless.
  bool bumpless(const ctrl_command_t& next) const;
  // The voltage vector (vd, vq) [V] within the modulator's linear range and the
  // command's limit (limited in place), at the stator angle theta_cmd, to
  // phase voltages and duty cycles with the inverter enabled.
  void modulate(double& vd, double& vq, double theta_cmd, double dc_link_v, phase_actuation_t& a) const;
  // MODE_CALIBRATE_CURRENTS: the inverter off, the raw readings averaged.
  void calibrate_currents(double ia, double ib, double ic, double theta, double utime_us, std::int64_t step);
  // MODE_ALIGN_ANGLE: the current vector at the forced angle, modulated into `a`.
  void align_angle(double i_alpha, double i_beta, double theta_raw, const phase_sensors_t& s, phase_actuation_t& a);
  // What the PI of `loop` compares with its reference: the measurement, or with
  // the Smith predictor on that loop y + y_m0 - y_md (control/smith_predictor.hpp).
  double smith_seen(std::int8_t loop, double measured) const;

  controller_config cfg_;
  command_gate gate_;  // command() only
  ctrl_command_t active_{};
  ctrl_command_t pending_{};
  bool has_pending_ = false;
  std::int64_t mode_start_step_ = 0;
  std::int64_t steps_ = 0;
  std::int64_t last_step_ = -1;

  control::pi_controller current_d_, current_q_, speed_, scalar_;  // seed 1 eq. 2, Tustin, anti-windup
  control::relay_test relay_;                                       // seed 1 Fig. 5
  // Seed 2 section III on the tested loop (ctrl_command_t.smith_model_*), in
  // MODE_CLOSED_LOOP and MODE_STEP; fixed buffers (kMaxDelaySamples).
  control::smith_predictor smith_;
  bool smith_on_ = false;

  // Speed estimate from resolver angle differences over one speed period. The
  // speed loop's periods are those of the plant's clock: period n spans plant
  // steps [n N, (n + 1) N) (N = speed_loop_divider), so that the speed loop's
  // sample n is the same instant for the controller, the plant and the test
  // record (test_record_t.first_step counts periods of the tested loop).
  double theta_prev_rad_ = 0.0;
  double theta_accum_rad_ = 0.0;
  bool have_theta_ = false;
  bool have_speed_period_ = false;
  std::int64_t speed_period_ = 0;        // index n of the speed period in progress
  std::int64_t speed_window_step_ = 0;   // plant step the angle accumulation started at
  double speed_rad_s_ = 0.0;

  // The speed loop's relay about an operating speed w_0 = the command's
  // reference (seed 1 section 3.2): the relay itself brings the shaft to w_0
  // (bang-bang on e = w_0 - w), the mean i_q* over the whole cycles of the
  // oscillation that follows is the current i_q0 that holds w_0 against friction
  // and load, and from the second such cycle on the relay output is i_q0 +- U
  // (i_q0 refined at every cycle) and the record runs.
  enum class speed_relay_stage { approach, measuring, relaying };
  speed_relay_stage speed_relay_stage_ = speed_relay_stage::approach;
  double speed_relay_bias_a_ = 0.0;  // i_q0 once relaying; the command's relay_bias before
  double speed_relay_sign_ = 1.0;    // sign of the last relay output (switch detection)
  int speed_relay_rising_ = 0;       // rising switches since the start
  int speed_relay_periods_ = 0;      // speed periods since the start
  double speed_relay_sum_a_ = 0.0;   // sum of i_q* since the approach (whole cycles at rising switches)
  int speed_relay_count_ = 0;
  double iq_reference_a_ = 0.0;
  double id_a_ = 0.0, iq_a_ = 0.0;

  // Sensor calibration (preparation modes): the sums over the mode's samples.
  sensor_calibration calibration_;
  std::array<double, 3> calibration_sum_a_{};
  double align_sum_cos_ = 0.0, align_sum_sin_ = 0.0;
  std::int64_t calibration_samples_ = 0;  // samples of the preparation mode so far

  // Test record.
  std::int64_t record_remaining_ = 0;
  test_record_t block_{};
  bool record_ready_ = false;
};

}  // namespace relayrig::firmware
