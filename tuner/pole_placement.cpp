#include "tuner/pole_placement.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/LU>

#include "tuner/delay_roots.hpp"


namespace relayrig::tuner {
namespace {

using complex_d = std::complex<double>;

// A gain pair is accepted when the characteristic equation vanishes at every
// assigned pole to this relative accuracy (its terms are O(1) there; the direct
// solve reaches ~1e-15, the Lambert W solve ~1e-13).
constexpr double kAssignmentTolerance = 1e-9;

// seed 2 eq. 9 in the plant form k/(s + p): A = [0 1; 0 -p], A_d = [0 0; -k K_i, -k K_p].
matrix2c matrix_a(const first_order_plant& plant) {
  matrix2c a;
  a << 0.0, 1.0, 0.0, -plant.p;
  return a;
}
matrix2c matrix_ad(const first_order_plant& plant, double kp, double ki) {
  matrix2c ad;
  ad << 0.0, 0.0, -plant.k * ki, -plant.k * kp;
  return ad;
}

}  // namespace

desired_poles poles_for(double zeta, double omega_n) {
  desired_poles d;
  if (zeta < 1.0) {
    d.first = {-zeta * omega_n, omega_n * std::sqrt(1.0 - zeta * zeta)};
    d.second = std::conj(d.first);
  } else {
    const double r = omega_n * std::sqrt(zeta * zeta - 1.0);
    d.first = {-zeta * omega_n + r, 0.0};
    d.second = {-zeta * omega_n - r, 0.0};
    d.complex_pair = false;
  }
  return d;
}

double pole_assignment_residual(const first_order_plant& plant, double kp, double ki, complex_d s) {
  const auto eq = pi_characteristic_equation::of(plant, kp, ki);
  return std::abs(eq.value(s)) / eq.term_scale(s);
}

std::optional<pi_gains> direct_pole_placement(const first_order_plant& plant, double zeta, double omega_n) {
  const auto poles = poles_for(zeta, omega_n);
  const double h = plant.dead_time_s;
  // f(s) = s^2 + p s + k (K_p s + K_i) e^{-hs} = 0  <=>  K_p s + K_i = c(s) = -(s^2 + p s) e^{hs}/k.
  auto c = [&](complex_d s) { return -(s * s + plant.p * s) * std::exp(h * s) / plant.k; };
  pi_gains g;
  if (poles.complex_pair) {
    const complex_d l = poles.first, cl = c(l);
    if (l.imag() == 0.0) return std::nullopt;
    g.kp = cl.imag() / l.imag();       // Im: K_p Im(lambda) = Im c
    g.ki = cl.real() - l.real() * g.kp;  // Re: K_p Re(lambda) + K_i = Re c
  } else if (poles.first == poles.second) {
    // Double pole: f = f' = 0. With f = 0, k (K_p l + K_i) e^{-hl} = -(l^2 + p l), so
    // f' = 2 l + p + k K_p e^{-hl} + h (l^2 + p l) = 0.
    const double l = poles.first.real(), e = std::exp(-h * l);
    g.kp = -(2.0 * l + plant.p + h * (l * l + plant.p * l)) / (plant.k * e);
    g.ki = c(l).real() - g.kp * l;
  } else {
    const double l1 = poles.first.real(), l2 = poles.second.real();
    const double c1 = c(l1).real(), c2 = c(l2).real();
    g.kp = (c1 - c2) / (l1 - l2);
    g.ki = c1 - g.kp * l1;
  }
  if (!std::isfinite(g.kp) || !std::isfinite(g.ki)) return std::nullopt;
  return pi_gains::from_kp_ki(g.kp, g.ki);
}

lambert_w_solve solve_lambert_w_equations(const first_order_plant& plant, double zeta, double omega_n) {
  lambert_w_solve out;
  const auto poles = poles_for(zeta, omega_n);
  const double h = plant.dead_time_s;
  const matrix2c a = matrix_a(plant);
  // The first row of A_d is zero, so W = W_k(A_d h Q) has a zero first row and
  // S = W/h + A (eq. 13) is a companion matrix: the desired poles fix it,
  //   S = [0 1; -l1 l2, l1 + l2],  W = h (S - A).
  matrix2c s;
  s << 0.0, 1.0, -(poles.first * poles.second).real(), (poles.first + poles.second).real();
  const matrix2c w = h * (s - a);
  // Eq. 12 is then linear in A_d: A_d h = W e^{W + A h}; its second row is
  // [-h k K_i, -h k K_p]. The first row and the imaginary parts must vanish.
  const matrix2c e_wah = matrix_exp_2x2(w + a * h);
  const matrix2c adh = w * e_wah;
  // A_d h comes out of a cancellation when the poles are fast (gains ~ e^{-zeta omega_n h}
  // while |W| ~ h omega_n^2): its relative accuracy is ~ 1e-16 times this condition number.
  out.condition = w.norm() * e_wah.norm() / std::max(adh.norm(), 1e-300);
  out.gains = pi_gains::from_kp_ki(-adh(1, 1).real() / (h * plant.k), -adh(1, 0).real() / (h * plant.k));
  const double consistency = std::abs(adh(0, 0)) + std::abs(adh(0, 1)) + std::abs(adh(1, 0).imag()) +
                             std::abs(adh(1, 1).imag());
  // One Q with W e^W = A_d h Q (A_d h is singular, so Q is not unique): from
  // S - A = A_d e^{-S h}, Q = e^{-S h} e^{(S - A) h} (Yi, Nelson and Ulsoy).
  const matrix2c adh_gains = matrix_ad(plant, out.gains.kp, out.gains.ki) * h;
  out.q = matrix_exp_2x2(-s * h) * matrix_exp_2x2((s - a) * h);
  // Checking W_k(A_d h Q) = W loses digits in proportion to the conditioning of
  // forming A_d h (above) and of Q (e^{-Sh} grows like e^{zeta omega_n h}).
  const double q_condition = out.q.norm() * out.q.inverse().norm();
  out.condition *= q_condition;
  const double tolerance = std::clamp(1e-14 * std::max(1.0, out.condition), 1e-10, 1e-6);
  // Which branch on A_d h Q's non-zero eigenvalue gives back W (the zero
  // eigenvalue only has W_0(0) = 0).
  for (int branch : {0, -1, 1}) {
    const auto wk = matrix_lambert_w(adh_gains * out.q, {branch, 0});
    if (!wk || !((*wk - w).norm() <= tolerance * (1.0 + w.norm()))) continue;
    out.branch = branch;
    // Backward error of eq. 12: residual over the size of the terms it balances.
    const matrix2c ek = matrix_exp_2x2(*wk + a * h);
    out.eq12_residual = ((*wk) * ek - adh_gains).norm() / (wk->norm() * ek.norm() + adh_gains.norm()) +
                        consistency / (w.norm() * e_wah.norm() + adh.norm());
    // Eigenvalues of S_k (eq. 13) against the desired poles, via the characteristic
    // polynomial (well conditioned also for the double pole of zeta = 1).
    const matrix2c sk = *wk / h + a;
    const double mag = 1.0 + std::abs(poles.first) + std::abs(poles.second);
    out.eigen_residual = (std::abs(sk.trace() - (poles.first + poles.second)) / mag +
                          std::abs(sk.determinant() - poles.first * poles.second) / (mag * mag));
    out.converged = out.eq12_residual <= tolerance && out.eigen_residual <= std::max(1e-8, tolerance);
    return out;
  }
  return out;
}

pole_placement_outcome design_lambert_w_pi(const first_order_plant& plant, double zeta, double omega_n,
                                           int rightmost_count) {
  pole_placement_outcome outcome;
  const auto poles = poles_for(zeta, omega_n);
  auto residual_at_poles = [&](const pi_gains& g) {
    return std::max(pole_assignment_residual(plant, g.kp, g.ki, poles.first),
                    pole_assignment_residual(plant, g.kp, g.ki, poles.second));
  };
  const auto direct = direct_pole_placement(plant, zeta, omega_n);
  // Written as !(x <= tol) so that a NaN residual (overflowing e^{h lambda}) fails too.
  if (!direct || !(residual_at_poles(*direct) <= kAssignmentTolerance)) {
    outcome.failure = "the characteristic equation cannot be solved for K_p, K_i at the requested poles";
    return outcome;
  }
  const auto lw = solve_lambert_w_equations(plant, zeta, omega_n);
  const double agreement = std::max(std::abs(lw.gains.kp - direct->kp) / (1.0 + std::abs(direct->kp)),
                                    std::abs(lw.gains.ki - direct->ki) / (1.0 + std::abs(direct->ki)));
  // Accept only a solve whose gains make the full complex residual vanish at the
  // poles and that agrees with the direct solution (a spurious solve fails both).
  if (!lw.converged || !(residual_at_poles(lw.gains) <= kAssignmentTolerance) || !(agreement <= 1e-8)) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "no verified Lambert W solution of eqs. 12-13 on branches 0, -1, 1 (the direct solution gives "
                  "K_p = %.6g, K_i = %.6g; condition of eq. 12 %.1e%s)",
                  direct->kp, direct->ki, lw.condition,
                  lw.condition > 1e6 ? ": the poles are too fast for the dead time, the gains are O(e^{-zeta "
                                       "omega_n h}) and the matrix formulation loses its digits"
                                     : "");
    outcome.failure = buf;
    return outcome;
  }
  const std::optional<lambert_w_solve> accepted = lw;
  pole_placement_design d;
  d.gains = accepted->gains;
  d.assigned = poles;
  d.assignment_residual = residual_at_poles(d.gains);
  d.lambert_w = *accepted;
  d.gains_agreement = agreement;
  // Dominance from an independent root finder (collocation + Newton), not from k.
  const auto eq = pi_characteristic_equation::of(plant, d.gains.kp, d.gains.ki);
  d.rightmost = rightmost_roots(eq, std::max(rightmost_count, 3));
  // A simple root is found to about 1e-7 of its size. A double one (zeta = 1:
  // the assigned pair coincides) only to about the square root of that: near a
  // root of multiplicity 2, f(s) ~ f''/2 (s - r)^2, so Newton's stopping
  // residual delta leaves |s - r| ~ sqrt(2 delta / |f''|), and the finder
  // reports it as two roots a few 1e-7 of its size apart (seen: 4e-7 on a
  // current loop's model), which a 1e-7 test would count as a root right of the
  // assigned one.
  const bool double_pole = !poles.complex_pair && poles.first == poles.second;
  const double tol = (double_pole ? std::sqrt(1e-7) : 1e-7) * (1.0 + std::abs(poles.first));
  auto is_assigned = [&](complex_d r) {
    return std::abs(r - poles.first) < tol || std::abs(r - std::conj(poles.second)) < tol;
  };
  const bool found = std::any_of(d.rightmost.begin(), d.rightmost.end(), is_assigned);
  const double assigned_re = poles.first.real();  // the rightmost assigned pole
  const bool nothing_right = std::none_of(d.rightmost.begin(), d.rightmost.end(), [&](complex_d r) {
    return !is_assigned(r) && r.real() >= assigned_re - tol;
  });
  d.dominant = found && nothing_right;
  outcome.design = d;
  return outcome;
}

}  // namespace relayrig::tuner
