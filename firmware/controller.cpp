#include "firmware/controller.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace relayrig::firmware {
namespace {

bool finite(double x) { return std::isfinite(x); }

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

// The Smith predictor's fields (ctrl_command_t.smith_model_*): all zero is no
// predictor. What needs no sample time; the dead time's bounds in samples are
// validate(command, config)'s.
bool smith_requested(const ctrl_command_t& c) {
  return c.smith_model_k != 0.0 || c.smith_model_p_rad_s != 0.0 || c.smith_model_dead_time_s != 0.0;
}
std::string smith_refusal(const ctrl_command_t& c) {
  if (!smith_requested(c)) return {};
  const std::pair<const char*, double> fields[] = {{"smith_model_k", c.smith_model_k},
                                                   {"smith_model_p_rad_s", c.smith_model_p_rad_s},
                                                   {"smith_model_dead_time_s", c.smith_model_dead_time_s}};
  for (const auto& [name, v] : fields)
    if (!finite(v)) return std::string(name) + ": expected a finite number, got " + number(v);
  if (c.loop == ctrl_command_t::LOOP_SPEED)
    return "smith_model_k: the Smith predictor acts on a current loop or the scalar loop, not on the speed loop (its "
           "plant is an integrator, and a predictor's open-loop model of an integrator leaves a steady error under a "
           "load torque): expected 0, got " + number(c.smith_model_k);
  if (c.mode == ctrl_command_t::MODE_RELAY)
    return "smith_model_k: a relay test identifies the plant itself: expected no Smith predictor (every "
           "smith_model_* 0) in MODE_RELAY, got " + number(c.smith_model_k);
  if (c.smith_model_k == 0.0) return "smith_model_k: expected the model's gain k != 0, got 0";
  if (!(c.smith_model_p_rad_s > 0.0))
    return "smith_model_p_rad_s: expected the model's pole p > 0 (the predictor runs its model open loop: only a "
           "stable one stays bounded), got " + number(c.smith_model_p_rad_s);
  if (!(c.smith_model_dead_time_s > 0.0))
    return "smith_model_dead_time_s: expected the fitted dead time h > 0, got " + number(c.smith_model_dead_time_s);
  return {};
}

}  // namespace

std::string validate(const ctrl_command_t& c, const controller_config& config) {
  if (std::string why = validate(c); !why.empty()) return why;
  if (!smith_requested(c)) return {};
  // The predictor's sampled model (control/smith_predictor.hpp): its dead time
  // h - T_s/2 must be whole samples 0..kMaxDelaySamples plus a fraction.
  try {
    control::discretize_smith_model({c.smith_model_k, c.smith_model_p_rad_s, c.smith_model_dead_time_s},
                                    config.current_sample_time_s);
  } catch (const std::invalid_argument& e) {
    return std::string("smith_model_") + e.what();
  }
  return {};
}

std::string validate(const ctrl_command_t& c) {
  if (c.mode < ctrl_command_t::MODE_DISABLED || c.mode > ctrl_command_t::MODE_ALIGN_ANGLE)
    return "mode: expected 0 (disabled), 1 (closed loop), 2 (relay), 3 (step), 4 (calibrate currents) or 5 (align "
           "angle), got " + std::to_string(c.mode);
  if (c.loop < ctrl_command_t::LOOP_CURRENT_D || c.loop > ctrl_command_t::LOOP_SCALAR)
    return "loop: expected 0 (current d), 1 (current q), 2 (speed) or 3 (scalar), got " + std::to_string(c.loop);
  const std::pair<const char*, double> gains[] = {{"current_kp", c.current_kp},
                                                  {"current_ki", c.current_ki},
                                                  {"speed_kp", c.speed_kp},
                                                  {"speed_ki", c.speed_ki},
                                                  {"reference", c.reference},
                                                  {"step_amplitude", c.step_amplitude},
                                                  {"relay_bias", c.relay_bias}};
  for (const auto& [name, v] : gains)
    if (!finite(v)) return std::string(name) + ": expected a finite number, got " + number(v);
  if (c.current_kp < 0 || c.current_ki < 0 || c.speed_kp < 0 || c.speed_ki < 0)
    return "gains: expected K_p >= 0 and K_i >= 0";
  if (!finite(c.current_limit_a) || c.current_limit_a <= 0)
    return "current_limit_a: expected a value > 0, got " + number(c.current_limit_a);
  if (!finite(c.voltage_limit_v) || c.voltage_limit_v <= 0)
    return "voltage_limit_v: expected a value > 0, got " + number(c.voltage_limit_v);
  if (c.mode == ctrl_command_t::MODE_RELAY) {
    if (!finite(c.relay_amplitude) || c.relay_amplitude <= 0)
      return "relay_amplitude: expected a value > 0, got " + number(c.relay_amplitude);
    if (!control::delay_line::fits(c.relay_delay_samples))
      return "relay_delay_samples: expected 0.." + std::to_string(control::kMaxDelaySamples) + ", got " +
             std::to_string(c.relay_delay_samples);
    if (!finite(c.relay_filter_tc_s) || c.relay_filter_tc_s < 0)
      return "relay_filter_tc_s: expected a value >= 0, got " + number(c.relay_filter_tc_s);
  }
  if (c.record_samples < 0 || c.record_samples > 10'000'000)
    return "record_samples: expected 0..10000000, got " + std::to_string(c.record_samples);
  const bool preparation =
      c.mode == ctrl_command_t::MODE_CALIBRATE_CURRENTS || c.mode == ctrl_command_t::MODE_ALIGN_ANGLE;
  if (preparation && c.record_samples < kMinCalibrationSamples)
    return "record_samples: a calibration averages over its record: expected at least " +
           std::to_string(kMinCalibrationSamples) + ", got " + std::to_string(c.record_samples);
  if (c.mode == ctrl_command_t::MODE_ALIGN_ANGLE) {
    if (!(c.reference > 0) || c.reference > c.current_limit_a)
      return "reference: the alignment current: expected a value in (0, current_limit_a = " +
             number(c.current_limit_a) + "] A, got " + number(c.reference);
    if (!(c.current_kp > 0))
      return "current_kp: the alignment runs the current loop: expected a value > 0, got " + number(c.current_kp);
  }
  if (!finite(c.lease_s) || c.lease_s < 0 || c.lease_s > kMaxLeaseS)
    return "lease_s: expected 0 (the controller's default) or a lease in (0, " + number(kMaxLeaseS) + "] s, got " +
           number(c.lease_s);
  if (std::string why = smith_refusal(c); !why.empty()) return why;
  return {};
}

const char* mode_name(std::int8_t mode) {
  switch (mode) {
    case ctrl_command_t::MODE_DISABLED: return "disabled";
    case ctrl_command_t::MODE_CLOSED_LOOP: return "closed loop";
    case ctrl_command_t::MODE_RELAY: return "relay";
    case ctrl_command_t::MODE_STEP: return "step";
    case ctrl_command_t::MODE_CALIBRATE_CURRENTS: return "calibrate currents";
    case ctrl_command_t::MODE_ALIGN_ANGLE: return "align angle";
  }
  return "?";
}

ctrl_command_t initial_command() {
  ctrl_command_t c{};
  c.mode = ctrl_command_t::MODE_DISABLED;
  c.current_limit_a = 1.0;
  c.voltage_limit_v = 1.0;
  return c;
}

controller::controller(controller_config config) : cfg_(config), gate_(config) { active_ = initial_command(); }

std::int64_t controller::accept(const ctrl_command_t& cmd) {
  pending_ = cmd;
  has_pending_ = true;
  return steps_;
}

bool controller::armed() const {
  return (has_pending_ ? pending_.mode : active_.mode) != ctrl_command_t::MODE_DISABLED;
}

std::int64_t controller::lapse() {
  // The command in force, disabled: the same request_id (the record and the
  // acknowledgement name what ended), nothing recorded.
  pending_ = has_pending_ ? pending_ : active_;
  pending_.mode = ctrl_command_t::MODE_DISABLED;
  pending_.record_samples = 0;
  has_pending_ = true;
  return pending_.request_id;
}

void controller::command(const ctrl_command_t& cmd, ctrl_ack_t& ack) {
  gate_.calibration_in_force(calibration_);
  if (gate_.take(cmd, ack) == command_gate::verdict::hand_on) gate_.accepted(cmd, accept(cmd), ack);
}

bool controller::bumpless(const ctrl_command_t& next) const {
  auto closed = [](std::int8_t mode) {
    return mode == ctrl_command_t::MODE_CLOSED_LOOP || mode == ctrl_command_t::MODE_STEP;
  };
  return closed(active_.mode) && closed(next.mode) && active_.loop == next.loop &&
         active_.current_kp == next.current_kp && active_.current_ki == next.current_ki &&
         active_.speed_kp == next.speed_kp && active_.speed_ki == next.speed_ki &&
         active_.current_limit_a == next.current_limit_a && active_.voltage_limit_v == next.voltage_limit_v &&
         active_.smith_model_k == next.smith_model_k && active_.smith_model_p_rad_s == next.smith_model_p_rad_s &&
         active_.smith_model_dead_time_s == next.smith_model_dead_time_s;
}

double controller::smith_seen(std::int8_t loop, double measured) const {
  return smith_on_ && active_.loop == loop ? smith_.corrected_output(measured) : measured;
}

void controller::apply_pending(std::int64_t step) {
  if (!has_pending_) return;
  has_pending_ = false;
  // A new reference for a running closed loop (a speed step from a running
  // shaft, a reference followed sample by sample) keeps the integrators: a
  // drive does not drop its torque when its reference moves.
  const bool keep_states = bumpless(pending_);
  active_ = pending_;
  mode_start_step_ = step;
  const double ts = cfg_.current_sample_time_s;
  const double ts_speed = ts * cfg_.speed_loop_divider;
  const auto current = control::pi_gains::from_kp_ki(active_.current_kp, active_.current_ki);
  const auto speed = control::pi_gains::from_kp_ki(active_.speed_kp, active_.speed_ki);
  current_d_.configure(current, ts, active_.voltage_limit_v);
  current_q_.configure(current, ts, active_.voltage_limit_v);
  const bool anti_windup = cfg_.defect != firmware_defect::no_anti_windup;
  current_d_.set_anti_windup(anti_windup);
  current_q_.set_anti_windup(anti_windup);
  scalar_.set_anti_windup(anti_windup);
  scalar_.configure(current, ts, active_.voltage_limit_v);
  speed_.configure(speed, ts_speed, active_.current_limit_a);
  if (!keep_states) {
    current_d_.reset();
    current_q_.reset();
    scalar_.reset();
    speed_.reset();
    iq_reference_a_ = 0.0;
  }
  // The Smith predictor on the tested loop (validated: a current or the scalar
  // loop, closed or stepped), its model at rest unless the loop kept its states.
  smith_on_ = smith_requested(active_) && (active_.mode == ctrl_command_t::MODE_CLOSED_LOOP ||
                                           active_.mode == ctrl_command_t::MODE_STEP);
  if (smith_on_ && !keep_states)
    smith_.configure(control::discretize_smith_model(
        {active_.smith_model_k, active_.smith_model_p_rad_s, active_.smith_model_dead_time_s}, ts));
  if (active_.mode == ctrl_command_t::MODE_RELAY) {
    const bool speed_loop = active_.loop == ctrl_command_t::LOOP_SPEED;
    // The speed loop's relay adds its bias itself (it measures i_q0 as it goes).
    relay_.start({active_.relay_amplitude, speed_loop ? 0.0 : active_.relay_bias, active_.relay_delay_samples,
                  active_.relay_filter_tc_s},
                 speed_loop ? ts_speed : ts);
    speed_relay_stage_ = speed_relay_stage::approach;
    speed_relay_bias_a_ = active_.relay_bias;
    speed_relay_sign_ = 1.0;
    speed_relay_rising_ = speed_relay_periods_ = speed_relay_count_ = 0;
    speed_relay_sum_a_ = 0.0;
  }
  calibration_sum_a_ = {};
  align_sum_cos_ = align_sum_sin_ = 0.0;
  calibration_samples_ = 0;
  record_remaining_ = active_.record_samples;
  block_ = test_record_t{};
  block_.request_id = active_.request_id;
  record_ready_ = false;
}

double controller::tested_reference(std::int64_t step) const {
  if (active_.mode == ctrl_command_t::MODE_STEP && step >= mode_start_step_) return active_.reference + active_.step_amplitude;
  return active_.reference;
}

// Rising switches (- to +) of the relay mark whole cycles. The approach lasts
// until the second one, when the oscillation about w_0 has formed (the first
// cycle still carries the acceleration from rest). From then on i_q* is summed,
// and at every rising switch from the fourth on the bias becomes its mean over
// all the whole cycles so far, and the record runs. Why the mean goes on: the
// relay switches only at samples, so a bias error delta can be balanced only by
// half periods that differ by whole samples, i.e. not at all for |delta| < U/P
// (P samples per period): the cycle then slips a sample now and then instead of
// repeating. The mean of i_q* over whole cycles is i_q0 (the mean speed stays
// bounded) to U/(samples averaged), so the slips die out as the record goes on.
// An approach that finds no oscillation ends after kMaxSpeedApproachPeriods and
// records anyway: the record then shows why.
namespace {
constexpr int kApproachRisingSwitches = 2;
constexpr int kMeasuredCycles = 2;
constexpr int kMaxSpeedApproachPeriods = kSpeedRelayMaxApproachPeriods;
}  // namespace

double controller::speed_relay(double speed_error, double& relay_input, bool& recording) {
  const control::relay_sample r = relay_.step(speed_error);
  relay_input = r.input;
  const double sign = r.output > 0.0 ? 1.0 : -1.0;
  const bool rising = sign > 0.0 && speed_relay_sign_ < 0.0;
  speed_relay_sign_ = sign;
  ++speed_relay_periods_;
  if (rising) {
    ++speed_relay_rising_;
    if (speed_relay_rising_ >= kApproachRisingSwitches + kMeasuredCycles && speed_relay_count_ > 0) {
      speed_relay_bias_a_ = speed_relay_sum_a_ / speed_relay_count_;
      speed_relay_stage_ = speed_relay_stage::relaying;
    }
  }
  if (speed_relay_stage_ == speed_relay_stage::approach && speed_relay_rising_ >= kApproachRisingSwitches)
    speed_relay_stage_ = speed_relay_stage::measuring;
  if (speed_relay_periods_ >= kMaxSpeedApproachPeriods) speed_relay_stage_ = speed_relay_stage::relaying;
  const double iq_ref = speed_relay_bias_a_ + r.output;
  if (speed_relay_rising_ >= kApproachRisingSwitches) {
    speed_relay_sum_a_ += iq_ref;
    ++speed_relay_count_;
  }
  recording = speed_relay_stage_ == speed_relay_stage::relaying;
  return iq_ref;
}

void controller::record(double relay_output, double relay_input, double loop_input, double loop_output,
                        double utime_us, std::int64_t step, double sample_time_s) {
  if (record_remaining_ <= 0 || record_ready_) return;  // a full block not yet taken is never overwritten
  if (block_.count == 0) {
    block_.first_step = step;
    block_.utime = static_cast<std::int64_t>(utime_us);
    block_.sample_time_s = sample_time_s;
  }
  const int i = block_.count++;
  block_.relay_output[i] = relay_output;
  block_.relay_input[i] = relay_input;
  block_.loop_input[i] = loop_input;
  block_.loop_output[i] = loop_output;
  --record_remaining_;
  block_.last_block = record_remaining_ == 0 ? 1 : 0;
  if (block_.count == 64 || record_remaining_ == 0) record_ready_ = true;
}

void controller::end_record() {
  // A full block not yet taken keeps its samples (the service takes it after
  // every step); an empty block is not sent: the record's blocks then stop at
  // a block boundary, which says the same.
  if (record_remaining_ <= 0 || record_ready_) return;
  record_remaining_ = 0;
  if (block_.count == 0) return;
  block_.last_block = 1;
  record_ready_ = true;
}

void controller::record_taken() {
  record_ready_ = false;
  const auto request = block_.request_id;
  block_ = test_record_t{};
  block_.request_id = request;
}

void controller::step_scalar(const scalar_sensors_t& s, scalar_actuation_t& a) {
  apply_pending(s.step);
  last_step_ = s.step;
  ++steps_;
  a.utime = s.utime;
  a.answers_step = s.step;
  const double y = s.y;
  double u = 0.0;
  double relay_in = 0.0;
  if (!std::isfinite(y) || s.fault_flags != 0) {
    // A non-finite measurement or a plant fault: disarm (one disarm path), and
    // the test record ends with the samples before it (contract 4).
    a.u = 0.0;
    a.enable = 0;
    end_record();
    return;
  }
  const double e = tested_reference(s.step) - y;
  switch (active_.mode) {
    case ctrl_command_t::MODE_CLOSED_LOOP:
    case ctrl_command_t::MODE_STEP:
      u = scalar_.step(tested_reference(s.step) - smith_seen(ctrl_command_t::LOOP_SCALAR, y));
      if (smith_on_) smith_.hold(u);  // the model is driven by the output after the limit
      break;
    case ctrl_command_t::MODE_RELAY: {
      const control::relay_sample r = relay_.step(e);
      u = r.output;
      relay_in = r.input;
      break;
    }
    default:
      u = 0.0;
  }
  // The preparation modes calibrate a drive's sensors: on a single-channel
  // plant they act as MODE_DISABLED (the orchestrator refuses them there).
  const bool off = active_.mode == ctrl_command_t::MODE_DISABLED ||
                   active_.mode == ctrl_command_t::MODE_CALIBRATE_CURRENTS ||
                   active_.mode == ctrl_command_t::MODE_ALIGN_ANGLE;
  if (off) u = 0.0;
  a.u = u;
  a.enable = off ? 0 : 1;
  if (!off)
    record(u, relay_in, u, y, static_cast<double>(s.utime), s.step,
           cfg_.current_sample_time_s);
}

void controller::step_phase(const phase_sensors_t& s, phase_actuation_t& a) {
  apply_pending(s.step);
  last_step_ = s.step;
  ++steps_;
  a.utime = s.utime;
  a.answers_step = s.step;
  a.command_kind = 1;
  a.active_short = 0;
  const double ia_raw = s.phase_current_a[0], ic_raw = s.phase_current_a[2];
  // A deliberately broken build reads phase b's sensor with the wrong sign.
  const double ib_raw =
      cfg_.defect == firmware_defect::current_sensor_sign ? -s.phase_current_a[1] : s.phase_current_a[1];
  const double theta_raw = s.rotor_angle_rad;
  const bool bad = !std::isfinite(ia_raw) || !std::isfinite(ib_raw) || !std::isfinite(ic_raw) ||
                   !std::isfinite(theta_raw) || !std::isfinite(s.dc_link_v) || s.fault_flags != 0;
  const auto mode = active_.mode;
  const bool calibrating = mode == ctrl_command_t::MODE_CALIBRATE_CURRENTS;
  const bool aligning = mode == ctrl_command_t::MODE_ALIGN_ANGLE;
  if (bad || calibrating || mode == ctrl_command_t::MODE_DISABLED ||
      (active_.loop == ctrl_command_t::LOOP_SCALAR && !aligning)) {
    a.inverter_enable = 0;
    for (int i = 0; i < 3; ++i) a.phase_voltage_v[i] = a.duty[i] = 0.0;
    // The speed estimate restarts with the loop: a test that follows from rest
    // must not turn its first speed period's voltages by the angle advance of
    // the previous test's last speed (test independence, docs/lcm-contract.md).
    have_theta_ = false;
    have_speed_period_ = false;
    speed_rad_s_ = 0.0;
    // A plant fault (or bad sensors) ends the test record with the samples
    // before it (contract 4): the orchestrator reads the trip's time from it.
    if (bad) end_record();
    if (calibrating && !bad) calibrate_currents(ia_raw, ib_raw, ic_raw, theta_raw, static_cast<double>(s.utime), s.step);
    return;
  }
  // The calibration in force: the offsets at zero current, and the resolver's
  // reading at the d axis (electrical angle theta = reading - offset, in [0, 2 pi)).
  const double ia = ia_raw - calibration_.current_offset_a[0];
  const double ib = ib_raw - calibration_.current_offset_a[1];
  const double ic = ic_raw - calibration_.current_offset_a[2];
  constexpr double k2pi = 2.0 * std::numbers::pi;
  double theta = theta_raw - calibration_.angle_offset_rad;
  if (theta < 0.0) theta += k2pi;
  if (theta >= k2pi) theta -= k2pi;
  // Amplitude-invariant Clarke and Park transforms.
  const double i_alpha = (2.0 * ia - ib - ic) / 3.0;
  const double i_beta = (ib - ic) / std::numbers::sqrt3;
  if (aligning) {
    align_angle(i_alpha, i_beta, theta_raw, s, a);
    return;
  }
  const double c = std::cos(theta), sn = std::sin(theta);
  id_a_ = c * i_alpha + sn * i_beta;
  iq_a_ = -sn * i_alpha + c * i_beta;

  // Speed from the resolver: the unwrapped electrical angle over the speed
  // period that ends at this step, the firmware's one speed sensor.
  const double ts = cfg_.current_sample_time_s;
  const std::int64_t divider = cfg_.speed_loop_divider;
  if (have_theta_) {
    double d = theta - theta_prev_rad_;
    if (d > std::numbers::pi) d -= 2.0 * std::numbers::pi;
    if (d < -std::numbers::pi) d += 2.0 * std::numbers::pi;
    theta_accum_rad_ += d;
  }
  theta_prev_rad_ = theta;
  have_theta_ = true;
  const std::int64_t period = s.step / divider;  // plant steps are >= 0 (the lockstep ignores others)
  bool speed_tick = false;
  if (!have_speed_period_) {
    have_speed_period_ = true;
    speed_period_ = period;
    speed_window_step_ = s.step;
    theta_accum_rad_ = 0.0;
  } else if (period != speed_period_) {
    // A new speed period begins at this step: w[n] = (theta[n N] - theta[(n-1) N]) / (p N T_s),
    // over the steps actually seen (the first window after arming may be shorter).
    speed_tick = true;
    speed_period_ = period;
    const std::int64_t window = s.step - speed_window_step_;
    if (window > 0) speed_rad_s_ = theta_accum_rad_ / (cfg_.pole_pairs * ts * static_cast<double>(window));
    theta_accum_rad_ = 0.0;
    speed_window_step_ = s.step;
  }

  const double ref = tested_reference(s.step);
  const auto loop = active_.loop;
  const bool relay = active_.mode == ctrl_command_t::MODE_RELAY;
  double vd = 0.0, vq = 0.0, id_ref = 0.0;
  double rec_u = 0.0, rec_in = 0.0, rec_y = 0.0;
  bool rec_now = true;

  if (loop == ctrl_command_t::LOOP_SPEED) {
    if (speed_tick) {
      const double e = ref - speed_rad_s_;
      if (relay) {
        rec_u = speed_relay(e, rec_in, rec_now);
        iq_reference_a_ = std::clamp(rec_u, -active_.current_limit_a, active_.current_limit_a);
      } else {
        iq_reference_a_ = speed_.step(e);
        rec_u = iq_reference_a_;
      }
      rec_y = speed_rad_s_;
    } else {
      rec_now = false;
    }
  } else if (loop == ctrl_command_t::LOOP_CURRENT_Q) {
    iq_reference_a_ = ref;
  } else {
    iq_reference_a_ = 0.0;
    id_ref = ref;
  }

  if (relay && loop == ctrl_command_t::LOOP_CURRENT_D) {
    const control::relay_sample r = relay_.step(id_ref - id_a_);
    vd = r.output;
    vq = current_q_.step(iq_reference_a_ - iq_a_);
    rec_u = vd, rec_in = r.input, rec_y = id_a_;
  } else if (relay && loop == ctrl_command_t::LOOP_CURRENT_Q) {
    const control::relay_sample r = relay_.step(iq_reference_a_ - iq_a_);
    vq = r.output;
    vd = current_d_.step(id_ref - id_a_);
    rec_u = vq, rec_in = r.input, rec_y = iq_a_;
  } else {
    vd = current_d_.step(id_ref - smith_seen(ctrl_command_t::LOOP_CURRENT_D, id_a_));
    vq = current_q_.step(iq_reference_a_ - smith_seen(ctrl_command_t::LOOP_CURRENT_Q, iq_a_));
    if (loop == ctrl_command_t::LOOP_CURRENT_D) rec_u = vd, rec_y = id_a_;
    if (loop == ctrl_command_t::LOOP_CURRENT_Q) rec_u = vq, rec_y = iq_a_;
  }
  // Inverse Park at the angle the command will act at (converter delay).
  modulate(vd, vq, theta + cfg_.angle_advance_periods * ts * cfg_.pole_pairs * speed_rad_s_, s.dc_link_v, a);
  // The Smith predictor's model is driven by what the plant is given: the tested axis after the vector limit.
  if (smith_on_) smith_.hold(loop == ctrl_command_t::LOOP_CURRENT_D ? vd : vq);
  // The record counts samples in periods of the tested loop (test_record_t.first_step):
  // plant steps for the current loops, speed periods for the speed loop. Its
  // loop input is what the loop was given after the limits (i_q* clamped).
  if (rec_now) {
    const bool speed_loop = loop == ctrl_command_t::LOOP_SPEED;
    const double loop_input = loop == ctrl_command_t::LOOP_CURRENT_D   ? vd
                              : loop == ctrl_command_t::LOOP_CURRENT_Q ? vq
                                                                       : iq_reference_a_;
    record(rec_u, rec_in, loop_input, rec_y, static_cast<double>(s.utime), speed_loop ? speed_period_ : s.step,
           speed_loop ? ts * static_cast<double>(divider) : ts);
  }
}

void controller::modulate(double& vd, double& vq, double theta_cmd, double dc_link_v, phase_actuation_t& a) const {
  // Voltage vector limit: the linear range of the modulator and the command's limit.
  const double v_max = std::min(active_.voltage_limit_v, dc_link_v / std::numbers::sqrt3);
  const double v_mag = std::hypot(vd, vq);
  if (v_mag > v_max && v_mag > 0.0) {
    vd *= v_max / v_mag;
    vq *= v_max / v_mag;
  }
  // Inverse Park at theta_cmd, then inverse Clarke to phase voltages.
  const double cc = std::cos(theta_cmd), sc = std::sin(theta_cmd);
  const double v_alpha = cc * vd - sc * vq;
  const double v_beta = sc * vd + cc * vq;
  a.phase_voltage_v[0] = v_alpha;
  a.phase_voltage_v[1] = -0.5 * v_alpha + 0.5 * std::numbers::sqrt3 * v_beta;
  a.phase_voltage_v[2] = -0.5 * v_alpha - 0.5 * std::numbers::sqrt3 * v_beta;
  // Min-max zero sequence (the average of space-vector PWM): it keeps every leg
  // within +-V_dc/2 for a vector up to V_dc/sqrt 3, the limit above, which
  // sinusoidal references alone reach only up to V_dc/2; the machine's isolated
  // neutral does not see it.
  const double v0 = -0.5 * (std::max({a.phase_voltage_v[0], a.phase_voltage_v[1], a.phase_voltage_v[2]}) +
                            std::min({a.phase_voltage_v[0], a.phase_voltage_v[1], a.phase_voltage_v[2]}));
  for (double& v : a.phase_voltage_v) v += v0;
  for (int i = 0; i < 3; ++i)
    a.duty[i] = dc_link_v > 0.0 ? std::clamp(0.5 + a.phase_voltage_v[i] / dc_link_v, 0.0, 1.0) : 0.5;
  a.inverter_enable = 1;
}

// Current-sensor offsets: with the inverter off no current flows, so the mean
// reading of each phase over the mode's samples is its offset (noise averages
// out as 1/sqrt(N); the ADC's quantisation is dithered by that noise). The record
// carries the raw readings: relay_output = i_a, relay_input = i_b,
// loop_input = i_c [A], loop_output = the resolver's reading [rad].
void controller::calibrate_currents(double ia, double ib, double ic, double theta, double utime_us, std::int64_t step) {
  if (calibration_samples_ >= active_.record_samples) return;  // done: holds the inverter off until the next command
  calibration_sum_a_[0] += ia, calibration_sum_a_[1] += ib, calibration_sum_a_[2] += ic;
  ++calibration_samples_;
  record(ia, ib, ic, theta, utime_us, step, cfg_.current_sample_time_s);
  if (calibration_samples_ == active_.record_samples)
    for (std::size_t k = 0; k < 3; ++k)
      calibration_.current_offset_a[k] = calibration_sum_a_[k] / static_cast<double>(calibration_samples_);
}

// Resolver-to-d-axis alignment: a current vector of magnitude I = reference at a
// forced electrical angle theta_f in the stator frame (the current PI in the
// frame of theta_f) pulls the rotor's d axis onto theta_f; the resolver then
// reads theta_f + its offset. Schedule over the N = record_samples samples:
//   [0, 0.3 N)      theta_f = -pi/2, the current ramped from 0 to I: the rotor
//                   creeps to the vector against its friction instead of
//                   swinging (a rotor that starts opposite the vector would
//                   not move: hence a first position a quarter turn away);
//   [0.3 N, 0.5 N)  theta_f turns at constant rate to 0, the rotor follows;
//   [0.5 N, N)      theta_f = 0 held; over [0.75 N, N) the offset is the
//                   circular mean of (reading - theta_f).
// What is left: the friction's angle asin(T_c / (k_t I)) electrical (k_t the
// torque per ampere in the electrical angle), and the resolver's quantisation
// and noise averaged over N/4 samples. The record: relay_output = theta_f,
// relay_input = i_d in the forced frame [A], loop_input = v_d [V], loop_output
// = the resolver's reading [rad].
void controller::align_angle(double i_alpha, double i_beta, double theta_raw, const phase_sensors_t& s,
                             phase_actuation_t& a) {
  const double n = static_cast<double>(calibration_samples_);
  const double total = static_cast<double>(active_.record_samples);
  const double ramp_end = 0.3 * total, turn_end = 0.5 * total, mean_start = 0.75 * total;
  constexpr double kFirst = -0.5 * std::numbers::pi;
  const double theta_forced = n < ramp_end ? kFirst : n < turn_end ? kFirst * (1.0 - (n - ramp_end) / (turn_end - ramp_end)) : 0.0;
  const double id_ref = n < ramp_end ? active_.reference * (n + 1.0) / ramp_end : active_.reference;
  const double c = std::cos(theta_forced), sn = std::sin(theta_forced);
  const double id = c * i_alpha + sn * i_beta;
  const double iq = -sn * i_alpha + c * i_beta;
  double vd = current_d_.step(id_ref - id);
  double vq = current_q_.step(-iq);
  modulate(vd, vq, theta_forced, s.dc_link_v, a);  // the rotor is (nearly) at rest: no angle advance
  if (calibration_samples_ >= active_.record_samples) return;  // done: holds the vector until the next command
  if (n >= mean_start) {
    align_sum_cos_ += std::cos(theta_raw - theta_forced);
    align_sum_sin_ += std::sin(theta_raw - theta_forced);
  }
  ++calibration_samples_;
  record(theta_forced, id, vd, theta_raw, static_cast<double>(s.utime), s.step, cfg_.current_sample_time_s);
  if (calibration_samples_ == active_.record_samples) calibration_.angle_offset_rad = std::atan2(align_sum_sin_, align_sum_cos_);
}

}  // namespace relayrig::firmware
