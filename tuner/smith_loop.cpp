#include "tuner/smith_loop.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "control/pi_controller.hpp"
#include "control/smith_predictor.hpp"
#include "tuner/discrete_plant.hpp"

namespace relayrig::tuner {
namespace {

using poly = std::vector<double>;  // sum_i a[i] z^i

poly times(const poly& a, const poly& b) {
  poly c(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}
void add_shifted(poly& to, const poly& a, int shift, double sign = 1.0) {
  if (to.size() < a.size() + shift) to.resize(a.size() + shift, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) to[i + shift] += sign * a[i];
}
// (b_current z + b_previous) z^{-d - 1} / (z - a) as numerator z^{shift} (b_current z + b_previous) over
// z^{K} (z - a), K = shift + d + 1.
poly taps(const zoh_plant& m) { return {m.b_previous, m.b_current}; }

// The loop's characteristic polynomial. With C = (c0 z + c1)/(z - 1), the
// delay-free model M0 = b0/(z - a_m), the delayed model M_d and the plant P,
// the controller's u = C (r - y - (M0 - M_d) u) closes on y = P u:
//   1 + C (M0 - M_d + P) = 0,
// times (z - 1)(z - a_m)(z - a_p) z^K (K = max(d_m, d_p) + 1):
//   (z - 1)(z - a_m)(z - a_p) z^K + (c0 z + c1) [(z - a_p)(b0 z^K - N_m z^{K - d_m - 1}) + (z - a_m) N_p z^{K - d_p - 1}],
// N = b_current z + b_previous. Its roots are every mode of the loop: the
// controller's, the model's (run open loop) and the plant's.
poly characteristic(const control::tustin_pi& c, const control::smith_model& m, const zoh_plant& p) {
  const int k = std::max(m.delayed.delay_samples, p.delay_samples) + 1;
  const poly zm{-m.delayed.a, 1.0}, zp{-p.a, 1.0};
  poly out;
  add_shifted(out, times(times(poly{-1.0, 1.0}, zm), zp), k);
  poly bracket;
  add_shifted(bracket, times(zp, poly{m.delay_free.b_current}), k);
  add_shifted(bracket, times(zp, taps(m.delayed)), k - m.delayed.delay_samples - 1, -1.0);
  add_shifted(bracket, times(zm, taps(p)), k - p.delay_samples - 1);
  add_shifted(out, times(poly{c.c1, c.c0}, bracket), 0);
  return out;
}

smith_loop_prediction predict(const control::smith_model& model, const zoh_plant& plant, const pi_gains& gains,
                              double ts, double horizon_s) {
  smith_loop_prediction out;
  const control::tustin_pi c = control::tustin_pi::of(gains, ts);
  out.stable = schur_stable(characteristic(c, model, plant)) && std::abs(model.delayed.a) < 1.0;
  // The firmware's loop, sample by sample (firmware/controller.cpp): measure
  // y[n], the PI on r - (y + y_m0 - y_md), the output held over the sample by
  // the models and the plant.
  control::pi_controller pi;
  pi.configure(gains, ts);
  control::smith_predictor predictor;
  predictor.configure(model);
  control::zoh_first_order sampled(plant);
  const long n = std::max(1L, std::lround(horizon_s / ts));
  out.response.t_s.reserve(static_cast<std::size_t>(n + 1));
  out.response.y.reserve(static_cast<std::size_t>(n + 1));
  out.response.u.reserve(static_cast<std::size_t>(n + 1));
  for (long i = 0; i <= n; ++i) {
    const double y = sampled.output();
    const double u = pi.step(1.0 - predictor.corrected_output(y));
    predictor.hold(u);
    sampled.step(u);
    out.response.t_s.push_back(static_cast<double>(i) * ts);
    out.response.y.push_back(y);
    out.response.u.push_back(u);
    if (!(std::abs(y) < 1e12)) break;  // diverged
  }
  if (out.stable) out.step = measure_unit_step(out.response, out.response.t_s.back());
  return out;
}

}  // namespace

smith_loop_prediction predict_smith_loop(const first_order_plant& fitted_model, const first_order_plant& sampled_plant,
                                         const pi_gains& gains, double ts, double horizon_s) {
  return predict(control::discretize_smith_model(fitted_model, ts), discretize_zoh(sampled_plant, ts), gains, ts,
                 horizon_s);
}

smith_loop_prediction predict_smith_loop_on_model(const first_order_plant& fitted_model, const pi_gains& gains,
                                                  double ts, double horizon_s) {
  const control::smith_model model = control::discretize_smith_model(fitted_model, ts);
  return predict(model, model.delayed, gains, ts, horizon_s);
}

}  // namespace relayrig::tuner
