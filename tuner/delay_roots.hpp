#pragma once
// Roots of the characteristic quasi-polynomial of a PI loop around a first-order
// plant with dead time, written for P(s) = k/(s + p) e^{-hs}:
//   f(s) = s^2 + p s + k (K_p s + K_i) e^{-h s}
// which is seed 2 eq. 7 divided by T_m (k = K_m/T_m, p = 1/T_m). Found
// independently of any Lambert W branch: Chebyshev collocation of the
// infinitesimal generator of the delay equation dx/dt = A x(t) + A_d x(t - h)
// (seed 2 eq. 9; Breda, Maset and Vermiglio 2005) with Eigen, each eigenvalue
// then refined by Newton's method on f itself.
#include <complex>
#include <vector>

#include "tuner/plant.hpp"

namespace relayrig::tuner {

struct pi_characteristic_equation {
  double k = 1.0;            // plant numerator gain [1/s per unit]
  double p = 1.0;            // [1/s] plant pole at -p
  double dead_time_s = 0.0;  // h >= 0
  double kp = 0.0;           // proportional gain
  double ki = 0.0;           // [1/s] integral gain

  static pi_characteristic_equation of(const first_order_plant& plant, double kp, double ki) {
    return {plant.k, plant.p, plant.dead_time_s, kp, ki};
  }
  std::complex<double> value(std::complex<double> s) const;
  std::complex<double> derivative(std::complex<double> s) const;
  // Size of the largest term of f at s: the scale a residual |f(s)| is judged against.
  double term_scale(std::complex<double> s) const;
};

// The `count` rightmost roots with Im s >= 0 (each complex pair listed once),
// sorted by real part descending. With h = 0 the two roots of the quadratic.
// `collocation_order` N gives a generator of size 2 (N + 1); the rightmost roots
// converge spectrally in N (Breda et al.), Newton polishing does the rest.
std::vector<std::complex<double>> rightmost_roots(const pi_characteristic_equation& eq, int count = 4,
                                                  int collocation_order = 24);

// Number of roots with Re s > sigma, counted by the argument principle on a
// rectangle that provably contains them all (|s| bounded on Re s >= sigma
// because the delay term is bounded there): an independent check of the
// collocation. Returns -1 if a root lies (numerically) on the contour.
int count_roots_right_of(const pi_characteristic_equation& eq, double sigma);

}  // namespace relayrig::tuner
