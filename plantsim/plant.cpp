#include "plantsim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "bus/contract.hpp"
#include "plantsim/integrators.hpp"

namespace relayrig::plantsim {
namespace {

constexpr double k2pi = 2.0 * std::numbers::pi;

/// The model as the integrator sees it: derivative(x, u, t) (no outputs).
struct stepped_model {
  const drive_model& m;
  drive_state derivative(const drive_state& x, const drive_input& u, double t) const {
    return m.derivative(x, u, t, nullptr);
  }
};

}  // namespace

drive_plant::drive_plant(const plant_config& config) : config_(config), model_(config) { reset(); }

void drive_plant::reset() {
  x_.setZero();
  if (config_.inverter.dc_link_capacitor) x_[sx::vdc_v] = config_.inverter.dc_link_v;
  faults_ = 0;
  trip_cause_.fill('\0');
  link_ = shaft_link::disconnected;
  if (config_.load.present && config_.load.connected_at_start)
    link_ = config_.load.coupling == coupling_kind::rigid ? shaft_link::rigid : shaft_link::compliant;
  clutch_pending_ = false;
  rotor_locked_ = false;
  brake_on_ = false;
  diodes_blocked_ = true;
  load_resistance_ohm_ = config_.load.present ? config_.load.resistance_ohm : 1.0;
  load_torque_nm_ = 0;
  open_phase_ = -1;
  dc_source_step_v_ = 0;
  load_torque_step_nm_ = 0;
  last_command_ = inverter_command::disabled;
  last_input_ = make_input(drive_command{});
  restart_energy_account();
  refresh_angle_refs();
}

void drive_plant::restart_energy_account() {
  for (int i = sx::e_terminal_j; i < sx::count; ++i) x_[i] = 0.0;
  discrete_loss_j_ = 0;
  stored_initial_j_ = model_.stored_machine_energy(x_, link_);
  capacitor_initial_j_ = model_.capacitor_energy(x_);
}

void drive_plant::set_state(const drive_state& x) {
  x_ = x;
  restart_energy_account();
  refresh_angle_refs();
}

void drive_plant::engage_rigid() {
  // Momentum conserved through the clutch impact; the kinetic energy lost in
  // the slip is booked (it is heat in the clutch lining).
  const double jr = config_.motor.inertia_kgm2, jl = config_.load.inertia_kgm2;
  const double wm = x_[sx::omega_m_rad_s], wl = x_[sx::omega_l_rad_s];
  const double before = model_.stored_machine_energy(x_, link_);
  const double w = rotor_locked_ ? 0.0 : (jr * wm + jl * wl) / (jr + jl);
  x_[sx::omega_m_rad_s] = w;
  x_[sx::omega_l_rad_s] = w;
  link_ = shaft_link::rigid;
  clutch_pending_ = false;
  discrete_loss_j_ += before - model_.stored_machine_energy(x_, link_);
}

void drive_plant::set_load_connected(bool connected) {
  if (!config_.load.present) return;
  if (connected) {
    if (link_ != shaft_link::disconnected) return;
    if (config_.load.coupling == coupling_kind::compliant) {
      x_[sx::twist_rad] = 0.0;  // the shaft starts untwisted: no impact, the spring equalises the speeds
      link_ = shaft_link::compliant;
    } else if (config_.load.clutch == clutch_kind::momentum) {
      engage_rigid();
    } else {
      clutch_pending_ = true;  // engages at the first step boundary with equal speeds
    }
    return;
  }
  clutch_pending_ = false;
  if (link_ == shaft_link::disconnected) return;
  const double before = model_.stored_machine_energy(x_, link_);
  link_ = shaft_link::disconnected;
  x_[sx::twist_rad] = 0.0;  // the twisted shaft's spring energy is released as heat
  discrete_loss_j_ += before - model_.stored_machine_energy(x_, link_);
}

void drive_plant::set_load_resistance(double ohm) {
  if (std::isfinite(ohm) && ohm > 0) load_resistance_ohm_ = ohm;
}

void drive_plant::set_load_torque(double nm) {
  if (std::isfinite(nm)) load_torque_nm_ = nm;
}

void drive_plant::set_rotor_locked(bool locked) {
  if (locked && !rotor_locked_) {
    const double before = model_.stored_machine_energy(x_, link_);
    x_[sx::omega_m_rad_s] = 0.0;
    if (link_ == shaft_link::rigid) x_[sx::omega_l_rad_s] = 0.0;
    discrete_loss_j_ += before - model_.stored_machine_energy(x_, link_);
  }
  rotor_locked_ = locked;
}

void drive_plant::set_open_phase(int phase) {
  open_phase_ = phase >= 0 && phase <= 2 ? phase : -1;
  hold_open_phase();
}

void drive_plant::set_dc_source_step(double v) {
  if (std::isfinite(v)) dc_source_step_v_ = v;
}

void drive_plant::set_load_torque_step(double nm) {
  if (std::isfinite(nm)) load_torque_step_nm_ = nm;
}

void drive_plant::hold_open_phase() {
  if (open_phase_ < 0) return;
  // Removes the open phase's current i_x = c . i by the jump a voltage impulse
  // along c makes (delta psi = Lambda c, so delta i = Lambda L^-1 c): at the
  // fault itself, and the integrator's drift of c . i from 0 after each
  // substep (rounding-level). The field energy it takes is a discrete loss.
  double cd, cq;
  drive_model::phase_direction(open_phase_, ref_e_.c, ref_e_.s, cd, cq);
  const double ix = cd * x_[sx::id_a] + cq * x_[sx::iq_a];
  if (ix == 0.0) return;
  const double gd = cd / config_.motor.ld_h, gq = cq / config_.motor.lq_h;
  const double k = ix / (cd * gd + cq * gq);
  const double before = model_.stored_machine_energy(x_, link_);
  x_[sx::id_a] -= k * gd;
  x_[sx::iq_a] -= k * gq;
  discrete_loss_j_ += before - model_.stored_machine_energy(x_, link_);
}

drive_input drive_plant::make_input(const drive_command& cmd) const {
  drive_input u;
  u.command = faults_ != 0 ? inverter_command::disabled : cmd.command;
  u.vd_v = cmd.vd_v;
  u.vq_v = cmd.vq_v;
  for (int i = 0; i < 3; ++i) u.pole_v[i] = cmd.pole_v[i];
  u.load_torque_nm = load_torque_nm_ + load_torque_step_nm_;
  u.open_phase = open_phase_;
  u.dc_source_step_v = dc_source_step_v_;
  u.load_resistance_ohm = load_resistance_ohm_;
  u.link = link_;
  u.rotor_locked = rotor_locked_;
  u.brake_on = brake_on_;
  u.diodes_blocked = u.command == inverter_command::disabled && diodes_blocked_;
  return u;
}

void drive_plant::step(const drive_command& cmd) {
  if (clutch_pending_ &&
      std::abs(x_[sx::omega_m_rad_s] - x_[sx::omega_l_rad_s]) <= config_.load.clutch_speed_tolerance_rad_s)
    engage_rigid();

  const double h = config_.sample_time_s / config_.substeps;
  const stepped_model sm{model_};
  const double t0 = time_s();
  refresh_angle_refs();  // one sincos per period; the substeps rotate it
  for (int n = 0; n < config_.substeps; ++n) {
    // Re-made every substep: a trip or the diodes may change it mid-period.
    drive_input u = make_input(cmd);
    if (u.command != inverter_command::disabled) {
      diodes_blocked_ = false;
      u.diodes_blocked = false;
    }
    u.theta_e_ref = ref_e_;
    u.cogging_ref = ref_cog_;
    last_input_ = u;
    last_command_ = u.command;
    const drive_state before = x_;
    x_ = rk4_step(sm, x_, u, t0 + n * h, h);
    advance_angle_refs();
    hold_open_phase();
    after_substep(before);
  }
  const double wrapped = x_[sx::theta_m_rad] - k2pi * std::floor(x_[sx::theta_m_rad] / k2pi);
  x_[sx::theta_m_rad] = wrapped;
  ++step_;
  refresh_angle_refs();
}

void drive_plant::refresh_angle_refs() {
  ref_e_ = model_.theta_e_ref(x_);
  ref_cog_ = model_.cogging_ref(x_);
}

void drive_plant::advance_angle_refs() {
  // The rotor turned by w_e h <= ~0.2 rad in the substep: rotate the references
  // (sincos_near) instead of calling the trigonometric functions again.
  const double a = config_.motor.pole_pairs * x_[sx::theta_m_rad];
  double c, s;
  drive_model::sincos_near(ref_e_, a, c, s);
  ref_e_ = {a, c, s};
  if (config_.motor.cogging_torque_nm != 0.0) {
    const double b = config_.motor.cogging_order_per_rev * x_[sx::theta_m_rad] + config_.motor.cogging_phase_rad;
    drive_model::sincos_near(ref_cog_, b, c, s);
    ref_cog_ = {b, c, s};
  }
}

void drive_plant::after_substep(const drive_state& before) {
  const auto& inv = config_.inverter;
  // Diode rectifier of a disabled inverter: a current that falls through zero
  // is stopped by the diodes; it starts again when the back-EMF exceeds the
  // rectifier's limit (drive_model::diode_limit_v).
  if (last_command_ == inverter_command::disabled) {
    drive_input probe = last_input_;
    probe.diodes_blocked = false;
    drive_outputs o;
    drive_state z = x_;
    z[sx::id_a] = 0.0;
    z[sx::iq_a] = 0.0;
    (void)model_.derivative(z, probe, 0.0, &o);
    const bool emf_conducts = o.emf_magnitude_v > drive_model::diode_limit_v(dc_link_v());
    if (diodes_blocked_) {
      if (emf_conducts) diodes_blocked_ = false;
    } else {
      // Below the rectifier limit |i| falls monotonically (d|i|/dt <= (|e| - V_m)/L < 0).
      // Once it has passed through zero, or is small enough to reach zero within
      // one substep (|i| <= (V_m + |e|) h / L), the diodes block; the residual
      // field energy (<= 0.75 L |i|^2, a few mJ) is booked as a discrete loss.
      // Without this the sign nonlinearity of the average model chatters about
      // zero current inside the RK4 stages and keeps braking the rotor.
      const double dot = x_[sx::id_a] * before[sx::id_a] + x_[sx::iq_a] * before[sx::iq_a];
      const double mag = std::hypot(x_[sx::id_a], x_[sx::iq_a]);
      const double h = config_.sample_time_s / config_.substeps;
      const double reach = (drive_model::diode_limit_v(dc_link_v()) + o.emf_magnitude_v) * h /
                           std::min(config_.motor.ld_h, config_.motor.lq_h);
      if (!emf_conducts && (dot <= 0.0 || mag <= reach)) {
        const double w = model_.stored_machine_energy(x_, link_);
        x_[sx::id_a] = 0.0;
        x_[sx::iq_a] = 0.0;
        discrete_loss_j_ += w - model_.stored_machine_energy(x_, link_);
        diodes_blocked_ = true;
      }
    }
  } else {
    diodes_blocked_ = false;
  }
  if (inv.dc_link_capacitor) {
    if (x_[sx::vdc_v] > inv.brake_on_v) brake_on_ = true;
    else if (x_[sx::vdc_v] < inv.brake_off_v) brake_on_ = false;
  }
  check_protection();
}

void drive_plant::check_protection() {
  const auto& pr = config_.protection;
  // The peak phase current is at most |i_dq| (amplitude-invariant), so the
  // three phase currents are only computed when the vector is near the limit.
  const double i2 = x_[sx::id_a] * x_[sx::id_a] + x_[sx::iq_a] * x_[sx::iq_a];
  if (i2 > pr.over_current_a * pr.over_current_a && !(faults_ & bus::kFaultOverCurrent)) {
    const auto i = phase_currents_a();
    const double ipk = std::max({std::abs(i[0]), std::abs(i[1]), std::abs(i[2])});
    if (ipk > pr.over_current_a)
      trip(bus::kFaultOverCurrent, "over-current: phase current", ipk, pr.over_current_a, "A");
  }
  const double w = std::abs(x_[sx::omega_m_rad_s]);
  if (w > pr.over_speed_rad_s && !(faults_ & bus::kFaultOverSpeed))
    trip(bus::kFaultOverSpeed, "over-speed: |omega_m|", w, pr.over_speed_rad_s, "rad/s");
  const double v = dc_link_v();
  if (v > pr.over_voltage_v && !(faults_ & bus::kFaultOverVoltage))
    trip(bus::kFaultOverVoltage, "over-voltage: DC link", v, pr.over_voltage_v, "V");
  if (v < pr.under_voltage_v && !(faults_ & bus::kFaultUnderVoltage))
    trip(bus::kFaultUnderVoltage, "under-voltage: DC link", v, pr.under_voltage_v, "V");
}

void drive_plant::trip(std::int32_t bit, const char* what, double value, double limit, const char* unit) {
  const bool first = faults_ == 0;
  faults_ |= bit;
  if (first)
    std::snprintf(trip_cause_.data(), trip_cause_.size(), "%s %.4g %s > %.4g %s at step %lld (t = %.6f s)", what,
                  value, unit, limit, unit, static_cast<long long>(step_), time_s());
}

void drive_plant::latch_fault(std::int32_t bit, const char* cause) {
  const bool first = faults_ == 0;
  faults_ |= bit;
  if (first)
    std::snprintf(trip_cause_.data(), trip_cause_.size(), "%s at step %lld (t = %.6f s)", cause,
                  static_cast<long long>(step_), time_s());
  last_command_ = inverter_command::disabled;
}

double drive_plant::total_inertia_kgm2() const {
  double j = config_.motor.inertia_kgm2;
  if (link_ != shaft_link::disconnected) j += config_.load.inertia_kgm2;
  return j;
}

double drive_plant::total_friction_nms() const {
  double b = config_.motor.friction_nms;
  if (link_ != shaft_link::disconnected) b += config_.load.friction_nms;
  return b;
}

double drive_plant::dc_link_v() const {
  return config_.inverter.dc_link_capacitor ? x_[sx::vdc_v] : config_.inverter.dc_link_v + dc_source_step_v_;
}

double drive_plant::electrical_angle_rad() const {
  double th = std::fmod(config_.motor.pole_pairs * x_[sx::theta_m_rad], k2pi);
  return th < 0 ? th + k2pi : th;
}

std::array<double, 3> drive_plant::phase_currents_a() const {
  // Inverse amplitude-invariant Park: i_x = i_d cos(th_x) - i_q sin(th_x).
  const double id = x_[sx::id_a], iq = x_[sx::iq_a];
  const double c = ref_e_.c, s = ref_e_.s;  // kept current with the state
  constexpr double c120 = -0.5, s120 = std::numbers::sqrt3 / 2;
  // th - 2 pi/3 and th + 2 pi/3 by the angle-sum formulas
  const double cb = c * c120 + s * s120, sb = s * c120 - c * s120;
  const double cc = c * c120 - s * s120, sc = s * c120 + c * s120;
  return {id * c - iq * s, id * cb - iq * sb, id * cc - iq * sc};
}

drive_outputs drive_plant::outputs() const {
  drive_outputs o;
  (void)model_.derivative(x_, last_input_, time_s(), &o);
  return o;
}

energy_account drive_plant::energy() const {
  energy_account e;
  e.terminal_in_j = x_[sx::e_terminal_j];
  e.stator_cu_j = x_[sx::e_stator_cu_j];
  e.friction_j = x_[sx::e_friction_j];
  e.load_torque_work_j = x_[sx::e_load_torque_j];
  e.shaft_damping_j = x_[sx::e_shaft_damp_j];
  e.armature_cu_j = x_[sx::e_armature_cu_j];
  e.load_resistor_j = x_[sx::e_load_res_j];
  e.discrete_loss_j = discrete_loss_j_;
  e.stored_j = model_.stored_machine_energy(x_, link_);
  e.stored_initial_j = stored_initial_j_;
  e.machine_residual_j = e.terminal_in_j - (e.stator_cu_j + e.friction_j + e.load_torque_work_j +
                                            e.shaft_damping_j + e.armature_cu_j + e.load_resistor_j +
                                            e.discrete_loss_j + (e.stored_j - e.stored_initial_j));
  e.source_in_j = x_[sx::e_source_j];
  e.source_loss_j = x_[sx::e_source_loss_j];
  e.brake_j = x_[sx::e_brake_j];
  e.capacitor_delta_j = model_.capacitor_energy(x_) - capacitor_initial_j_;
  if (config_.inverter.dc_link_capacitor)
    e.link_residual_j = e.source_in_j - e.source_loss_j - e.brake_j - e.terminal_in_j - e.capacitor_delta_j;
  return e;
}

}  // namespace relayrig::plantsim
