#include "tuner/lambert_w.hpp"

#include <array>
#include <cmath>
#include <numbers>

namespace relayrig::tuner {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kInvE = 0.36787944117144232159552377016146;  // 1/e

// Series of W about the branch point -1/e in q = +-sqrt(2 (e z + 1))
// (Corless et al. 1996, eq. 4.22): W = -1 + q - q^2/3 + 11/72 q^3 - 43/540 q^4.
complex_d branch_point_series(complex_d q) {
  return -1.0 + q * (1.0 + q * (-1.0 / 3.0 + q * (11.0 / 72.0 - q * 43.0 / 540.0)));
}

// Asymptotic W_k(z) ~ L1 - L2 + L2/L1 + L2 (L2 - 2)/(2 L1^2), L1 = ln z + 2 pi i k, L2 = ln L1
// (Corless et al. 1996, eq. 4.20), valid for large |L1|.
complex_d asymptotic_guess(complex_d z, int k) {
  const complex_d l1 = std::log(z) + complex_d(0.0, 2.0 * kPi * k);
  const complex_d l2 = std::log(l1);
  return l1 - l2 + l2 / l1 + l2 * (l2 - 2.0) / (2.0 * l1 * l1);
}

// Halley's iteration on f(w) = w e^w - z (cubic convergence; Corless et al. eq. 5.9).
std::optional<complex_d> halley(complex_d z, complex_d w) {
  for (int i = 0; i < 100; ++i) {
    const complex_d ew = std::exp(w);
    const complex_d f = w * ew - z;
    const complex_d wp1 = w + 1.0;
    if (std::abs(wp1) < 1e-300) return w;  // at the branch point itself
    const complex_d step = f / (ew * wp1 - (w + 2.0) * f / (2.0 * wp1));
    if (!std::isfinite(step.real()) || !std::isfinite(step.imag())) return std::nullopt;
    w -= step;
    if (std::abs(step) <= 4e-16 * (1.0 + std::abs(w))) return w;
  }
  return std::nullopt;
}

// Boundary curve between branches in the w-plane: xi = -eta cot eta.
double boundary_xi(double eta) { return -eta / std::tan(eta); }

// Branch of a point with eta = Im w > 0 (see lambert_w_branch_of). `slack` > 0
// widens each branch by that much across a boundary curve, so that a value on a
// cut (computed to rounding) is accepted by both adjacent branches.
bool upper_point_on_branch(double xi, double eta, int k, double slack) {
  const int m = static_cast<int>(std::floor(eta / kPi));
  if (m % 2 == 1) return k == (m + 1) / 2;  // eta in [(2j+1) pi, (2j+2) pi): branch j+1
  const int j = m / 2;                      // eta in [2j pi, (2j+1) pi): curve between W_j (right) and W_{j+1}
  const double c = boundary_xi(eta);
  if (k == j) return xi >= c - slack;
  if (k == j + 1) return xi <= c + slack;
  return false;
}

bool on_branch(complex_d w, int k, double slack) {
  const double xi = w.real(), eta = w.imag();
  if (std::abs(eta) <= slack) {
    // Real w: [-1, inf) is W_0, (-inf, -1] is W_{-1} (real on [-1/e, 0)).
    if (k == 0 && xi >= -1.0 - slack) return true;
    if (k == -1 && xi <= -1.0 + slack) return true;
    if (eta == 0.0) return false;
  }
  if (eta > 0.0) return upper_point_on_branch(xi, eta, k, slack);
  // Lower half plane: W_k(conj z) = conj W_{-k}(z) off the cuts.
  return upper_point_on_branch(xi, -eta, -k, slack);
}

}  // namespace

int lambert_w_branch_of(complex_d w) {
  const double xi = w.real(), eta = w.imag();
  if (eta == 0.0) return xi >= -1.0 ? 0 : -1;
  const double a = std::abs(eta);
  const int m = static_cast<int>(std::floor(a / kPi));
  int k_upper;
  if (m % 2 == 1) {
    k_upper = (m + 1) / 2;
  } else {
    const int j = m / 2;
    // Counter-clockwise closure: the upper boundary (eta in (0, pi)) belongs to W_0.
    k_upper = (eta > 0.0 ? xi >= boundary_xi(a) : xi > boundary_xi(a)) ? j : j + 1;
  }
  return eta > 0.0 ? k_upper : -k_upper;
}

std::optional<complex_d> lambert_w(complex_d z, int k) {
  if (!std::isfinite(z.real()) || !std::isfinite(z.imag())) return std::nullopt;
  if (z == complex_d(0.0)) {
    if (k == 0) return complex_d(0.0);
    return std::nullopt;  // W_k(0) = -infinity for k != 0
  }
  const complex_d q = std::sqrt(2.0 * (std::numbers::e * z + 1.0));  // principal: Re q >= 0
  const bool near_branch_point = std::abs(z + kInvE) < 0.3;
  const bool real_negative_small = z.imag() == 0.0 && z.real() < 0.0 && z.real() > -kInvE;

  // First guesses, best first; the result must lie on branch k (a guess can be
  // attracted to a neighbouring branch near the cuts, then the next one is tried).
  std::array<complex_d, 4> guesses{};
  int n = 0;
  if (k == 0) {
    if (near_branch_point) guesses[n++] = branch_point_series(q);
    if (std::abs(z) < 0.6) guesses[n++] = z / (1.0 + z);  // [1/1] Pade of z - z^2 + ...
    guesses[n++] = asymptotic_guess(z, 0);
    guesses[n++] = branch_point_series(q);
  } else if (k == -1 || k == 1) {
    // Near -1/e the branch k = -1 holds the q -> -q half of the series for
    // Im z >= 0 (including the real segment), and k = 1 holds it for Im z < 0.
    const bool series_here = near_branch_point && ((k == -1) == (z.imag() >= 0.0));
    if (series_here) guesses[n++] = branch_point_series(-q);
    if (k == -1 && real_negative_small) {
      const double l1 = std::log(-z.real()), l2 = std::log(-l1);
      guesses[n++] = l1 - l2 + l2 / l1;
    }
    guesses[n++] = asymptotic_guess(z, k);
    guesses[n++] = branch_point_series(-q);
  } else {
    guesses[n++] = asymptotic_guess(z, k);
  }
  for (int i = 0; i < n; ++i) {
    const auto w = halley(z, guesses[i]);
    if (w && on_branch(*w, k, 1e-9 * (1.0 + std::abs(*w)))) return w;
  }
  return std::nullopt;
}

std::array<complex_d, 2> eigenvalues_2x2(const matrix2c& m) {
  const complex_d half_trace = 0.5 * (m(0, 0) + m(1, 1));
  const complex_d det = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
  const complex_d disc = std::sqrt(half_trace * half_trace - det);
  // Avoid cancellation: the larger root directly, the smaller from the product.
  const complex_d big = (std::abs(half_trace + disc) >= std::abs(half_trace - disc)) ? half_trace + disc : half_trace - disc;
  const complex_d small = (std::abs(big) > 0.0) ? det / big : complex_d(0.0);
  return {big, small};
}

std::optional<matrix2c> matrix_function_2x2(const matrix2c& m, const scalar_function& f,
                                            const scalar_function& f_prime) {
  const auto mu = eigenvalues_2x2(m);
  const matrix2c id = matrix2c::Identity();
  const double scale = std::max({std::abs(mu[0]), std::abs(mu[1]), 1.0});
  if (std::abs(mu[0] - mu[1]) > 1e-7 * scale) {
    const auto f0 = f(mu[0]);
    const auto f1 = f(mu[1]);
    if (!f0 || !f1) return std::nullopt;
    return (*f0 * (m - mu[1] * id) - *f1 * (m - mu[0] * id)) / (mu[0] - mu[1]);
  }
  // Confluent (or defective) case: first-order Hermite interpolation at the mean
  // eigenvalue; the neglected term is O(|mu0 - mu1|^2 f'').
  const complex_d mean = 0.5 * (mu[0] + mu[1]);
  const auto fm = f(mean);
  const auto dfm = f_prime(mean);
  if (!fm || !dfm) return std::nullopt;
  return *fm * id + *dfm * (m - mean * id);
}

std::optional<matrix2c> matrix_lambert_w(const matrix2c& m, int k) { return matrix_lambert_w(m, {k, k}); }

std::optional<matrix2c> matrix_lambert_w(const matrix2c& m, std::array<int, 2> k_for_eigenvalue) {
  const auto mu = eigenvalues_2x2(m);
  const double scale = std::max({std::abs(mu[0]), std::abs(mu[1]), 1.0});
  if (std::abs(mu[0] - mu[1]) > 1e-7 * scale) {
    const auto w0 = lambert_w(mu[0], k_for_eigenvalue[0]);
    const auto w1 = lambert_w(mu[1], k_for_eigenvalue[1]);
    if (!w0 || !w1) return std::nullopt;
    const matrix2c id = matrix2c::Identity();
    return (*w0 * (m - mu[1] * id) - *w1 * (m - mu[0] * id)) / (mu[0] - mu[1]);
  }
  if (k_for_eigenvalue[0] != k_for_eigenvalue[1]) return std::nullopt;
  const int k = k_for_eigenvalue[0];
  // W'(z) = W / (z (1 + W)) (seed 2, section II); W_0'(0) = 1.
  return matrix_function_2x2(
      m, [k](complex_d z) { return lambert_w(z, k); },
      [k](complex_d z) -> std::optional<complex_d> {
        if (z == complex_d(0.0)) return k == 0 ? std::optional<complex_d>(1.0) : std::nullopt;
        const auto w = lambert_w(z, k);
        if (!w || std::abs(1.0 + *w) < 1e-300) return std::nullopt;
        return *w / (z * (1.0 + *w));
      });
}

matrix2c matrix_exp_2x2(const matrix2c& m) {
  const auto e = [](complex_d z) -> std::optional<complex_d> { return std::exp(z); };
  return *matrix_function_2x2(m, e, e);
}

}  // namespace relayrig::tuner
