#include "tuner/closed_loop.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <unsupported/Eigen/MatrixFunctions>

#include "control/pi_controller.hpp"
#include "tuner/delay_roots.hpp"
#include "tuner/discrete_plant.hpp"

namespace relayrig::tuner {
namespace {

using complex_d = std::complex<double>;

using control::decay_integral;  // phi(tau) = int_0^tau e^{-p s} ds: the step response of 1/(s + p)

// The sampled loop's two elements come from control/: the plant's exact ZOH
// discretisation with its dead time (modified z-transform) and the Tustin PI
// C(z) = (c0 z + c1)/(z - 1) that the firmware runs.
control::tustin_pi tustin(double kp, double ki, double ts) {
  return control::tustin_pi::of(pi_gains::from_kp_ki(kp, ki), ts);
}
// Delay-free ZOH model k phi(T) / (z - a) (the Smith predictor's inner model).
complex_d zoh_response_delay_free(const first_order_plant& pl, double ts, double omega) {
  first_order_plant free = pl;
  free.dead_time_s = 0.0;
  return zoh_response(discretize_zoh(free, ts), omega);
}
complex_d tustin_response(double kp, double ki, double ts, double omega) {
  return tustin(kp, ki, ts).response(std::polar(1.0, omega * ts));
}

// ---- time responses -------------------------------------------------------

struct simulation_setup {
  double dt = 0.0;          // [s] output grid
  double t_end = 0.0;       // [s]
  double disturbance = 0.0; // amplitude at the plant input
  double t_disturbance = 0.0;
  bool stop_at_rest = true; // end early once the loop is at rest (error and control settled)
  double expected_s = 0.0;  // [s] time the response is expected to need (0: the whole t_end); sizes the buffers only
};

// Detects rest: |1 - y| < 1e-13 and a constant control for longer than the
// delay plus a few steps, after which a linear loop stays at rest; the rest of
// the horizon then adds < 1e-13 T to IAE.
struct rest_detector {
  double needed_s;
  double quiet_s = 0.0;
  double u_prev = 0.0;
  bool update(double y, double u, double dt) {
    const bool quiet = std::abs(1.0 - y) < 1e-13 && std::abs(u - u_prev) <= 1e-13 * (1.0 + std::abs(u));
    u_prev = u;
    quiet_s = quiet ? quiet_s + dt : 0.0;
    return quiet_s > needed_s;
  }
};

void push(time_response& r, double t, double y, double u) {
  r.t_s.push_back(t);
  r.y.push_back(y);
  r.u.push_back(u);
}

// Responses usually reach rest long before a long horizon: the buffers are
// sized for the time the response is expected to need (plus a quarter), capped,
// and grow beyond it only if the estimate was short. Reserving the whole cap
// every time costs more in page faults than the simulation itself.
constexpr long kReserveLimit = 1L << 15;
long reserved_points(const simulation_setup& s, double dt, long n) {
  long m = std::min(n, kReserveLimit);
  if (s.expected_s > 0.0 && dt > 0.0) m = std::min(m, 16L + static_cast<long>(std::ceil(1.25 * s.expected_s / dt)));
  return m;
}
void reserve(time_response& r, long m) {
  r.t_s.reserve(static_cast<std::size_t>(m));
  r.y.reserve(static_cast<std::size_t>(m));
  r.u.reserve(static_cast<std::size_t>(m));
}

// Appends one sample; true when the simulation should end (diverged, or at rest
// when `rest` is given, which then sets at_rest).
bool record(time_response& r, double t, double y, double u, rest_detector* rest, double dt, bool& at_rest) {
  push(r, t, y, u);
  if (!(std::abs(y) < 1e12)) return true;
  if (rest && rest->update(y, u, dt)) {
    at_rest = true;
    return true;
  }
  return false;
}

// Continuous PI loop. h > 0: on the grid dt = h/N the delayed plant input
// v(t) = u(t - h) + d(t - h) is known over each step from the history and is
// taken as linear between grid points (first-order hold; u is smooth except at
// grid-aligned jumps, handled by left/right limits); the plant and the
// integrator are then integrated exactly by one 5 x 5 matrix exponential.
// h = 0: the closed loop is LTI and its ZOH discretisation is exact.
time_response simulate_continuous(const first_order_plant& pl, double kp, double ki, const simulation_setup& s,
                                  bool& at_rest) {
  time_response r;
  const double dt = s.dt;
  const long n_steps = std::max(1L, std::lround(s.t_end / dt));
  const long n_dist = std::lround(s.t_disturbance / dt);
  reserve(r, reserved_points(s, dt, n_steps + 1));
  rest_detector rest{pl.dead_time_s + 3.0 * dt};
  double y = 0.0, z = 0.0;
  push(r, 0.0, 0.0, kp);  // u(0+) = K_p e(0+) = K_p
  at_rest = false;
  if (pl.dead_time_s == 0.0) {
    // x = [y, z, r, d]: y' = -p y + k (K_p (r - y) + K_i z + d), z' = r - y.
    Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
    m(0, 0) = -pl.p - pl.k * kp;
    m(0, 1) = pl.k * ki;
    m(0, 2) = pl.k * kp;
    m(0, 3) = pl.k;
    m(1, 0) = -1.0;
    m(1, 2) = 1.0;
    const Eigen::Matrix4d phi_m = (m * dt).exp();
    for (long n = 0; n < n_steps; ++n) {
      const double d = (n >= n_dist) ? s.disturbance : 0.0;
      const Eigen::Vector4d x(y, z, 1.0, d);
      const Eigen::Vector4d xn = phi_m * x;
      y = xn(0);
      z = xn(1);
      const double u = kp * (1.0 - y) + ki * z;
      if (record(r, (n + 1) * dt, y, u, s.stop_at_rest ? &rest : nullptr, dt, at_rest)) break;
    }
    return r;
  }
  const long n_delay = std::lround(pl.dead_time_s / dt);
  // xi = [y, z, v, v', r]: y' = -p y + k v, z' = r - y, v'' = 0.
  Eigen::Matrix<double, 5, 5> m = Eigen::Matrix<double, 5, 5>::Zero();
  m(0, 0) = -pl.p;
  m(0, 2) = pl.k;
  m(1, 0) = -1.0;
  m(1, 4) = 1.0;
  m(2, 3) = 1.0;
  const Eigen::Matrix<double, 5, 5> phi_m = (m * dt).exp();
  // Right limit of u + d at grid index j, and left limit (u(0-) = 0; d jumps at n_dist).
  auto input_right = [&](long j) {
    if (j < 0) return 0.0;
    return r.u[j] + (j >= n_dist ? s.disturbance : 0.0);
  };
  auto input_left = [&](long j) {
    if (j <= 0) return 0.0;
    return r.u[j] + (j > n_dist ? s.disturbance : 0.0);
  };
  for (long n = 0; n < n_steps; ++n) {
    const double v0 = input_right(n - n_delay);
    const double v1 = input_left(n + 1 - n_delay);
    Eigen::Matrix<double, 5, 1> x;
    x << y, z, v0, (v1 - v0) / dt, 1.0;
    const Eigen::Matrix<double, 5, 1> xn = phi_m * x;
    y = xn(0);
    z = xn(1);
    const double u = kp * (1.0 - y) + ki * z;
    if (record(r, (n + 1) * dt, y, u, s.stop_at_rest ? &rest : nullptr, dt, at_rest)) break;
  }
  return r;
}

// Continuous Smith predictor, perfect model: the controller sees
// e = r - y_m0 - delta, with y_m0 the delay-free model and delta = y - y_m the
// disturbance's effect (delta' = -p delta + k d(t - h), closed form); the plant
// output is y(t) = y_m0(t - h) + delta(t). y_m0 and the integrator are integrated
// exactly (delta linear between grid points), the delay is a whole number of steps.
time_response simulate_continuous_smith(const first_order_plant& pl, double kp, double ki, const simulation_setup& s,
                                        bool& at_rest) {
  time_response r;
  const double dt = s.dt;
  const long n_steps = std::max(1L, std::lround(s.t_end / dt));
  const long n_delay = std::lround(pl.dead_time_s / dt);
  const double t_delta = s.t_disturbance + pl.dead_time_s;
  auto delta = [&](double t) { return t <= t_delta ? 0.0 : s.disturbance * pl.k * decay_integral(pl.p, t - t_delta); };
  // xi = [y_m0, z, delta, delta', r]
  Eigen::Matrix<double, 5, 5> m = Eigen::Matrix<double, 5, 5>::Zero();
  m(0, 0) = -pl.p - pl.k * kp;
  m(0, 1) = pl.k * ki;
  m(0, 2) = -pl.k * kp;
  m(0, 4) = pl.k * kp;
  m(1, 0) = -1.0;
  m(1, 2) = -1.0;
  m(1, 4) = 1.0;
  m(2, 3) = 1.0;
  const Eigen::Matrix<double, 5, 5> phi_m = (m * dt).exp();
  std::vector<double> ym0(1, 0.0);
  const long points = reserved_points(s, dt, n_steps + 1);
  ym0.reserve(static_cast<std::size_t>(points));
  reserve(r, points);
  rest_detector rest{pl.dead_time_s + 3.0 * dt};
  double y_m0 = 0.0, z = 0.0;
  push(r, 0.0, 0.0, kp);
  at_rest = false;
  for (long n = 0; n < n_steps; ++n) {
    const double t0 = n * dt, t1 = (n + 1) * dt;
    const double d0 = delta(t0), d1 = delta(t1);
    Eigen::Matrix<double, 5, 1> x;
    x << y_m0, z, d0, (d1 - d0) / dt, 1.0;
    const Eigen::Matrix<double, 5, 1> xn = phi_m * x;
    y_m0 = xn(0);
    z = xn(1);
    ym0.push_back(y_m0);
    const long j = n + 1 - n_delay;
    const double y = (j >= 0 ? ym0[j] : 0.0) + d1;
    const double u = kp * (1.0 - y_m0 - d1) + ki * z;
    if (record(r, t1, y, u, s.stop_at_rest ? &rest : nullptr, dt, at_rest)) break;
  }
  return r;
}

// Sampled-data loop: the controller samples y at nT, computes the Tustin PI,
// holds u over a period; the plant (with its dead time, fractional part
// included) is advanced exactly on `substeps` points per period so that the
// metrics see the output between samples. With the Smith predictor the
// controller sees r - y + y_m - y_m0 with exact discrete copies of the model.
time_response simulate_sampled(const first_order_plant& pl, double kp, double ki, double ts, int substeps, bool smith,
                               const simulation_setup& s, bool& at_rest) {
  time_response r;
  const zoh_plant zp = discretize_zoh(pl, ts);
  const double f = zp.delay_fraction;
  const int d = zp.delay_samples;
  control::pi_controller pi;  // the firmware's Tustin PI, without output limits
  pi.configure(pi_gains::from_kp_ki(kp, ki), ts);
  const long n_samples = std::max(1L, std::lround(s.t_end / ts));
  const long n_dist = std::lround(s.t_disturbance / ts);
  const double dts = ts / substeps;
  // The switch from w[n-d-1] to w[n-d] happens f T into the period, inside substep m_switch.
  const double t_switch = f * ts;
  const int m_switch = std::min(substeps - 1, static_cast<int>(std::floor(f * substeps)));
  const double tau1 = t_switch - m_switch * dts, tau2 = dts - tau1;
  const double a_sub = std::exp(-pl.p * dts), b_sub = pl.k * decay_integral(pl.p, dts);
  const double a1 = std::exp(-pl.p * tau1), b1 = pl.k * decay_integral(pl.p, tau1);
  const double a2 = std::exp(-pl.p * tau2), b2 = pl.k * decay_integral(pl.p, tau2);
  const double a_ts = zp.a, b_ts = pl.k * decay_integral(pl.p, ts);

  std::vector<double> w, u_only;  // plant inputs u + d, and u, per sample
  const long samples_reserved = reserved_points(s, ts, n_samples + 1);
  w.reserve(static_cast<std::size_t>(samples_reserved));
  u_only.reserve(static_cast<std::size_t>(samples_reserved));
  auto held = [](const std::vector<double>& seq, long j) { return j >= 0 ? seq[j] : 0.0; };
  // Advances one first-order lag over a period with inputs va (first f T) then vb.
  auto advance_period = [&](double y0, double va, double vb, std::vector<double>* out) {
    double y = y0;
    for (int m = 0; m < substeps; ++m) {
      if (f > 0.0 && m == m_switch) {
        y = a1 * y + b1 * va;
        y = a2 * y + b2 * vb;
      } else {
        y = a_sub * y + b_sub * ((f > 0.0 && m < m_switch) ? va : vb);
      }
      if (out) out->push_back(y);
    }
    return y;
  };
  rest_detector rest{pl.dead_time_s + 3.0 * ts};
  double y = 0.0, ym = 0.0, ym0 = 0.0;
  std::vector<double> ys;
  ys.reserve(substeps);
  reserve(r, reserved_points(s, dts, n_samples * substeps + 1));
  at_rest = false;
  for (long n = 0; n < n_samples; ++n) {
    const double e = 1.0 - y + (smith ? ym - ym0 : 0.0);
    const double u = pi.step(e);
    u_only.push_back(u);
    w.push_back(u + (n >= n_dist ? s.disturbance : 0.0));
    if (n == 0) push(r, 0.0, 0.0, u);
    ys.clear();
    y = advance_period(y, held(w, n - d - 1), held(w, n - d), &ys);
    if (smith) {
      ym = advance_period(ym, held(u_only, n - d - 1), held(u_only, n - d), nullptr);
      ym0 = a_ts * ym0 + b_ts * u;
    }
    for (int m = 0; m + 1 < substeps; ++m) push(r, n * ts + (m + 1) * dts, ys[m], u);
    if (record(r, (n + 1) * ts, y, u, s.stop_at_rest ? &rest : nullptr, ts, at_rest)) break;
  }
  return r;
}

// ---- metrics ----------------------------------------------------------------

double crossing_time(const time_response& r, std::size_t i, double level) {
  const double y0 = r.y[i - 1], y1 = r.y[i];
  const double frac = (y1 == y0) ? 1.0 : (level - y0) / (y1 - y0);
  return r.t_s[i - 1] + frac * (r.t_s[i] - r.t_s[i - 1]);
}

}  // namespace

step_figures measure_unit_step(const time_response& r, double horizon_s, bool at_rest) {
  step_figures m;
  const std::size_t n = r.y.size();
  // Overshoot: the largest sample, refined by the parabola through its neighbours.
  std::size_t i_max = 0;
  for (std::size_t i = 1; i < n; ++i)
    if (r.y[i] > r.y[i_max]) i_max = i;
  double y_peak = r.y[i_max];
  if (i_max > 0 && i_max + 1 < n) {
    const double a = 0.5 * (r.y[i_max - 1] - 2.0 * r.y[i_max] + r.y[i_max + 1]);
    const double b = 0.5 * (r.y[i_max + 1] - r.y[i_max - 1]);
    if (a < 0.0) y_peak -= b * b / (4.0 * a);
  }
  m.overshoot_pct = std::max(0.0, (y_peak - 1.0) * 100.0);
  // Rise time 10-90 %, first crossings, linear interpolation.
  std::optional<double> t10, t90;
  for (std::size_t i = 1; i < n && !t90; ++i) {
    if (!t10 && r.y[i] >= 0.1) t10 = crossing_time(r, i, 0.1);
    if (t10 && r.y[i] >= 0.9) t90 = crossing_time(r, i, 0.9);
  }
  if (t10 && t90) m.rise_time_s = *t90 - *t10;
  // Settling time: last exit from the 2 % band, measured from t = 0.
  std::optional<std::size_t> last_out;
  for (std::size_t i = n; i-- > 0;)
    if (std::abs(r.y[i] - 1.0) > 0.02) {
      last_out = i;
      break;
    }
  if (!last_out) {
    m.settling_time_s = 0.0;
  } else if (*last_out + 1 < n || at_rest) {
    if (*last_out + 1 < n) {
      const std::size_t i = *last_out + 1;
      const double level = r.y[*last_out] > 1.0 ? 1.02 : 0.98;
      m.settling_time_s = crossing_time(r, i, level);
    }
  }
  // IAE, ISE of e = 1 - y over [0, T], e linear between samples: exact for |e|
  // across a sign change and for e^2.
  for (std::size_t i = 1; i < n && r.t_s[i - 1] < horizon_s; ++i) {
    const double t0 = r.t_s[i - 1];
    const double t1 = std::min(r.t_s[i], horizon_s);
    const double e0 = 1.0 - r.y[i - 1];
    double e1 = 1.0 - r.y[i];
    if (t1 < r.t_s[i]) e1 = e0 + (e1 - e0) * (t1 - t0) / (r.t_s[i] - t0);
    const double dt = t1 - t0;
    if (e0 * e1 < 0.0)
      m.iae += dt * (e0 * e0 + e1 * e1) / (2.0 * (std::abs(e0) + std::abs(e1)));
    else
      m.iae += dt * 0.5 * (std::abs(e0) + std::abs(e1));
    m.ise += dt * (e0 * e0 + e0 * e1 + e1 * e1) / 3.0;
  }
  return m;
}

namespace {

time_response decimate(const time_response& r, int max_points) {
  if (max_points <= 0 || static_cast<int>(r.t_s.size()) <= max_points) return r;
  const std::size_t stride = (r.t_s.size() + max_points - 1) / max_points;
  time_response out;
  for (std::size_t i = 0; i < r.t_s.size(); i += stride) push(out, r.t_s[i], r.y[i], r.u[i]);
  if ((r.t_s.size() - 1) % stride != 0) push(out, r.t_s.back(), r.y.back(), r.u.back());
  return out;
}

}  // namespace

bool schur_stable(std::vector<double> a) {
  while (a.size() > 1 && a.back() == 0.0) a.pop_back();
  while (a.size() > 1) {
    const std::size_t n = a.size() - 1;
    const double an = a[n], a0 = a[0];
    if (!(std::abs(a0) < std::abs(an))) return false;
    std::vector<double> b(n);
    double scale = 0.0;
    for (std::size_t k = 1; k <= n; ++k) {
      b[k - 1] = an * a[k] - a0 * a[n - k];
      scale = std::max(scale, std::abs(b[k - 1]));
    }
    if (!(scale > 0.0)) return false;
    for (auto& x : b) x /= scale;  // keep the recursion in range
    a.swap(b);
  }
  return true;
}

complex_d pi_open_loop(const first_order_plant& pl, double kp, double ki, double omega,
                       std::optional<double> ts) {
  if (ts) {
    return tustin_response(kp, ki, *ts, omega) * zoh_response(discretize_zoh(pl, *ts), omega);
  }
  const complex_d s(0.0, omega);
  return (kp + ki / s) * pl.response(omega);
}

loop_evaluation evaluate_pi_loop(const first_order_plant& pl, double kp, double ki, const evaluation_options& opt) {
  loop_evaluation ev;
  const bool sampled = opt.sample_time_s.has_value();
  const double ts = sampled ? *opt.sample_time_s : 0.0;
  const double h = pl.dead_time_s;

  // ---- frequency range and loop functions ----
  const double w_ref = std::max({pl.p, std::abs(pl.k * kp), std::sqrt(std::abs(pl.k * ki)), h > 0.0 ? 1.0 / h : 0.0,
                                 1e-12});
  // Crossovers and the -3 dB point of a PI loop lie within three decades of w_ref.
  // The grid only brackets crossings (bisection refines them); 100 points per
  // decade (2.3 % apart) keep the delay's phase step omega h 0.023 below pi up to 100/h.
  const double w_lo = 1e-3 * w_ref;
  double w_hi = 1e3 * w_ref;
  if (h > 0.0) w_hi = std::min(w_hi, 100.0 / h);
  if (sampled) w_hi = std::min(w_hi, std::numbers::pi / ts * (1.0 - 1e-9));
  w_hi = std::max(w_hi, 10.0 * w_lo);
  // Sampled: the phase of z^{-(d+1)} moves by (d + 1) pi across the last decade.
  const int ppd = sampled ? std::max(100, static_cast<int>(std::ceil(40.0 * (h / ts + 2.0)))) : 100;
  // Sampled: the ZOH plant and the Tustin PI discretised once, not per frequency.
  const std::optional<zoh_plant> zoh = sampled ? std::optional<zoh_plant>(discretize_zoh(pl, ts)) : std::nullopt;
  const std::optional<control::tustin_pi> pi = sampled ? std::optional<control::tustin_pi>(tustin(kp, ki, ts)) : std::nullopt;
  const open_loop_response loop = [&](double w) {
    return sampled ? pi->response(std::polar(1.0, w * ts)) * zoh_response(*zoh, w) : pi_open_loop(pl, kp, ki, w);
  };
  // The reference-to-output map, written as T = L_eq / (1 + L_eq) so that
  // closed_loop_bandwidth applies to the Smith predictor too (|T| without the delay).
  const open_loop_response loop_eq = [&](double w) -> complex_d {
    if (!opt.smith_predictor) return loop(w);
    complex_d t;
    if (sampled) {
      const complex_d c = pi->response(std::polar(1.0, w * ts));
      t = c * zoh_response(*zoh, w) / (1.0 + c * zoh_response_delay_free(pl, ts, w));
    } else {
      first_order_plant free = pl;
      free.dead_time_s = 0.0;
      const complex_d l0 = pi_open_loop(free, kp, ki, w);
      t = l0 / (1.0 + l0);  // |e^{-j w h}| = 1
    }
    return t / (1.0 - t);
  };

  // ---- stability ----
  if (!sampled) {
    first_order_plant inner = pl;
    if (opt.smith_predictor) inner.dead_time_s = 0.0;  // the delay leaves the loop
    // Order 16 resolves the rightmost roots of a PI loop (|s| h of a few units)
    // to Newton's basin; tests compare with order 48 and the argument principle.
    ev.rightmost_roots = rightmost_roots(pi_characteristic_equation::of(inner, kp, ki), 4, 16);
    ev.stable = !ev.rightmost_roots.empty() &&
                ev.rightmost_roots.front().real() < -1e-12 * (1.0 + std::abs(ev.rightmost_roots.front()));
    // A Smith predictor runs an open-loop model: internally stable only for a stable plant.
    if (opt.smith_predictor && !(pl.p > 0.0)) ev.stable = false;
  } else {
    const zoh_plant zp = discretize_zoh(pl, ts);
    const control::tustin_pi c = tustin(kp, ki, ts);
    std::vector<double> poly;
    if (opt.smith_predictor) {
      // (z - 1)(z - a) + k phi(T) (c0 z + c1)
      const double b = pl.k * decay_integral(pl.p, ts);
      poly = {zp.a + b * c.c1, -(1.0 + zp.a) + b * c.c0, 1.0};
      ev.stable = schur_stable(poly) && std::abs(zp.a) < 1.0;
    } else {
      // (z - 1)(z - a) z^{d+1} + (c0 z + c1)(b_current z + b_previous)
      const int d = zp.delay_samples;
      poly.assign(d + 4, 0.0);
      poly[d + 1] += zp.a;
      poly[d + 2] += -(1.0 + zp.a);
      poly[d + 3] += 1.0;
      poly[0] += c.c1 * zp.b_previous;
      poly[1] += c.c0 * zp.b_previous + c.c1 * zp.b_current;
      poly[2] += c.c0 * zp.b_current;
      ev.stable = schur_stable(poly);
    }
  }

  // ---- margins and bandwidth ----
  if (!opt.smith_predictor) {
    ev.margins = compute_margins(loop, w_lo, w_hi, ppd);
    if (sampled) {
      // At the Nyquist frequency z = -1 the sampled loop is real: a phase crossover
      // exactly at the end of the band, which the grid search cannot bracket.
      const complex_d l = pi_open_loop(pl, kp, ki, std::numbers::pi / ts, ts);
      if (std::abs(l.imag()) <= 1e-9 * std::abs(l) && l.real() < 0.0) {
        const double gm = -20.0 * std::log10(std::abs(l));
        if (!ev.margins.gain_margin_db || gm < *ev.margins.gain_margin_db) {
          ev.margins.gain_margin_db = gm;
          ev.margins.phase_crossover_rad_s = std::numbers::pi / ts;
        }
      }
    }
  }
  if (ev.stable) ev.bandwidth_rad_s = closed_loop_bandwidth(loop_eq, w_lo, w_hi, ppd);
  if (!opt.step_response && !opt.curves) return ev;

  // ---- time grid: follows the fastest of plant, delay and loop ----
  double scale = 1e300;
  if (pl.p > 0.0) scale = std::min(scale, 1.0 / pl.p);
  if (h > 0.0) scale = std::min(scale, h);
  if (ev.margins.crossover_rad_s) scale = std::min(scale, 1.0 / *ev.margins.crossover_rad_s);
  if (ev.bandwidth_rad_s) scale = std::min(scale, 1.0 / *ev.bandwidth_rad_s);
  // The dominant root sets the response's time scale (faster roots of a delay
  // loop are strongly damped and do not need resolving beyond the delay grid).
  // A sampled loop is timed by its continuous equivalent, the ZOH adding T_s/2 of delay.
  std::vector<complex_d> timing_roots = ev.rightmost_roots;
  if (sampled) {
    first_order_plant equivalent = pl;
    equivalent.dead_time_s = opt.smith_predictor ? 0.5 * ts : h + 0.5 * ts;
    timing_roots = rightmost_roots(pi_characteristic_equation::of(equivalent, kp, ki), 1, 8);  // a time scale only
  }
  if (!timing_roots.empty() && std::abs(timing_roots.front()) > 0.0)
    scale = std::min(scale, 1.0 / std::abs(timing_roots.front()));
  if (!(scale < 1e300)) scale = opt.horizon_s / 1000.0;
  // 200 points per time constant: the first-order hold of the delayed input
  // then errs by O((dt/scale)^2) ~ 1e-5 relative, below the metrics' printed digits.
  double dt_target = scale / 200.0;
  // Bounded work for slow loops on long horizons: at most ~4e6 steps over the
  // time the response needs to come to rest (|1 - y| ~ 1e-13 after ~30/sigma), so
  // that a long horizon does not coarsen the grid of a loop that settles early.
  double simulated_s = opt.horizon_s;
  if (!timing_roots.empty() && timing_roots.front().real() < 0.0)
    simulated_s = std::min(simulated_s, h + 35.0 / -timing_roots.front().real());
  dt_target = std::max(dt_target, simulated_s / 4e6);

  simulation_setup setup;
  setup.t_end = opt.horizon_s;
  setup.t_disturbance = 2.0 * opt.horizon_s + 1.0;  // none in the metric run
  setup.expected_s = simulated_s;
  int substeps = 1;
  if (sampled) {
    // Between samples the ZOH response is exact at any substep; the substeps only
    // resolve peaks and crossings, so 50 per time constant suffice.
    substeps = std::clamp(static_cast<int>(std::ceil(ts / (4.0 * dt_target))), 1, 32);
    setup.dt = ts / substeps;
  } else if (h > 0.0) {
    setup.dt = h / std::max(1L, static_cast<long>(std::ceil(h / dt_target)));
  } else {
    setup.dt = dt_target;
  }
  ev.integration_step_s = setup.dt;

  auto simulate = [&](const simulation_setup& s, bool& rest) {
    if (sampled) return simulate_sampled(pl, kp, ki, ts, substeps, opt.smith_predictor, s, rest);
    if (opt.smith_predictor) return simulate_continuous_smith(pl, kp, ki, s, rest);
    return simulate_continuous(pl, kp, ki, s, rest);
  };

  if (ev.stable || opt.curves) {
    bool at_rest = false;
    setup.stop_at_rest = ev.stable;
    const time_response step = simulate(setup, at_rest);
    ev.stopped_at_rest = at_rest;
    if (ev.stable) {
      const auto m = measure_unit_step(step, opt.horizon_s, at_rest);
      ev.overshoot_pct = m.overshoot_pct;
      ev.rise_time_s = m.rise_time_s;
      ev.settling_time_s = m.settling_time_s;
      ev.iae = m.iae;
      ev.ise = m.ise;
    }
    if (opt.curves) {
      ev.step = decimate(step, opt.max_curve_points);
      simulation_setup dist = setup;
      const double t_d = opt.disturbance_time_s.value_or(opt.horizon_s);
      dist.t_disturbance = sampled ? std::round(t_d / ts) * ts : std::round(t_d / setup.dt) * setup.dt;
      dist.t_end = t_d + opt.horizon_s;  // a horizon's worth after the disturbance
      dist.disturbance = opt.disturbance_amplitude;
      dist.stop_at_rest = false;
      dist.expected_s = 0.0;  // runs its whole horizon
      bool unused = false;
      ev.disturbance = decimate(simulate(dist, unused), opt.max_curve_points);
    }
  }

  if (opt.curves) {
    const int n = 400;
    for (int i = 0; i < n; ++i) {
      const double w = w_lo * std::pow(w_hi / w_lo, double(i) / (n - 1));
      const complex_d l = loop(w), le = loop_eq(w);
      ev.frequency.push_back({w, l, 20.0 * std::log10(std::abs(le / (1.0 + le)))});
    }
  }
  return ev;
}

}  // namespace relayrig::tuner
