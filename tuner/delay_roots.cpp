#include "tuner/delay_roots.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

namespace relayrig::tuner {

using complex_d = std::complex<double>;

complex_d pi_characteristic_equation::value(complex_d s) const {
  return s * s + p * s + k * (kp * s + ki) * std::exp(-dead_time_s * s);
}

complex_d pi_characteristic_equation::derivative(complex_d s) const {
  const complex_d e = std::exp(-dead_time_s * s);
  return 2.0 * s + p + k * kp * e - dead_time_s * k * (kp * s + ki) * e;
}

double pi_characteristic_equation::term_scale(complex_d s) const {
  const double e = std::exp(-dead_time_s * s.real());
  return std::max({std::norm(s), std::abs(p * s), std::abs(k) * (std::abs(kp * s) + std::abs(ki)) * e, 1e-300});
}

namespace {

// Chebyshev differentiation matrix on the N + 1 points x_j = cos(pi j / N)
// (Trefethen, "Spectral Methods in MATLAB", cheb.m).
Eigen::MatrixXd chebyshev_differentiation(int n) {
  Eigen::VectorXd x(n + 1), c(n + 1);
  for (int j = 0; j <= n; ++j) {
    x(j) = std::cos(std::numbers::pi * j / n);
    c(j) = ((j == 0 || j == n) ? 2.0 : 1.0) * ((j % 2) ? -1.0 : 1.0);
  }
  Eigen::MatrixXd d(n + 1, n + 1);
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) d(i, j) = (i == j) ? 0.0 : (c(i) / c(j)) / (x(i) - x(j));
  for (int i = 0; i <= n; ++i) d(i, i) = -d.row(i).sum();  // negative sum trick: exact on constants
  return d;
}

// Newton's method on f from s0; empty if it does not converge to a root. A root
// is accepted by its residual, or - for a multiple root, where Newton converges
// only linearly and the relative residual stays O(1) - by its vanishing steps.
std::optional<complex_d> newton_polish(const pi_characteristic_equation& eq, complex_d s) {
  double last_step = 1e300;
  for (int i = 0; i < 60; ++i) {
    const complex_d f = eq.value(s);
    const complex_d df = eq.derivative(s);
    if (f == 0.0) {
      last_step = 0.0;
      break;
    }
    if (std::abs(df) == 0.0) break;
    const complex_d step = f / df;
    s -= step;
    last_step = std::abs(step);
    if (last_step <= 1e-14 * (1.0 + std::abs(s))) break;
  }
  if (!std::isfinite(s.real()) || !std::isfinite(s.imag())) return std::nullopt;
  if (std::abs(eq.value(s)) <= 1e-9 * eq.term_scale(s)) return s;
  if (last_step <= 1e-10 * (1.0 + std::abs(s))) return s;
  return std::nullopt;
}

void sort_and_deduplicate(std::vector<complex_d>& roots) {
  std::sort(roots.begin(), roots.end(), [](complex_d a, complex_d b) {
    return a.real() != b.real() ? a.real() > b.real() : a.imag() < b.imag();
  });
  std::vector<complex_d> unique;
  for (const auto& r : roots) {
    const bool seen = std::any_of(unique.begin(), unique.end(),
                                  [&](complex_d u) { return std::abs(u - r) <= 1e-7 * (1.0 + std::abs(r)); });
    if (!seen) unique.push_back(r);
  }
  roots.swap(unique);
}

}  // namespace

std::vector<complex_d> rightmost_roots(const pi_characteristic_equation& eq, int count, int order) {
  std::vector<complex_d> roots;
  if (eq.dead_time_s == 0.0) {
    // s^2 + (p + k K_p) s + k K_i = 0
    const double b = eq.p + eq.k * eq.kp, c = eq.k * eq.ki;
    const complex_d disc = std::sqrt(complex_d(b * b - 4.0 * c));
    const complex_d big = (b >= 0.0) ? (-b - disc) / 2.0 : (-b + disc) / 2.0;
    roots.push_back(big);
    roots.push_back(std::abs(big) > 0.0 ? complex_d(c) / big : complex_d(0.0));
    for (auto& r : roots)
      if (r.imag() < 0.0) r = std::conj(r);
    sort_and_deduplicate(roots);
    if (static_cast<int>(roots.size()) > count) roots.resize(count);
    return roots;
  }
  // Generator of x' = A x(t) + A_d x(t - h) on the state x(theta), theta in [-h, 0],
  // collocated at theta_j = h (x_j - 1)/2: theta_0 = 0, theta_N = -h.
  // seed 2 eq. 9 (general plant form): A = [0 1; 0 -p], A_d = [0 0; -k K_i, -k K_p].
  const int n = std::max(order, 4);
  const double h = eq.dead_time_s;
  const Eigen::MatrixXd d = chebyshev_differentiation(n) * (2.0 / h);
  const int m = 2 * (n + 1);
  Eigen::MatrixXd gen = Eigen::MatrixXd::Zero(m, m);
  gen(0, 1) = 1.0;
  gen(1, 1) = -eq.p;
  gen(1, 2 * n + 0) = -eq.k * eq.ki;
  gen(1, 2 * n + 1) = -eq.k * eq.kp;
  for (int i = 1; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      gen(2 * i, 2 * j) = d(i, j);
      gen(2 * i + 1, 2 * j + 1) = d(i, j);
    }
  Eigen::EigenSolver<Eigen::MatrixXd> solver(gen, false);
  std::vector<complex_d> candidates;
  for (int i = 0; i < m; ++i) {
    const complex_d z = solver.eigenvalues()(i);
    if (z.imag() >= -1e-12 * (1.0 + std::abs(z))) candidates.push_back(z);
  }
  std::sort(candidates.begin(), candidates.end(), [](complex_d a, complex_d b) { return a.real() > b.real(); });
  // Polish the rightmost candidates; spurious far-left collocation modes fail Newton or move.
  const std::size_t tries = std::min<std::size_t>(candidates.size(), static_cast<std::size_t>(2 * count + 4));
  for (std::size_t i = 0; i < tries; ++i) {
    auto r = newton_polish(eq, candidates[i]);
    if (!r) continue;
    if (std::abs(r->imag()) <= 1e-12 * (1.0 + std::abs(*r))) *r = complex_d(r->real(), 0.0);
    if (r->imag() < 0.0) *r = std::conj(*r);
    roots.push_back(*r);
  }
  sort_and_deduplicate(roots);
  if (static_cast<int>(roots.size()) > count) roots.resize(count);
  return roots;
}

int count_roots_right_of(const pi_characteristic_equation& eq, double sigma) {
  // On Re s >= sigma: |e^{-hs}| <= E = e^{-h sigma}, so a root satisfies
  // |s|^2 - (p + |k K_p| E)|s| - |k K_i| E <= 0, i.e. |s| <= r_max.
  const double e = std::exp(-eq.dead_time_s * sigma);
  const double b = std::abs(eq.p) + std::abs(eq.k * eq.kp) * e, c = std::abs(eq.k * eq.ki) * e;
  const double r_max = 0.5 * (b + std::sqrt(b * b + 4.0 * c)) + 1.0;
  const double right = std::max(r_max, sigma + 1.0);
  const complex_d corners[5] = {{sigma, -r_max}, {right, -r_max}, {right, r_max}, {sigma, r_max}, {sigma, -r_max}};
  // Accumulate the change of arg f along the contour, halving the step where
  // the phase moves by more than pi/8 between samples.
  double total = 0.0;
  for (int side = 0; side < 4; ++side) {
    const complex_d a = corners[side], z = corners[side + 1];
    double t = 0.0;
    complex_d f_prev = eq.value(a);
    double dt = 1.0 / 512.0;
    while (t < 1.0) {
      // Never step further than a quarter of the Newton distance |f/f'| (about the
      // distance to the nearest root): a close double root turns the phase by 2 pi,
      // which sampling cannot see once aliased.
      const complex_d s_prev = a + (z - a) * t;
      const double newton_distance = std::abs(f_prev) / std::max(std::abs(eq.derivative(s_prev)), 1e-300);
      const double step = std::min({dt, 1.0 - t, 0.25 * newton_distance / std::abs(z - a)});
      const complex_d f = eq.value(a + (z - a) * (t + step));
      if (std::abs(f) < 1e-13 * eq.term_scale(a + (z - a) * (t + step))) return -1;
      const double dphi = std::arg(f / f_prev);
      // The step is accepted when the phase moves by less than pi/8 and the two
      // half steps agree with it (a root close to the contour would otherwise alias).
      const complex_d fm = eq.value(a + (z - a) * (t + 0.5 * step));
      const double halves = std::arg(fm / f_prev) + std::arg(f / fm);
      if ((std::abs(dphi) > std::numbers::pi / 8.0 || std::abs(halves - dphi) > 1e-9) && step > 1e-12) {
        dt = step / 2.0;
        continue;
      }
      total += dphi;
      t += step;
      f_prev = f;
      dt = std::min(dt * 1.5, 1.0 / 64.0);
    }
  }
  return static_cast<int>(std::lround(total / (2.0 * std::numbers::pi)));
}

}  // namespace relayrig::tuner
