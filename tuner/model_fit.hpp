#pragma once
// Least-squares fit of a first-order model with dead time, k e^{-L s}/(s + p),
// p >= 0 (speed loops are near-integrators), to several identified Nyquist
// points (beyond seed 1, which uses each point on its own).
#include <vector>

#include "tuner/plant.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::tuner {

struct model_fit_result {
  first_order_plant model;     // k, p, dead_time_s = L
  // Relative residuals |M(j w_i) - G_i| / |G_i|: root mean square and maximum.
  double rms_rel_error = 0.0;
  double max_rel_error = 0.0;
  int points = 0;
  bool pole_at_bound = false;  // p was held at 0 (the data asked for an unstable pole)
};

// Requires at least 2 points with distinct frequencies (3 unknowns, 2 real
// equations per point); throws std::invalid_argument otherwise. The dead time is
// searched in [0, max_dead_time_s] (default: pi / lowest omega, beyond which the
// phase of the points is ambiguous), then all three parameters are refined by
// Levenberg-Marquardt on the relative complex residuals.
model_fit_result fit_first_order_model(const std::vector<nyquist_point>& points, double max_dead_time_s = -1.0);

// A current loop's plant 1/(L s + R) = (1/L)/(s + R/L): k = 1/L, p = R/L.
struct current_loop_parameters {
  double inductance_h = 0.0;  // [H]
  double resistance_ohm = 0.0;  // [Ohm]
};
current_loop_parameters current_loop_from_model(const first_order_plant& model);

}  // namespace relayrig::tuner
