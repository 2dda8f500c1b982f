#include "tuner/stability_region.hpp"

#include <cmath>
#include <numbers>

namespace relayrig::tuner {
namespace {

constexpr double kPi = std::numbers::pi;

template <class F>
double bisect(F f, double a, double b) {
  double fa = f(a);
  for (int i = 0; i < 200 && b - a > 1e-15 * (1.0 + std::abs(a)); ++i) {
    const double m = 0.5 * (a + b);
    const double fm = f(m);
    if ((fm > 0.0) == (fa > 0.0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

// The crossing curves in z = omega h (Silva et al. 2001, eqs. for k_p(z), k_i(z)).
double kp_of(const first_order_plant& pl, double z) {
  const double w = z / pl.dead_time_s;
  return (w * std::sin(z) - pl.p * std::cos(z)) / pl.k;
}
double ki_of(const first_order_plant& pl, double z) {
  const double w = z / pl.dead_time_s;
  return w * (w * std::cos(z) + pl.p * std::sin(z)) / pl.k;
}

// First positive root of k_i(z) = 0: (z/h) cos z + p sin z = 0, in (pi/2, pi) for
// p > 0 and z = pi/2 for the integrator.
double first_ki_zero(const first_order_plant& pl) {
  if (pl.p == 0.0) return kPi / 2.0;
  return bisect([&](double z) { return (z / pl.dead_time_s) * std::cos(z) + pl.p * std::sin(z); },
                kPi / 2.0, kPi);
}

}  // namespace

std::optional<double> ki_upper_bound(const first_order_plant& pl, double kp) {
  if (!(pl.k > 0.0) || pl.p < 0.0 || !(pl.dead_time_s > 0.0)) return std::nullopt;
  const double kp_min = -pl.p / pl.k;
  const double kp_max = kp_of(pl, first_ki_zero(pl));
  if (!(kp > kp_min) || !(kp < kp_max)) return std::nullopt;
  // Crossings: roots of g(z) = k_p(z) - kp on (0, 6 pi], bracketed on a grid fine
  // enough that no two roots share a cell (g oscillates with period 2 pi).
  auto g = [&](double z) { return kp_of(pl, z) - kp; };
  const int cells = 1200;
  const double z_max = 6.0 * kPi;
  std::optional<double> best;
  double z0 = 1e-12, g0 = g(z0);
  for (int i = 1; i <= cells; ++i) {
    const double z1 = z_max * i / cells, g1 = g(z1);
    if ((g0 > 0.0) != (g1 > 0.0)) {
      const double ki = ki_of(pl, bisect(g, z0, z1));
      if (ki > 0.0 && (!best || ki < *best)) best = ki;
    }
    z0 = z1;
    g0 = g1;
  }
  return best;
}

bool stabilises(const first_order_plant& pl, double kp, double ki) {
  const auto ki_max = ki_upper_bound(pl, kp);
  return ki_max && ki > 0.0 && ki < *ki_max;
}

std::optional<pi_stabilising_region> pi_stabilising_set(const first_order_plant& pl, int points) {
  if (!(pl.k > 0.0) || pl.p < 0.0 || !(pl.dead_time_s > 0.0)) return std::nullopt;
  pi_stabilising_region r;
  r.kp_min = -pl.p / pl.k;
  r.kp_max = kp_of(pl, first_ki_zero(pl));
  points = std::max(points, 3);
  r.boundary.reserve(points);
  r.boundary.emplace_back(r.kp_min, 0.0);
  for (int i = 1; i < points - 1; ++i) {
    const double kp = r.kp_min + (r.kp_max - r.kp_min) * i / (points - 1);
    const auto ki = ki_upper_bound(pl, kp);
    r.boundary.emplace_back(kp, ki ? *ki : 0.0);
  }
  r.boundary.emplace_back(r.kp_max, 0.0);
  return r;
}

}  // namespace relayrig::tuner
