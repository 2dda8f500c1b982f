#include "tuner/speed_loop_model.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "control/pi_controller.hpp"
#include "tuner/margins.hpp"

namespace relayrig::tuner {
namespace {

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

}  // namespace

double speed_loop_truth::equivalent_damping_nms() const {
  double b = friction_nms;
  if (load_connected) b += load_ke_vs_rad * load_ke_vs_rad / (load_ra_ohm + load_resistance_ohm);
  return b;
}

double speed_loop_truth::operating_current_a() const {
  const double torque = coulomb_friction_nm + equivalent_damping_nms() * speed_rad_s;
  const double c = std::cos(frame_error_rad), s = std::sin(frame_error_rad);
  // 3/2 p c I (psi - (L_d - L_q) s I) = T: a fixed point, |(L_d - L_q) s I| << psi for any drive.
  double i = torque / (torque_constant_nm_a() * c);
  for (int k = 0; k < 50; ++k) i = torque / (1.5 * pole_pairs * c * (flux_wb - (ld_h - lq_h) * s * i));
  return i;
}

std::string speed_loop_truth::why_invalid() const {
  const std::pair<const char*, double> positive[] = {{"rs_ohm", rs_ohm},
                                                     {"ld_h", ld_h},
                                                     {"lq_h", lq_h},
                                                     {"flux_wb", flux_wb},
                                                     {"inertia_kgm2", inertia_kgm2},
                                                     {"current_sample_time_s", current_sample_time_s},
                                                     {"current_kp", current_kp},
                                                     {"speed_rad_s", speed_rad_s}};
  for (const auto& [name, v] : positive)
    if (!std::isfinite(v) || !(v > 0.0)) return std::string(name) + ": expected a value > 0, got " + number(v);
  const std::pair<const char*, double> non_negative[] = {
      {"friction_nms", friction_nms}, {"coulomb_friction_nm", coulomb_friction_nm}, {"current_ki", current_ki}};
  for (const auto& [name, v] : non_negative)
    if (!std::isfinite(v) || v < 0.0) return std::string(name) + ": expected a value >= 0, got " + number(v);
  if (pole_pairs < 1) return "pole_pairs: expected >= 1, got " + std::to_string(pole_pairs);
  if (speed_loop_divider < 1) return "speed_loop_divider: expected >= 1, got " + std::to_string(speed_loop_divider);
  if (converter_delay_steps != 0 && converter_delay_steps != 1)
    return "converter_delay_steps: expected 0 or 1, got " + std::to_string(converter_delay_steps);
  if (load_connected) {
    if (!std::isfinite(load_ke_vs_rad) || !(load_ke_vs_rad > 0.0))
      return "load_ke_vs_rad: expected a value > 0, got " + number(load_ke_vs_rad);
    if (!std::isfinite(load_la_h) || load_la_h < 0.0) return "load_la_h: expected a value >= 0, got " + number(load_la_h);
    if (!std::isfinite(load_ra_ohm + load_resistance_ohm) || !(load_ra_ohm + load_resistance_ohm > 0.0))
      return "load_resistance_ohm: expected R_a + R_load > 0, got " + number(load_ra_ohm + load_resistance_ohm);
  }
  return {};
}

speed_loop_model::speed_loop_model(const speed_loop_truth& t) : truth_(t) {
  if (const std::string why = t.why_invalid(); !why.empty()) throw std::invalid_argument(why);
  const double ts = t.current_sample_time_s;
  const int n_div = t.speed_loop_divider;
  ts_speed_ = ts * n_div;
  const double p = t.pole_pairs, we0 = p * t.speed_rad_s;
  // The controller's frame leads the rotor's by delta: it reads i' = M i and
  // applies v = R v' (M = R(-delta), R = R(delta)); it holds i_d' = 0, i_q' = I.
  const double cd = std::cos(t.frame_error_rad), sd = std::sin(t.frame_error_rad);
  Eigen::Matrix2d measured, applied;
  measured << cd, sd, -sd, cd;
  applied << cd, -sd, sd, cd;
  const double i_op = t.operating_current_a();
  const double id0 = -sd * i_op, iq0 = cd * i_op;
  const double kt = 1.5 * p * (t.flux_wb + (t.ld_h - t.lq_h) * id0);  // d torque / d i_q at the operating point
  const bool armature = t.load_connected && t.load_la_h > 0.0;
  // A clutched armature without inductance is pure damping (in B_eq).
  const double b = armature ? t.friction_nms : t.equivalent_damping_nms();

  // ---- the machine and shaft, continuous, small signal: x = [i_d, i_q, w, theta_m(, i_a)] ----
  enum { id = 0, iq = 1, w = 2, theta = 3, ia = 4 };
  const int nc = armature ? 5 : 4;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(nc, nc), bv = Eigen::MatrixXd::Zero(nc, 2);
  a(id, id) = -t.rs_ohm / t.ld_h;
  a(id, iq) = we0 * t.lq_h / t.ld_h;
  a(id, w) = p * t.lq_h * iq0 / t.ld_h;  // d(w_e L_q i_q)/d w at (w_0, i_q0)
  a(iq, id) = -we0 * t.ld_h / t.lq_h;
  a(iq, iq) = -t.rs_ohm / t.lq_h;
  a(iq, w) = -p * (t.flux_wb + t.ld_h * id0) / t.lq_h;   // the back-EMF (and w_e L_d i_d)
  a(w, id) = 1.5 * p * (t.ld_h - t.lq_h) * iq0 / t.inertia_kgm2;  // reluctance torque
  a(w, iq) = kt / t.inertia_kgm2;
  a(w, w) = -b / t.inertia_kgm2;
  a(theta, w) = 1.0;
  if (armature) {
    a(w, ia) = -t.load_ke_vs_rad / t.inertia_kgm2;
    a(ia, w) = t.load_ke_vs_rad / t.load_la_h;
    a(ia, ia) = -(t.load_ra_ohm + t.load_resistance_ohm) / t.load_la_h;
  }
  bv(id, 0) = 1.0 / t.ld_h;
  bv(iq, 1) = 1.0 / t.lq_h;
  // Exact ZOH over one period: exp([[A, B], [0, 0]] T_s).
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(nc + 2, nc + 2);
  aug.topLeftCorner(nc, nc) = a * ts;
  aug.topRightCorner(nc, 2) = bv * ts;
  const Eigen::MatrixXd e = aug.exp();
  const Eigen::MatrixXd ad = e.topLeftCorner(nc, nc);
  const Eigen::MatrixXd bd = e.topRightCorner(nc, 2) * applied;  // of the controller's voltages

  // ---- one current period of plant + firmware: X = [x, I_d, I_q, e_d', e_q'(, v_d', v_q')] ----
  // Tustin PI (control/pi_controller.hpp): I[k] = I[k-1] + c (e[k] + e[k-1]),
  // v[k] = K_p e[k] + I[k], c = K_i T_s/2; e_d = -i_d, e_q = i_q* - i_q. The
  // command computed from the sensors of step k acts during step k + delay.
  const bool delayed = t.converter_delay_steps == 1;
  const int ii = nc, ep = nc + 2, vdel = nc + 4;
  const int n = nc + 4 + (delayed ? 2 : 0);
  const double kp = t.current_kp, c = 0.5 * t.current_ki * ts;
  Eigen::MatrixXd f = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  // v = V X + v_u u, per axis (row 0: d, row 1: q).
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(2, n);
  Eigen::Vector2d v_u(0.0, kp + c);
  for (int axis = 0; axis < 2; ++axis) {
    for (int j = 0; j < 2; ++j) {
      v(axis, j) = -(kp + c) * measured(axis, j);  // -(K_p + c) i', i' = M i
      f(ii + axis, j) = -c * measured(axis, j);
      f(ep + axis, j) = -measured(axis, j);
    }
    v(axis, ii + axis) = 1.0;   // + I[k-1]
    v(axis, ep + axis) = c;     // + c e[k-1]
    // I[k] = I[k-1] + c (e[k] + e[k-1]); e[k-1] <- e[k].
    f(ii + axis, ii + axis) = 1.0;
    f(ii + axis, ep + axis) = c;
  }
  g(ii + 1) = c;
  g(ep + 1) = 1.0;
  f.topLeftCorner(nc, nc) = ad;
  if (delayed) {
    f.block(0, vdel, nc, 2) = bd;  // the plant runs on last period's command
    f.block(vdel, 0, 2, n) = v;
    g.segment(vdel, 2) = v_u;
  } else {
    f.topRows(nc) += bd * v;
    g.head(nc) += bd * v_u;
  }

  // ---- lifted to the speed period: i_q* held for N steps ----
  Eigen::MatrixXd fn = Eigen::MatrixXd::Identity(n, n);
  Eigen::VectorXd gn = Eigen::VectorXd::Zero(n);
  for (int k = 0; k < n_div; ++k) {
    gn = f * gn + g;
    fn = f * fn;
  }
  // theta_m drives nothing: drop it and keep its increment over the period,
  // d[n+1] = theta_m[(n+1) N] - theta_m[n N]; w[n] = d[n] / (N T_s).
  std::vector<int> keep;
  for (int i = 0; i < n; ++i)
    if (i != theta) keep.push_back(i);
  const int m = static_cast<int>(keep.size());
  phi_ = Eigen::MatrixXd::Zero(m + 1, m + 1);
  gamma_ = Eigen::VectorXd::Zero(m + 1);
  c_ = Eigen::RowVectorXd::Zero(m + 1);
  for (int r = 0; r < m; ++r) {
    for (int col = 0; col < m; ++col) phi_(r, col) = fn(keep[r], keep[col]);
    gamma_(r) = gn(keep[r]);
  }
  for (int col = 0; col < m; ++col) phi_(m, col) = fn(theta, keep[col]);
  gamma_(m) = gn(theta);
  c_(m) = 1.0 / ts_speed_;
}

std::complex<double> speed_loop_model::response(double omega_rad_s) const {
  using cmat = Eigen::MatrixXcd;
  const std::complex<double> z = std::polar(1.0, omega_rad_s * ts_speed_);
  const auto k = phi_.rows();
  const cmat lhs = z * cmat::Identity(k, k) - phi_.cast<std::complex<double>>();
  const Eigen::VectorXcd x = lhs.partialPivLu().solve(gamma_.cast<std::complex<double>>());
  return (c_.cast<std::complex<double>>() * x)(0);
}

speed_loop_model::evaluation speed_loop_model::evaluate_pi(double kp, double ki, double horizon_s, bool curves) const {
  evaluation out;
  loop_evaluation& ev = out.loop;
  const double tv = ts_speed_;
  const auto pi = control::tustin_pi::of(pi_gains::from_kp_ki(kp, ki), tv);
  const open_loop_response loop = [&](double w) { return pi.response(std::polar(1.0, w * tv)) * response(w); };
  const double w_hi = std::numbers::pi / tv * (1.0 - 1e-9), w_lo = 1e-5 * w_hi;
  ev.margins = compute_margins(loop, w_lo, w_hi, 200);

  // Closed loop at T_v, Tustin PI in the firmware's positional form:
  // e = r - c z, I[n] = I[n-1] + c_i (e[n] + e[n-1]), u = K_p e + I[n].
  const double ci = 0.5 * ki * tv;
  const auto m = phi_.rows();
  const auto nz = m + 2;  // [z, I, e']
  Eigen::MatrixXd acl = Eigen::MatrixXd::Zero(nz, nz);
  Eigen::VectorXd bcl = Eigen::VectorXd::Zero(nz);
  // u = (K_p + c_i)(r - c z) + I + c_i e'
  Eigen::RowVectorXd u_row = Eigen::RowVectorXd::Zero(nz);
  u_row.head(m) = -(kp + ci) * c_;
  u_row(m) = 1.0;
  u_row(m + 1) = ci;
  const double u_r = kp + ci;
  acl.topLeftCorner(m, m) = phi_;
  acl.topRows(m) += gamma_ * u_row;
  bcl.head(m) = gamma_ * u_r;
  acl(m, m) = 1.0;  // I[n] = I[n-1] + c_i (r - c z) + c_i e'
  acl.block(m, 0, 1, m) = -ci * c_;
  acl(m, m + 1) = ci;
  bcl(m) = ci;
  acl.block(m + 1, 0, 1, m) = -c_;  // e' <- r - c z
  bcl(m + 1) = 1.0;
  const Eigen::VectorXcd eig = acl.eigenvalues();
  ev.stable = true;
  for (Eigen::Index i = 0; i < eig.size(); ++i) ev.stable = ev.stable && std::abs(eig(i)) < 1.0 - 1e-12;
  if (ev.stable) ev.bandwidth_rad_s = closed_loop_bandwidth(loop, w_lo, w_hi, 200);

  // Unit reference step, sampled at T_v (the record's instants).
  if (ev.stable || curves) {
    const long samples = std::max(2L, std::lround(horizon_s / tv)) + 1;
    time_response step;
    Eigen::VectorXd x = Eigen::VectorXd::Zero(nz);
    for (long k = 0; k < samples; ++k) {
      const double y = (c_ * x.head(m))(0);
      const double u = (u_row * x)(0) + u_r;
      step.t_s.push_back(k * tv);
      step.y.push_back(y);
      step.u.push_back(u);
      out.peak_current_per_unit_step = std::max(out.peak_current_per_unit_step, std::abs(u));
      if (!(std::abs(y) < 1e12)) break;
      x = acl * x + bcl;
    }
    if (ev.stable) {
      const step_figures fig = measure_unit_step(step, horizon_s);
      ev.overshoot_pct = fig.overshoot_pct;
      ev.rise_time_s = fig.rise_time_s;
      ev.settling_time_s = fig.settling_time_s;
      ev.iae = fig.iae;
      ev.ise = fig.ise;
    }
    ev.integration_step_s = tv;
    if (curves) ev.step = std::move(step);
  }
  if (curves) {
    const int points = 400;
    for (int i = 0; i < points; ++i) {
      const double w = w_lo * std::pow(w_hi / w_lo, double(i) / (points - 1));
      const std::complex<double> l = loop(w);
      ev.frequency.push_back({w, l, 20.0 * std::log10(std::abs(l / (1.0 + l)))});
    }
  }
  return out;
}

}  // namespace relayrig::tuner
