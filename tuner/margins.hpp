#pragma once
// Stability margins of an open loop L(j omega) given as a function, found on a
// logarithmic grid and refined by bisection. Works for loops with dead time
// (several crossings): the smallest margins are reported, as in the CLI
// contract ("the smallest margin if there are several crossings").
#include <complex>
#include <functional>
#include <optional>

namespace relayrig::tuner {

using open_loop_response = std::function<std::complex<double>(double omega_rad_s)>;

struct loop_margins {
  // Phase margin [deg] at the gain crossover |L| = 1 with the smallest margin;
  // empty when |L| never crosses 1 in the searched band.
  std::optional<double> phase_margin_deg;
  std::optional<double> crossover_rad_s;    // [rad/s] crossover of that margin
  // Gain margin [dB] = -20 lg |L| at the phase crossover (phase = -180 deg mod 360)
  // with the smallest margin; empty when the phase never crosses -180 deg.
  std::optional<double> gain_margin_db;
  std::optional<double> phase_crossover_rad_s;  // [rad/s]
};

// Searches omega in [omega_min, omega_max] with `points_per_decade` grid points.
loop_margins compute_margins(const open_loop_response& loop, double omega_min_rad_s,
                             double omega_max_rad_s, int points_per_decade = 200);

}  // namespace relayrig::tuner

namespace relayrig::tuner {
// -3 dB bandwidth [rad/s] of the unity-feedback loop T = L/(1 + L): the first
// frequency in [omega_min, omega_max] where |T(j omega)| < 1/sqrt(2); empty if none.
std::optional<double> closed_loop_bandwidth(const open_loop_response& loop, double omega_min_rad_s,
                                            double omega_max_rad_s, int points_per_decade = 200);
}  // namespace relayrig::tuner
