#include "tuner/nyquist_design.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "tuner/margins.hpp"

namespace relayrig::tuner {
namespace {
constexpr double pi = std::numbers::pi;
}

pi_design design_pi_from_point(const nyquist_point& point, double pm) {
  if (!(pm > 0.0 && pm < pi / 2)) throw std::invalid_argument("phase_margin_rad: expected in (0, pi/2)");
  if (!(point.omega_rad_s > 0.0) || !std::isfinite(point.omega_rad_s))
    throw std::invalid_argument("omega_rad_s: expected > 0");
  if (!(point.magnitude > 0.0) || !std::isfinite(point.magnitude))
    throw std::invalid_argument("magnitude: expected > 0");
  pi_design out;
  out.phase_min_rad = -pi + pm;
  out.phase_max_rad = -pi / 2 + pm;
  // The window is pi/2 wide, so at most one representative of the phase fits.
  double phase = point.phase_rad;
  phase -= 2.0 * pi * std::floor((phase - out.phase_min_rad) / (2.0 * pi));
  if (!(phase > out.phase_min_rad && phase < out.phase_max_rad)) return out;
  const double w = point.omega_rad_s;
  const double ti_w = std::tan(pm - phase - pi / 2);  // seed 1 eq. 16 (general point), > 0 in the window
  out.reachable = true;
  const double kp = ti_w / (point.magnitude * std::sqrt(1.0 + ti_w * ti_w));  // seed 1 eq. 17 (general point)
  out.gains = pi_gains::from_kp_ti(kp, ti_w / w);
  return out;
}

second_order_prediction predict_second_order(const pi_gains& g, double k, double p) {
  second_order_prediction out;
  out.omega_n_rad_s = std::sqrt(g.ki * k);                      // seed 1 eq. 6
  out.zeta = (p + g.kp * k) / (2.0 * out.omega_n_rad_s);        // seed 1 eq. 6
  out.paper_rise_time_s = 3.0 * out.zeta / out.omega_n_rad_s;   // seed 1 eq. 26 as printed
  out.paper_settling_time_s = 4.0 / (out.zeta * out.omega_n_rad_s);  // seed 1 eq. 26
  return out;
}

std::complex<double> pi_loop_response(const pi_gains& g, const first_order_plant& plant, double ts, double omega) {
  const std::complex<double> s{0.0, omega};
  const std::complex<double> pi_controller = g.kp * (1.0 + 1.0 / (g.ti_s * s));
  return pi_controller * plant.k / (s + plant.p) * std::exp(-s * (plant.dead_time_s + 0.5 * ts));
}

std::optional<double> equivalent_phase_margin_deg(const pi_gains& g, const first_order_plant& plant, double ts,
                                                double omega_ref) {
  const auto m = compute_margins([&](double w) { return pi_loop_response(g, plant, ts, w); }, omega_ref * 1e-4,
                                 omega_ref * 1e3);
  return m.phase_margin_deg;
}

std::optional<double> equivalent_bandwidth_rad_s(const pi_gains& g, const first_order_plant& plant, double ts,
                                               double omega_ref) {
  return closed_loop_bandwidth([&](double w) { return pi_loop_response(g, plant, ts, w); }, omega_ref * 1e-4,
                               omega_ref * 1e3);
}

}  // namespace relayrig::tuner
