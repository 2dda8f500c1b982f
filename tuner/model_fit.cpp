#include "tuner/model_fit.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace relayrig::tuner {
namespace {

using cplx = std::complex<double>;

struct residuals {
  Eigen::VectorXd r;  // [Re, Im] of (M_i - G_i)/|G_i|
  Eigen::MatrixXd j;  // d r / d (k, p, L)
  double cost() const { return r.squaredNorm(); }
};

residuals evaluate(const std::vector<nyquist_point>& pts, double k, double p, double l) {
  const auto n = static_cast<Eigen::Index>(pts.size());
  residuals out{Eigen::VectorXd(2 * n), Eigen::MatrixXd(2 * n, 3)};
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& pt = pts[static_cast<std::size_t>(i)];
    const double w = pt.omega_rad_s;
    const cplx s{0.0, w};
    const cplx q = std::exp(-s * l) / (s + p);  // model / k
    const double scale = 1.0 / pt.magnitude;
    const cplx r = (k * q - pt.value()) * scale;
    const cplx dk = q * scale, dp = -k * q / (s + p) * scale, dl = -s * k * q * scale;
    out.r(2 * i) = r.real();
    out.r(2 * i + 1) = r.imag();
    out.j.row(2 * i) << dk.real(), dp.real(), dl.real();
    out.j.row(2 * i + 1) << dk.imag(), dp.imag(), dl.imag();
  }
  return out;
}

// For fixed L: the equation error p H_i - k = -j w_i H_i, H_i = G_i e^{j w_i L},
// weighted by 1/|H_i (j w_i + p)| ~ 1/(|G_i| w_i), is linear in (k, p).
void linear_start(const std::vector<nyquist_point>& pts, double l, double& k, double& p) {
  const auto n = static_cast<Eigen::Index>(pts.size());
  Eigen::MatrixXd a(2 * n, 2);
  Eigen::VectorXd b(2 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& pt = pts[static_cast<std::size_t>(i)];
    const double w = pt.omega_rad_s;
    const cplx h = pt.value() * std::polar(1.0, w * l);
    const cplx rhs = cplx{0.0, -w} * h;
    const double weight = 1.0 / (pt.magnitude * w);
    a.row(2 * i) << -weight, weight * h.real();
    a.row(2 * i + 1) << 0.0, weight * h.imag();
    b(2 * i) = weight * rhs.real();
    b(2 * i + 1) = weight * rhs.imag();
  }
  const Eigen::Vector2d x = a.colPivHouseholderQr().solve(b);
  k = x(0);
  p = std::max(0.0, x(1));
}

}  // namespace

model_fit_result fit_first_order_model(const std::vector<nyquist_point>& pts, double max_dead_time_s) {
  if (pts.size() < 2) throw std::invalid_argument("points: expected at least 2 identified points");
  double w_min = 1e300, w_max = 0.0;
  for (const auto& pt : pts) {
    if (!(pt.omega_rad_s > 0.0) || !(pt.magnitude > 0.0) || !std::isfinite(pt.phase_rad))
      throw std::invalid_argument("points: expected omega > 0, magnitude > 0 and a finite phase");
    w_min = std::min(w_min, pt.omega_rad_s);
    w_max = std::max(w_max, pt.omega_rad_s);
  }
  if (!(w_max > w_min * (1.0 + 1e-12))) throw std::invalid_argument("points: expected at least 2 distinct frequencies");
  const double l_max = max_dead_time_s > 0.0 ? max_dead_time_s : std::numbers::pi / w_min;

  // Global start: scan L, linear (k, p) for each, keep the smallest output error.
  double k = 0.0, p = 0.0, l = 0.0, best = 1e300;
  constexpr int scan = 400;
  for (int i = 0; i <= scan; ++i) {
    const double li = l_max * i / scan;
    double ki, pi;
    linear_start(pts, li, ki, pi);
    const double c = evaluate(pts, ki, pi, li).cost();
    if (c < best) best = c, k = ki, p = pi, l = li;
  }

  // Levenberg-Marquardt with the bounds p >= 0, 0 <= L <= l_max held by projection.
  double lambda = 1e-3;
  residuals cur = evaluate(pts, k, p, l);
  for (int it = 0; it < 200; ++it) {
    const Eigen::Matrix3d jtj = cur.j.transpose() * cur.j;
    const Eigen::Vector3d g = cur.j.transpose() * cur.r;
    Eigen::Matrix3d damped = jtj;
    damped.diagonal() += lambda * jtj.diagonal().cwiseMax(1e-300);
    const Eigen::Vector3d step = damped.ldlt().solve(-g);
    const double kn = k + step(0), pn = std::max(0.0, p + step(1)), ln = std::clamp(l + step(2), 0.0, l_max);
    const residuals next = evaluate(pts, kn, pn, ln);
    if (next.cost() < cur.cost()) {
      const double gain = cur.cost() - next.cost();
      k = kn, p = pn, l = ln, cur = next;
      lambda = std::max(lambda / 3.0, 1e-12);
      if (gain < 1e-30 + 1e-14 * cur.cost()) break;
    } else {
      lambda *= 4.0;
      if (lambda > 1e12) break;
    }
  }

  model_fit_result out;
  out.model = {k, p, l};
  out.points = static_cast<int>(pts.size());
  out.pole_at_bound = p == 0.0;
  double sum = 0.0;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(pts.size()); ++i) {
    const double e = std::hypot(cur.r(2 * i), cur.r(2 * i + 1));
    sum += e * e;
    out.max_rel_error = std::max(out.max_rel_error, e);
  }
  out.rms_rel_error = std::sqrt(sum / static_cast<double>(pts.size()));
  return out;
}

current_loop_parameters current_loop_from_model(const first_order_plant& model) {
  return {1.0 / model.k, model.p / model.k};
}

}  // namespace relayrig::tuner
