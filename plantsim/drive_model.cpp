#include "plantsim/drive_model.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace relayrig::plantsim {
namespace {

constexpr double k2pi3 = 2.0 * std::numbers::pi / 3.0;

double sat(double x) { return std::clamp(x, -1.0, 1.0); }

}  // namespace

double drive_model::diode_limit_v(double vdc_v) { return vdc_v / std::numbers::sqrt3; }

void drive_model::phase_direction(int phase, double c0, double s0, double& cd, double& cq) {
  // cos, sin of th - 2 pi x / 3 by the angle-sum formulas (x = 1: th - 120 deg, x = 2: th + 120 deg).
  const double cs = phase == 0 ? 1.0 : std::cos(k2pi3), sn = phase == 0 ? 0.0 : (phase == 1 ? 1.0 : -1.0) * std::sin(k2pi3);
  const double cx = c0 * cs + s0 * sn, sinx = s0 * cs - c0 * sn;
  cd = cx;
  cq = -sinx;
}

drive_model::drive_model(plant_config c) : c_(std::move(c)) {
  const auto& m = c_.motor;
  const auto& l = c_.load;
  inv_ld_ = 1.0 / m.ld_h;
  inv_lq_ = 1.0 / m.lq_h;
  inv_jr_ = 1.0 / m.inertia_kgm2;
  inv_jl_ = l.present ? 1.0 / l.inertia_kgm2 : 0.0;
  inv_jrl_ = 1.0 / (m.inertia_kgm2 + (l.present ? l.inertia_kgm2 : 0.0));
  inv_la_ = l.present ? 1.0 / l.la_h : 0.0;
  inv_band_ = 1.0 / c_.inverter.dead_time_band_a;
  inv_coulomb_band_ = 1.0 / m.coulomb_band_rad_s;
  dead_time_ratio_ = c_.inverter.dead_time_s / c_.sample_time_s;
}

void drive_model::sincos_near(const angle_ref& ref, double a, double& c, double& s) {
  const double d = a - ref.angle;
  if (std::abs(d) > 0.2) {
    c = std::cos(a);
    s = std::sin(a);
    return;
  }
  // |d| <= 0.2: the first omitted terms are d^12/12! < 1e-17 and d^13/13! < 2e-19.
  // Horner form with the reciprocals as constants (a division costs ~15 cycles).
  const double d2 = d * d;
  const double cd =
      1 - d2 * (1.0 / 2) * (1 - d2 * (1.0 / 12) * (1 - d2 * (1.0 / 30) * (1 - d2 * (1.0 / 56) * (1 - d2 * (1.0 / 90)))));
  const double sd =
      d * (1 - d2 * (1.0 / 6) * (1 - d2 * (1.0 / 20) * (1 - d2 * (1.0 / 42) * (1 - d2 * (1.0 / 72) * (1 - d2 * (1.0 / 110))))));
  c = ref.c * cd - ref.s * sd;
  s = ref.s * cd + ref.c * sd;
}

angle_ref drive_model::theta_e_ref(const drive_state& x) const {
  return angle_ref::at(c_.motor.pole_pairs * x[sx::theta_m_rad]);
}

angle_ref drive_model::cogging_ref(const drive_state& x) const {
  const auto& m = c_.motor;
  if (m.cogging_torque_nm == 0.0) return {};
  return angle_ref::at(m.cogging_order_per_rev * x[sx::theta_m_rad] + m.cogging_phase_rad);
}

// PM flux linkage of the phases: psi_a = psi_1 cos th + psi_5 cos 5 th + psi_7 cos 7 th
// (and b, c shifted by -+2 pi/3). The amplitude-invariant Park transform maps
// the 5th (negative sequence) and 7th (positive sequence) onto the 6th in dq:
//   psi_pm_d = psi_1 + (psi_5 + psi_7) cos 6 th,   psi_pm_q = (psi_7 - psi_5) sin 6 th.
// These, with the inductances and the cogging energy W_cog(theta_m), make one
// co-energy  W' = 1.5 (L_d i_d^2 / 2 + L_q i_q^2 / 2 + psi_pm_d i_d + psi_pm_q i_q) - W_cog;
// both the EMF (d psi_pm / dt) and the torque below are its derivatives, so the
// power balance holds exactly in the continuous model.
drive_model::pm_flux drive_model::pm_flux_at(double theta_e) const {
  return pm_flux_from(std::cos(theta_e), std::sin(theta_e));
}

drive_model::pm_flux drive_model::pm_flux_from(double c1, double s1) const {
  const auto& m = c_.motor;
  pm_flux f{m.flux_wb, 0.0, 0.0, 0.0};
  const double a = m.flux_h5_wb + m.flux_h7_wb;
  const double b = m.flux_h7_wb - m.flux_h5_wb;
  if (a != 0.0 || b != 0.0) {
    // cos 6th, sin 6th as (c + j s)^6 = ((c + j s)^3)^2: exact to rounding, no libm call.
    const double c2 = c1 * c1 - s1 * s1, s2 = 2 * c1 * s1;
    const double c3 = c2 * c1 - s2 * s1, s3 = s2 * c1 + c2 * s1;
    const double c6 = c3 * c3 - s3 * s3, s6 = 2 * c3 * s3;
    f.psi_d += a * c6;
    f.psi_q = b * s6;
    f.dpsi_d = -6.0 * a * s6;
    f.dpsi_q = 6.0 * b * c6;
  }
  return f;
}

// W_cog = (T_cog / N) (1 - cos(N theta_m + phi)) >= 0, so T_cog = -dW/dtheta = -T sin(N theta_m + phi).
double drive_model::cogging_energy_j(double theta_m) const {
  const auto& m = c_.motor;
  if (m.cogging_torque_nm == 0.0) return 0.0;
  const double n = m.cogging_order_per_rev;
  return m.cogging_torque_nm / n * (1.0 - std::cos(n * theta_m + m.cogging_phase_rad));
}

double drive_model::cogging_torque_nm(double theta_m) const {
  const auto& m = c_.motor;
  if (m.cogging_torque_nm == 0.0) return 0.0;
  const double n = m.cogging_order_per_rev;
  return -m.cogging_torque_nm * std::sin(n * theta_m + m.cogging_phase_rad);
}

drive_state drive_model::derivative(const drive_state& x, const drive_input& u, double /*t_s*/,
                                    drive_outputs* out) const {
  const auto& m = c_.motor;
  const auto& inv = c_.inverter;
  const auto& ld = c_.load;
  drive_state dx = drive_state::Zero();

  const double p = m.pole_pairs;
  const double id = x[sx::id_a], iq = x[sx::iq_a];
  const double th_m = x[sx::theta_m_rad];
  const double w_m = x[sx::omega_m_rad_s];
  const double th_e = p * th_m;
  const double w_e = p * w_m;  // electrical speed couples the axes (seed 1 sec. 2.1 erratum)
  const double source_v = inv.dc_link_v + u.dc_source_step_v;  // the rectifier's source (a DC-link step fault)
  const double vdc = inv.dc_link_capacitor ? std::max(x[sx::vdc_v], 1e-3) : source_v;

  double c0, s0;
  sincos_near(u.theta_e_ref, th_e, c0, s0);
  const pm_flux f = pm_flux_from(c0, s0);
  const double psi_d = m.ld_h * id + f.psi_d;
  const double psi_q = m.lq_h * iq + f.psi_q;
  // Back-EMF vector: v = R i + L di/dt + e.
  const double e_d = w_e * f.dpsi_d - w_e * psi_q;
  const double e_q = w_e * f.dpsi_q + w_e * psi_d;

  // ---- inverter (average model) -> applied dq voltage ----
  double vd = 0.0, vq = 0.0;
  bool currents_frozen = false;
  switch (u.command) {
    case inverter_command::ideal_dq:
      vd = u.vd_v;
      vq = u.vq_v;
      break;
    case inverter_command::pole_voltages: {
      // cos/sin of th -+ 2 pi/3 from the angle-sum formulas (one sincos per call).
      const double cm = c0 * std::cos(k2pi3) + s0 * std::sin(k2pi3);
      const double sm = s0 * std::cos(k2pi3) - c0 * std::sin(k2pi3);
      const double cp = c0 * std::cos(k2pi3) - s0 * std::sin(k2pi3);
      const double sp = s0 * std::cos(k2pi3) + c0 * std::sin(k2pi3);
      double va = std::clamp(u.pole_v[0], -0.5 * vdc, 0.5 * vdc);
      double vb = std::clamp(u.pole_v[1], -0.5 * vdc, 0.5 * vdc);
      double vc = std::clamp(u.pole_v[2], -0.5 * vdc, 0.5 * vdc);
      if (inv.dead_time_s > 0.0) {
        // During the dead time the diodes choose the rail by the current's sign:
        // an average error -(t_d / T_pwm) V_dc sign(i) per leg, a relay at the
        // current's zero crossing (smoothed over dead_time_band_a).
        const double dv = dead_time_ratio_ * vdc;
        const double ia = id * c0 - iq * s0;
        const double ib = id * cm - iq * sm;
        const double ic = id * cp - iq * sp;
        va = std::clamp(va - dv * sat(ia * inv_band_), -0.5 * vdc, 0.5 * vdc);
        vb = std::clamp(vb - dv * sat(ib * inv_band_), -0.5 * vdc, 0.5 * vdc);
        vc = std::clamp(vc - dv * sat(ic * inv_band_), -0.5 * vdc, 0.5 * vdc);
      }
      // Amplitude-invariant Park; the common mode of the legs drops out (isolated neutral).
      vd = (2.0 / 3.0) * (va * c0 + vb * cm + vc * cp);
      vq = -(2.0 / 3.0) * (va * s0 + vb * sm + vc * sp);
      break;
    }
    case inverter_command::disabled: {
      // Diode rectifier, average-value model: the bridge's fundamental is in
      // phase with the current and limited to V_dc/sqrt 3; it conducts only
      // while |e| exceeds that (above base speed), otherwise the currents are 0.
      const double vm = diode_limit_v(vdc);
      const double imag = std::hypot(id, iq);
      if (u.diodes_blocked) {
        currents_frozen = true;
        vd = e_d;  // open terminals float at the back-EMF
        vq = e_q;
      } else if (imag > 1e-9) {
        vd = -vm * id / imag;
        vq = -vm * iq / imag;
      } else {
        const double emag = std::hypot(e_d, e_q);
        if (emag > 0.0) {
          vd = vm * e_d / emag;
          vq = vm * e_q / emag;
        }
      }
      break;
    }
    case inverter_command::short_circuit:
      break;
  }

  if (u.open_phase >= 0 && !currents_frozen) {
    // An open terminal on phase x: its current i_x = c . i_dq stays 0, so
    // c . di/dt = -dc/dt . i with dc/dt = w_e (-sin th_x, -cos th_x) = w_e (cq, -cd).
    // The floating terminal's voltage is the multiplier lambda along c (the
    // open leg's pole voltage lies along c too, so it drops out); it does no
    // work (lambda c . i = 0), so the power balance holds unchanged.
    double cd, cq;
    phase_direction(u.open_phase, c0, s0, cd, cq);
    const double ad = (vd - m.rs_ohm * id - e_d) * inv_ld_, aq = (vq - m.rs_ohm * iq - e_q) * inv_lq_;
    const double dc_dot_i = w_e * (cq * id - cd * iq);
    const double lambda = (-dc_dot_i - (cd * ad + cq * aq)) / (cd * cd * inv_ld_ + cq * cq * inv_lq_);
    vd += lambda * cd;
    vq += lambda * cq;
  }

  if (!currents_frozen) {
    dx[sx::id_a] = (vd - m.rs_ohm * id - e_d) * inv_ld_;
    dx[sx::iq_a] = (vq - m.rs_ohm * iq - e_q) * inv_lq_;
  }

  // T = 1.5 p (psi_d i_q - psi_q i_d + dpsi_pm/dtheta_e . i) + T_cog; for a PMSM
  // without harmonics this is 1.5 p (psi_f i_q + (L_d - L_q) i_d i_q).
  double t_cog = 0.0;
  if (m.cogging_torque_nm != 0.0) {
    double cc, sc;
    sincos_near(u.cogging_ref, m.cogging_order_per_rev * th_m + m.cogging_phase_rad, cc, sc);
    t_cog = -m.cogging_torque_nm * sc;
  }
  const double t_e = 1.5 * p * (psi_d * iq - psi_q * id + f.dpsi_d * id + f.dpsi_q * iq) + t_cog;

  // ---- mechanics ----
  const double fr_m = m.friction_nms * w_m + m.coulomb_friction_nm * sat(w_m * inv_coulomb_band_);
  const double w_l = x[sx::omega_l_rad_s];
  double fr_l = 0.0, t_dc = 0.0, t_shaft = 0.0;
  if (ld.present) {
    const double r_load = u.load_resistance_ohm;
    const double ia = x[sx::ia_a];
    dx[sx::ia_a] = (ld.ke_vs_rad * w_l - (ld.ra_ohm + r_load) * ia) * inv_la_;
    t_dc = ld.ke_vs_rad * ia;  // k_t = k_e (SI): braking torque of the generator
    fr_l = ld.friction_nms * w_l;
    dx[sx::e_armature_cu_j] = ld.ra_ohm * ia * ia;
    dx[sx::e_load_res_j] = r_load * ia * ia;
  }
  const double t_load = u.load_torque_nm;
  switch (u.link) {
    case shaft_link::disconnected:
      if (!u.rotor_locked) dx[sx::omega_m_rad_s] = (t_e - fr_m - t_load) * inv_jr_;
      if (ld.present) dx[sx::omega_l_rad_s] = (-t_dc - fr_l) * inv_jl_;
      break;
    case shaft_link::rigid:
      if (!u.rotor_locked) {
        dx[sx::omega_m_rad_s] = (t_e - fr_m - t_load - t_dc - fr_l) * inv_jrl_;
        dx[sx::omega_l_rad_s] = dx[sx::omega_m_rad_s];
      }
      t_shaft = t_dc + fr_l + ld.inertia_kgm2 * dx[sx::omega_l_rad_s];
      break;
    case shaft_link::compliant: {
      const double dw = w_m - w_l;
      t_shaft = ld.stiffness_nm_rad * x[sx::twist_rad] + ld.damping_nms_rad * dw;
      if (!u.rotor_locked) dx[sx::omega_m_rad_s] = (t_e - fr_m - t_load - t_shaft) * inv_jr_;
      dx[sx::omega_l_rad_s] = (t_shaft - t_dc - fr_l) * inv_jl_;
      dx[sx::twist_rad] = dw;
      dx[sx::e_shaft_damp_j] = ld.damping_nms_rad * dw * dw;
      break;
    }
  }
  dx[sx::theta_m_rad] = u.rotor_locked ? 0.0 : w_m;
  const double w_m_eff = u.rotor_locked ? 0.0 : w_m;

  // ---- energy flows ----
  const double p_term = 1.5 * (vd * id + vq * iq);
  dx[sx::e_terminal_j] = currents_frozen ? 0.0 : p_term;
  dx[sx::e_stator_cu_j] = 1.5 * m.rs_ohm * (id * id + iq * iq);
  dx[sx::e_friction_j] = fr_m * w_m_eff + fr_l * w_l;
  dx[sx::e_load_torque_j] = t_load * w_m_eff;

  // ---- DC link ----
  if (inv.dc_link_capacitor) {
    const double i_rect = std::max(0.0, (source_v - vdc) / inv.source_resistance_ohm);
    const double i_brake = u.brake_on ? vdc / inv.brake_resistance_ohm : 0.0;
    const double i_inv = (currents_frozen ? 0.0 : p_term) / vdc;
    dx[sx::vdc_v] = (i_rect - i_inv - i_brake) / inv.capacitance_f;
    dx[sx::e_source_j] = source_v * i_rect;
    dx[sx::e_source_loss_j] = inv.source_resistance_ohm * i_rect * i_rect;
    dx[sx::e_brake_j] = vdc * i_brake;
  }

  if (out) {
    out->vd_v = vd;
    out->vq_v = vq;
    out->torque_nm = t_e;
    out->cogging_nm = t_cog;
    out->shaft_torque_nm = t_shaft;
    out->p_link_w = currents_frozen ? 0.0 : p_term;
    out->emf_magnitude_v = std::hypot(e_d, e_q);
  }
  return dx;
}

double drive_model::stored_machine_energy(const drive_state& x, shaft_link link) const {
  const auto& m = c_.motor;
  const auto& ld = c_.load;
  const double id = x[sx::id_a], iq = x[sx::iq_a];
  // Field energy of the dq windings (amplitude-invariant: factor 1.5).
  double w = 0.75 * (m.ld_h * id * id + m.lq_h * iq * iq);
  w += cogging_energy_j(x[sx::theta_m_rad]);
  w += 0.5 * m.inertia_kgm2 * x[sx::omega_m_rad_s] * x[sx::omega_m_rad_s];
  if (ld.present) {
    w += 0.5 * ld.inertia_kgm2 * x[sx::omega_l_rad_s] * x[sx::omega_l_rad_s];
    w += 0.5 * ld.la_h * x[sx::ia_a] * x[sx::ia_a];
    if (link == shaft_link::compliant) w += 0.5 * ld.stiffness_nm_rad * x[sx::twist_rad] * x[sx::twist_rad];
  }
  return w;
}

double drive_model::capacitor_energy(const drive_state& x) const {
  if (!c_.inverter.dc_link_capacitor) return 0.0;
  return 0.5 * c_.inverter.capacitance_f * x[sx::vdc_v] * x[sx::vdc_v];
}

}  // namespace relayrig::plantsim
