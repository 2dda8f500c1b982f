#pragma once
// PI design from one point of the plant's Nyquist curve (seed 1 section 3.2).
// The PI C(s) = K_p (1 + 1/(T_i s)) adds phase -pi/2 + arctan(T_i omega) and gain
// K_p sqrt(1 + (T_i omega)^2)/(T_i omega) at omega (seed 1 eq. 14); it moves the
// plant point (A, phi) onto the unit circle at -pi + phi_m (eq. 15):
//   T_i = tan(phi_m - phi - pi/2) / omega,
//   K_p = T_i omega / (A sqrt(1 + (T_i omega)^2)),   K_i = K_p / T_i.
// Seed 1 eqs. 16-17 are these formulas with the describing-function point of
// eq. 13 substituted. Since arctan(T_i omega) lies in (0, pi/2) for T_i > 0, a
// design exists only for phi in (-pi + phi_m, -pi/2 + phi_m).
#include <optional>

#include "tuner/plant.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::tuner {

struct pi_design {
  bool reachable = false;
  pi_gains gains;                 // valid when reachable
  double phase_min_rad = 0.0;     // reachable plant phases: (phase_min, phase_max)
  double phase_max_rad = 0.0;
};

// Requires 0 < phase_margin_rad < pi/2 and a point with omega > 0, magnitude > 0.
// The point's phase is taken modulo 2 pi into the reachable window if it fits.
pi_design design_pi_from_point(const nyquist_point& point, double phase_margin_rad);

// seed 1 eq. 6 on a first-order model k/(s + p): the delay-free closed loop is
// second order with omega_n^2 = K_i k and 2 zeta omega_n = p + K_p k.
struct second_order_prediction {
  double zeta = 0.0;
  double omega_n_rad_s = 0.0;  // [rad/s]
  // seed 1 eq. 26, the paper's own estimates (as printed: t_r = 3 zeta/omega_n,
  // t_s = 4/(zeta omega_n)); rough, and not used by any check.
  double paper_rise_time_s = 0.0;
  double paper_settling_time_s = 0.0;
};
second_order_prediction predict_second_order(const pi_gains& gains, double k, double p);

// The sampled-data loop seen as continuous: C(s) k/(s+p) e^{-s(H + T_s/2)}, the
// ZOH's half-sample delay added to the plant's dead time H: the figure `tuner
// relay-sim` prints as "achieved" by its CLI contract (docs/tuner.md), and seed
// 1's own reading of its tables. sample_time_s = 0 gives the continuous loop.
// A campaign's "achieved" is the exact sampled loop instead (tuner/true_loop.hpp);
// the two differ by O((omega T_s)^2), below 0.2 deg at 16 samples per period.
std::complex<double> pi_loop_response(const pi_gains& gains, const first_order_plant& plant, double sample_time_s,
                                      double omega_rad_s);

// Phase margin [deg] of that loop (the smallest if several crossings) searched
// over [omega_ref/1e4, omega_ref*1e3]; empty if |L| never crosses 1.
std::optional<double> equivalent_phase_margin_deg(const pi_gains& gains, const first_order_plant& plant,
                                                double sample_time_s, double omega_ref_rad_s);
// -3 dB bandwidth [rad/s] of the same loop closed with unity feedback.
std::optional<double> equivalent_bandwidth_rad_s(const pi_gains& gains, const first_order_plant& plant,
                                               double sample_time_s, double omega_ref_rad_s);

}  // namespace relayrig::tuner
