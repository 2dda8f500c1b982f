#include "tuner/relay_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;

std::string text(double x) {
  std::ostringstream s;
  s.precision(6);
  s << x;
  return s.str();
}

double relative_change(double previous, double current) {
  const double scale = std::max(std::abs(previous), std::abs(current));
  return scale > 0.0 ? std::abs(current - previous) / scale : 0.0;
}

relay_analysis failed(relay_failure kind, std::string reason) {
  relay_analysis out;
  out.failure = kind;
  out.failure_reason = std::move(reason);
  return out;
}

struct cycle {
  std::size_t begin = 0, end = 0;  // rising switch to next rising switch
  std::size_t high_samples = 0;    // samples at +U
  double amplitude = 0.0;          // (max - min)/2 of the relay input
  double bias = 0.0;               // (max + min)/2 of the relay input
  std::size_t length() const { return end - begin; }
};

}  // namespace

double lagging_phase_rad(std::complex<double> response) {
  double phase = std::arg(response);  // (-pi, pi]
  if (phase > 0.0) phase -= 2.0 * pi;
  return phase;
}

nyquist_point to_nyquist_point(double omega, std::complex<double> response) {
  return {omega, std::abs(response), lagging_phase_rad(response)};
}

nyquist_point describing_function_point(double omega, double a, double u, double tau_s, double tf_s) {
  const double tf_omega = tf_s * omega;
  nyquist_point point;
  point.omega_rad_s = omega;
  // seed 1 eq. 13, placed in (-2 pi, 0] like every other point (it exceeds 0 only
  // when tau omega + arctan(T_f omega) > pi, an experiment far outside the method).
  point.phase_rad = -pi + tau_s * omega + std::atan(tf_omega);
  if (point.phase_rad > 0.0) point.phase_rad -= 2.0 * pi;
  point.magnitude = pi * a / (4.0 * u) * std::sqrt(1.0 + tf_omega * tf_omega);  // seed 1 eq. 13
  return point;
}

std::complex<double> first_harmonic(std::span<const double> x, std::size_t first, std::size_t count, double omega,
                                    double ts) {
  std::complex<double> sum{0.0, 0.0};
  // The phasor is evaluated afresh at each sample (no recurrence), so that the
  // rounding error does not grow with the length of the window.
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t n = first + i;
    sum += x[n] * std::polar(1.0, -omega * static_cast<double>(n) * ts);
  }
  return sum;
}

std::complex<double> fourier_response(std::span<const double> u, std::span<const double> y, std::size_t first,
                                      std::size_t count, double omega, double ts) {
  return first_harmonic(y, first, count, omega, ts) / first_harmonic(u, first, count, omega, ts);
}

relay_analysis analyze_relay_record(const relay_record& rec, const relay_analysis_options& opt) {
  if (!(opt.sample_time_s > 0.0) || !std::isfinite(opt.sample_time_s))
    return failed(relay_failure::bad_record, "sample_time_s: expected a finite value > 0");
  const std::size_t size = rec.relay_output.size();
  const bool own_plant_input = !rec.plant_input.empty();
  if (rec.relay_input.size() != size || rec.plant_output.size() != size ||
      (own_plant_input && rec.plant_input.size() != size))
    return failed(relay_failure::bad_record, "record: expected columns of equal length");
  const std::span<const double> u = rec.relay_output, ef = rec.relay_input, y = rec.plant_output;
  const std::span<const double> plant_u = own_plant_input ? std::span<const double>(rec.plant_input) : u;
  const std::size_t n = std::min(size, opt.max_samples);

  struct column {
    const char* name;
    std::span<const double> x;
  };
  for (const column& c : {column{"relay_output", u}, column{"relay_input", ef}, column{"plant_input", plant_u},
                          column{"plant_output", y}})
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(c.x[i]))
        return failed(relay_failure::bad_record,
                      std::string(c.name) + "[" + std::to_string(i) + "]: expected a finite number, got " + text(c.x[i]));
  if (n < 2) return failed(relay_failure::no_oscillation, "relay_output: expected at least 2 samples");

  const auto [u_min, u_max] = std::minmax_element(u.begin(), u.begin() + n);
  if (!(*u_max > *u_min)) return failed(relay_failure::no_oscillation, "relay_output: never switched (constant)");
  const double u_mid = 0.5 * (*u_max + *u_min);
  auto high = [&](std::size_t i) { return u[i] > u_mid; };

  // Switching instants; an excursion shorter than min_half_period_samples is
  // chatter and both of its switches are removed (switches keep alternating).
  std::vector<std::size_t> switches;
  int chatter = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (high(i) == high(i - 1)) continue;
    if (!switches.empty() && i - switches.back() < static_cast<std::size_t>(std::max(1, opt.min_half_period_samples))) {
      switches.pop_back();
      ++chatter;
    } else {
      switches.push_back(i);
    }
  }
  if (switches.empty()) return failed(relay_failure::no_oscillation, "relay_output: never switched");

  // Whole cycles from rising switch to rising switch.
  std::vector<cycle> cycles;
  for (std::size_t s = 0; s + 2 < switches.size(); ++s) {
    if (!high(switches[s])) continue;
    cycle c;
    c.begin = switches[s];
    c.end = switches[s + 2];
    c.high_samples = switches[s + 1] - switches[s];
    const auto [lo, hi] = std::minmax_element(ef.begin() + c.begin, ef.begin() + c.end);
    c.amplitude = 0.5 * (*hi - *lo);
    c.bias = 0.5 * (*hi + *lo);
    cycles.push_back(c);
  }
  const int need = std::max(1, opt.min_clean_cycles);
  if (static_cast<int>(cycles.size()) < need)
    return failed(relay_failure::too_few_cycles, "cycles: expected at least " + std::to_string(need) +
                                                     " complete relay cycles, found " + std::to_string(cycles.size()));

  // The settled run at the end: cycles whose period and amplitude differ by
  // less than settle_rel_tol from the next cycle's, or from the one after it: a
  // sampled relay whose oscillation lies between two whole periods may settle
  // into a pattern of two alternating cycles (measured on the speed loop: 19
  // samples with 9 high, then 10 high, the relay input's peaks 16 % apart), a
  // periodic steady state as good as a repeating cycle when the estimates span
  // whole pairs.
  auto matches = [&](const cycle& a, const cycle& b, double& dp, double& da) {
    dp = relative_change(static_cast<double>(a.length()), static_cast<double>(b.length()));
    da = relative_change(a.amplitude, b.amplitude);
    // A bench's oscillation is not locked to the sampling: a period of 31.5
    // samples shows as 31, 32, 31, ... A change of one sample is quantisation,
    // not drift, and counts as settled.
    const bool period_settled = dp < opt.settle_rel_tol || a.length() == b.length() + 1 || b.length() == a.length() + 1;
    return period_settled && da < opt.settle_rel_tol;
  };
  // The last run of at least `need` such cycles: a run at the very end that is
  // shorter (noise made the oscillation slip a sample near the record's end)
  // is passed over for the settled run before it.
  std::size_t end_run = cycles.size();  // the run is [first_clean, end_run)
  std::size_t first_clean = end_run - 1;
  double worst_period_change = 0.0, worst_amplitude_change = 0.0;
  bool alternating = false;
  for (;;) {
    bool broke = false;
    while (first_clean > 0) {
      const std::size_t i = first_clean - 1;
      double dp = 0.0, da = 0.0, dp2 = 0.0, da2 = 0.0;
      if (matches(cycles[i], cycles[i + 1], dp, da)) {
        --first_clean;
        continue;
      }
      // (The second-last cycle of the run has no cycle two after it: the one two before.)
      const std::size_t other = i + 2 < end_run ? i + 2 : i;
      if (other != i ? matches(cycles[i], cycles[other], dp2, da2)
                     : i >= 2 && matches(cycles[i - 2], cycles[i], dp2, da2)) {
        alternating = true;
        --first_clean;
        continue;
      }
      worst_period_change = dp;
      worst_amplitude_change = da;
      broke = true;
      break;
    }
    if (!broke || static_cast<int>(end_run - first_clean) >= need) break;
    end_run = first_clean;  // restart with the cycle that broke the run
    first_clean = end_run - 1;
  }
  const std::size_t clean = end_run - first_clean;
  if (static_cast<int>(clean) < need)
    return failed(relay_failure::not_settled,
                  "oscillation: expected " + std::to_string(need) + " settled cycles (period and amplitude changing by < " +
                      text(opt.settle_rel_tol) + " relative), found " + std::to_string(clean) +
                      " at the end; last change: period " + text(worst_period_change) + ", amplitude " +
                      text(worst_amplitude_change) + " (within the first " + std::to_string(n) + " samples)");

  // The estimates use the later half of the settled run (at least `need`
  // cycles): a tolerance loose enough for noisy records also admits the tail of
  // the transient at the run's start, and the later cycles are the settled ones.
  // An alternating pattern is used in whole pairs.
  std::size_t used = std::max<std::size_t>(static_cast<std::size_t>(need), clean / 2);
  if (alternating && used % 2 == 1) used = used + 1 <= clean ? used + 1 : used - 1;
  first_clean = end_run - used;
  const std::size_t clean_used = end_run - first_clean;

  relay_analysis out;
  out.relay_amplitude = 0.5 * (*u_max - *u_min);
  out.first_sample = cycles[first_clean].begin;
  out.span_samples = cycles[end_run - 1].end - out.first_sample;
  const double ts = opt.sample_time_s;
  const double k = static_cast<double>(clean_used);
  out.period_samples = static_cast<double>(out.span_samples) / k;
  double high_sum = 0.0, amp_sum = 0.0, bias_sum = 0.0;
  double p_min = 1e300, p_max = 0.0, a_min = 1e300, a_max = 0.0;
  for (std::size_t c = first_clean; c < end_run; ++c) {
    high_sum += static_cast<double>(cycles[c].high_samples);
    amp_sum += cycles[c].amplitude;
    bias_sum += cycles[c].bias;
    p_min = std::min(p_min, static_cast<double>(cycles[c].length()));
    p_max = std::max(p_max, static_cast<double>(cycles[c].length()));
    a_min = std::min(a_min, cycles[c].amplitude);
    a_max = std::max(a_max, cycles[c].amplitude);
  }
  out.half_period_high_samples = high_sum / k;
  out.half_period_low_samples = out.period_samples - out.half_period_high_samples;
  out.amplitude = amp_sum / k;
  out.bias = bias_sum / k;
  const double omega = 2.0 * pi / (out.period_samples * ts);
  out.describing_function =
      describing_function_point(omega, out.amplitude, out.relay_amplitude, opt.loop_delay_s, opt.filter_tc_s);
  const std::complex<double> g = fourier_response(plant_u, y, out.first_sample, out.span_samples, omega, ts);
  out.fourier = to_nyquist_point(omega, g);

  relay_quality& q = out.quality;
  q.clean_cycles = static_cast<int>(clean_used);
  q.period_spread_rel = (p_max - p_min) / out.period_samples;
  q.amplitude_spread_rel = out.amplitude > 0.0 ? (a_max - a_min) / out.amplitude : 0.0;
  q.chatter_removed = chatter;
  for (std::size_t c = first_clean; c < end_run; ++c) {
    const double wc = 2.0 * pi / (static_cast<double>(cycles[c].length()) * ts);
    const auto gc = fourier_response(plant_u, y, cycles[c].begin, cycles[c].length(), wc, ts);
    q.fourier_spread_rel = std::max(q.fourier_spread_rel, std::abs(gc - g) / std::abs(g));
  }
  double mean = 0.0;
  for (std::size_t i = 0; i < out.span_samples; ++i) mean += y[out.first_sample + i];
  mean /= static_cast<double>(out.span_samples);
  double ac_power = 0.0;
  for (std::size_t i = 0; i < out.span_samples; ++i) ac_power += std::pow(y[out.first_sample + i] - mean, 2);
  const double y1 = std::abs(first_harmonic(y, out.first_sample, out.span_samples, omega, ts));
  q.output_first_harmonic_share =
      ac_power > 0.0 ? 2.0 * y1 * y1 / (static_cast<double>(out.span_samples) * ac_power) : 0.0;
  return out;
}

}  // namespace relayrig::tuner
