#pragma once
// Closed-loop evaluation of a PI controller C(s) = K_p + K_i/s on a first-order
// plant with dead time P(s) = k/(s + p) e^{-hs} in unity feedback (seed 2 eqs. 4-6):
//  - continuous, dead time exact;
//  - sampled-data at T_s: ZOH plant with its dead time (fractional part by the
//    modified z-transform), PI discretised by Tustin, u[n] = C(e[n]) held over [nT_s, (n+1)T_s);
//  - Smith predictor with a perfect model (seed 2 section III), continuous or sampled.
// The step metrics follow the definitions that reproduce seed 2 Table IV
// (docs/method-design.md): overshoot (max y - 1) 100, rise time 10-90 %,
// settling time to the 2 % band measured from t = 0 (dead time included), IAE and
// ISE of 1 - y over [0, T] for a unit reference step without disturbance.
#include <complex>
#include <optional>
#include <vector>

#include "tuner/margins.hpp"
#include "tuner/plant.hpp"

namespace relayrig::tuner {

struct evaluation_options {
  std::optional<double> sample_time_s;   // [s] sampled-data loop when set
  bool smith_predictor = false;          // Smith predictor with a perfect model
  double horizon_s = 30.0;               // [s] T of IAE/ISE and of the step response
  bool curves = false;                   // fill the arrays below for plotting
  bool step_response = true;             // false (and no curves): stability, margins and bandwidth only
  double disturbance_amplitude = 10.0;   // step at the plant input (before the delay), seed 2 Figs. 5-6
  std::optional<double> disturbance_time_s;  // [s] default: horizon_s (seed 2: t = 30 s)
  int max_curve_points = 2000;           // time series are decimated to about this many samples
};

struct time_response {
  std::vector<double> t_s;
  std::vector<double> y;  // plant output
  std::vector<double> u;  // controller output
};

struct frequency_point {
  double omega_rad_s = 0.0;
  std::complex<double> open_loop;  // L(j omega), or L(e^{j omega T_s}) when sampled
  double closed_loop_db = 0.0;     // 20 lg |T|
};

struct loop_evaluation {
  bool stable = false;
  // Continuous: rightmost closed-loop roots (Im >= 0, Re descending). Sampled:
  // stability from the Schur-Cohn test of the discrete characteristic polynomial.
  std::vector<std::complex<double>> rightmost_roots;
  loop_margins margins;                     // empty with a Smith predictor
  std::optional<double> bandwidth_rad_s;    // first omega with |T| < -3 dB; empty if unstable
  std::optional<double> overshoot_pct;      // max(0, max y - 1) 100
  std::optional<double> rise_time_s;        // 10 % to 90 % of the final value 1, interpolated
  std::optional<double> settling_time_s;    // last exit from |y - 1| <= 0.02, from t = 0
  std::optional<double> iae;                // int_0^T |1 - y| dt
  std::optional<double> ise;                // int_0^T (1 - y)^2 dt
  double integration_step_s = 0.0;          // [s] step of the time grid used for the metrics
  bool stopped_at_rest = false;             // the response reached rest (|1 - y| < 1e-13) before T
  time_response step;                       // with curves: unit reference step
  time_response disturbance;                // with curves: step reference, the disturbance at t_d, to t_d + T
  std::vector<frequency_point> frequency;   // with curves: Nyquist / Bode data
};

// Figures of a unit step response (the definitions above): overshoot from the
// largest sample refined by a parabola, rise time 10-90 % and settling time (last
// exit from the 2 % band, from t = 0) interpolated between samples, IAE and ISE
// of 1 - y over [0, horizon_s] with the error linear between samples. With
// at_rest, a response that ends inside the band is taken as settled there.
struct step_figures {
  std::optional<double> overshoot_pct, rise_time_s, settling_time_s;
  double iae = 0.0, ise = 0.0;
};
step_figures measure_unit_step(const time_response& response, double horizon_s, bool at_rest = false);

// Requires finite gains, horizon_s > 0, sample_time_s > 0 when set (caller validates).
loop_evaluation evaluate_pi_loop(const first_order_plant& plant, double kp, double ki,
                                 const evaluation_options& options = {});

// Open-loop response L = C P at omega (continuous) or at z = e^{j omega T_s}
// (sampled: exact ZOH discretisation of the plant with its dead time, Tustin PI).
std::complex<double> pi_open_loop(const first_order_plant& plant, double kp, double ki, double omega_rad_s,
                                  std::optional<double> sample_time_s = std::nullopt);

// True if every root of sum_i a[i] z^i lies strictly inside the unit circle
// (Schur-Cohn-Jury recursion, O(n^2), no root finding).
bool schur_stable(std::vector<double> coefficients);

}  // namespace relayrig::tuner
