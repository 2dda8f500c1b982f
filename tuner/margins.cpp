#include "tuner/margins.hpp"

#include <cmath>
#include <numbers>
#include <vector>

namespace relayrig::tuner {
namespace {

// Bisection on a sign change of f between a and b (f(a) f(b) <= 0), in log omega.
template <class F>
double bisect_log(F f, double a, double b) {
  double fa = f(a);
  for (int i = 0; i < 80; ++i) {
    const double m = std::sqrt(a * b);
    const double fm = f(m);
    if ((fm <= 0.0) == (fa <= 0.0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
    if (b / a - 1.0 < 1e-14) break;
  }
  return std::sqrt(a * b);
}

// Phase of L unwrapped along the grid, so that crossings of -180 deg + k 360 deg
// are found as sign changes of (phase + pi) mod 2 pi measured near zero.
double wrap_to_pi(double x) {
  x = std::fmod(x + std::numbers::pi, 2.0 * std::numbers::pi);
  if (x < 0) x += 2.0 * std::numbers::pi;
  return x - std::numbers::pi;
}

}  // namespace

loop_margins compute_margins(const open_loop_response& loop, double omega_min, double omega_max,
                             int points_per_decade) {
  loop_margins out;
  const int n = std::max(2, static_cast<int>(std::ceil(std::log10(omega_max / omega_min) * points_per_decade)) + 1);
  std::vector<double> w(n);
  for (int i = 0; i < n; ++i) w[i] = omega_min * std::pow(omega_max / omega_min, double(i) / (n - 1));

  auto log_mag = [&](double om) { return std::log(std::abs(loop(om))); };
  // Distance of the phase from -pi, wrapped to (-pi, pi]: zero at a phase crossover.
  auto phase_from_minus_pi = [&](double om) { return wrap_to_pi(std::arg(loop(om)) + std::numbers::pi); };

  // One evaluation of L per grid point; the bisections evaluate again as needed.
  auto at = [&](double om, double& mag, double& ph) {
    const auto l = loop(om);
    mag = std::log(std::abs(l));
    ph = wrap_to_pi(std::arg(l) + std::numbers::pi);
  };
  double prev_mag = 0.0, prev_ph = 0.0;
  at(w[0], prev_mag, prev_ph);
  for (int i = 1; i < n; ++i) {
    double mag = 0.0, ph = 0.0;
    at(w[i], mag, ph);
    if ((prev_mag > 0.0) != (mag > 0.0)) {
      const double wc = bisect_log(log_mag, w[i - 1], w[i]);
      // Phase margin = 180 deg + arg L, wrapped to (-180, 180].
      const double pm = wrap_to_pi(std::arg(loop(wc)) + std::numbers::pi) * 180.0 / std::numbers::pi;
      if (!out.phase_margin_deg || pm < *out.phase_margin_deg) {
        out.phase_margin_deg = pm;
        out.crossover_rad_s = wc;
      }
    }
    // A sign change of the wrapped phase distance is a crossing only when small
    // (a jump by ~2 pi is the wrap itself).
    if ((prev_ph > 0.0) != (ph > 0.0) && std::abs(prev_ph - ph) < std::numbers::pi) {
      const double wp = bisect_log(phase_from_minus_pi, w[i - 1], w[i]);
      const double gm = -20.0 * std::log10(std::abs(loop(wp)));
      if (!out.gain_margin_db || gm < *out.gain_margin_db) {
        out.gain_margin_db = gm;
        out.phase_crossover_rad_s = wp;
      }
    }
    prev_mag = mag;
    prev_ph = ph;
  }
  return out;
}

std::optional<double> closed_loop_bandwidth(const open_loop_response& loop, double omega_min, double omega_max,
                                            int points_per_decade) {
  auto excess_db = [&](double om) {
    const auto l = loop(om);
    return std::abs(l / (1.0 + l)) - 1.0 / std::sqrt(2.0);
  };
  const int n = std::max(2, static_cast<int>(std::ceil(std::log10(omega_max / omega_min) * points_per_decade)) + 1);
  double prev_w = omega_min;
  double prev = excess_db(prev_w);
  if (prev < 0.0) return omega_min;
  for (int i = 1; i < n; ++i) {
    const double w = omega_min * std::pow(omega_max / omega_min, double(i) / (n - 1));
    const double e = excess_db(w);
    if (e < 0.0) return bisect_log(excess_db, prev_w, w);
    prev_w = w;
    prev = e;
  }
  return std::nullopt;
}

}  // namespace relayrig::tuner
