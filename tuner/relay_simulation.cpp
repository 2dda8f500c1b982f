#include "tuner/relay_simulation.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

namespace relayrig::tuner {

relay_loop::relay_loop(const first_order_plant& plant, const relay_experiment_config& config)
    : plant_(discretize_zoh(plant, config.sample_time_s)),
      relay_amplitude_(config.relay_amplitude),
      filtered_(config.filter == loop_filter::tustin),
      u_(config.relay_amplitude) {
  if (!(config.relay_amplitude > 0.0) || !std::isfinite(config.relay_amplitude))
    throw std::invalid_argument("relay_amplitude: expected > 0");
  if (config.loop_delay_samples < 0) throw std::invalid_argument("loop_delay_samples: expected >= 0");
  if (filtered_) {
    if (!(config.filter_tc_s >= 0.0) || !std::isfinite(config.filter_tc_s))
      throw std::invalid_argument("filter_tc_s: expected >= 0");
    // Tustin, s = (2/T_s)(z - 1)/(z + 1) in 1/(T_f s + 1) with c = 2 T_f/T_s:
    //   (1 + c) ef[n] = e[n] + e[n-1] + (c - 1) ef[n-1]
    // (seed 1 eq. 20 with the numerator z + 1; T_f = T_s/0.3 gives 0.1304 and 0.7391).
    const double c = 2.0 * config.filter_tc_s / config.sample_time_s;
    filter_gain_ = 1.0 / (1.0 + c);
    filter_pole_ = (c - 1.0) / (c + 1.0);
  }
  y_history_.assign(static_cast<std::size_t>(config.loop_delay_samples) + 1, 0.0);
  u_history_.assign(static_cast<std::size_t>(plant_.delay_samples) + 2, 0.0);
}

relay_sample relay_loop::step() {
  const std::size_t ny = y_history_.size(), nu = u_history_.size();
  y_history_[n_ % ny] = y_;
  // e[n] = -y[n - M]: the oldest entry of the ring (zero before the start: rest).
  const double e = -y_history_[(n_ + 1) % ny];
  ef_ = filtered_ ? filter_gain_ * (e + e_previous_) + filter_pole_ * ef_ : e;
  e_previous_ = e;
  if (ef_ > 0.0)
    u_ = relay_amplitude_;
  else if (ef_ < 0.0)
    u_ = -relay_amplitude_;  // ef = 0: keep the last output
  const relay_sample out{u_, ef_, y_};
  u_history_[n_ % nu] = u_;
  const double u_d = u_history_[(n_ + nu - static_cast<std::size_t>(plant_.delay_samples)) % nu];  // u[n-d]
  const double u_d1 = u_history_[(n_ + 1) % nu];                                               // u[n-d-1]
  // Slots not yet written hold 0: the plant input was 0 before the start (rest).
  y_ = plant_.a * y_ + plant_.b_current * u_d + plant_.b_previous * u_d1;
  ++n_;
  return out;
}

relay_simulation_result simulate_relay_experiment(const first_order_plant& plant, const relay_experiment_config& config,
                                                  const relay_settle_rule& rule) {
  relay_loop loop(plant, config);
  relay_simulation_result out;
  const double ts = config.sample_time_s;
  std::size_t last_rise = 0, fall = 0;
  bool have_rise = false;
  double previous_u = config.relay_amplitude;
  int previous_period = -1, same_count = 0;
  double peak = 0.0, previous_peak = -1.0;
  bool seen_switch = false;

  // Phase 1: find the settled period.
  while (loop.samples() < rule.max_samples) {
    const std::size_t n = loop.samples();
    const relay_sample s = loop.step();
    if (s.relay_output != previous_u) seen_switch = true;
    const bool rise = s.relay_output > 0.0 && previous_u < 0.0;
    if (s.relay_output < 0.0 && previous_u > 0.0) fall = n;
    previous_u = s.relay_output;
    if (rise) {
      if (have_rise) {
        const int period = static_cast<int>(n - last_rise);
        same_count = period == previous_period ? same_count + 1 : 1;
        previous_period = period;
        const bool amplitude_settled =
            previous_peak >= 0.0 && std::abs(peak - previous_peak) < rule.amplitude_rel_tol * peak;
        previous_peak = peak;
        if (same_count >= rule.identical_periods && amplitude_settled) {
          out.period_samples = period;
          out.half_period_samples = static_cast<int>(fall - last_rise);
          // Phase 2: whole settled periods from this rising switch for the Fourier
          // estimate; the relay-input peak is taken over the last of them.
          const double omega = 2.0 * std::numbers::pi / (period * ts);
          std::complex<double> y1{0.0, 0.0}, u1{0.0, 0.0};
          const std::size_t count = static_cast<std::size_t>(period) * std::max(1, rule.fourier_periods);
          relay_sample t = s;
          for (std::size_t i = 0; i < count; ++i) {
            if (i > 0) t = loop.step();
            if (i == count - period) peak = 0.0;
            if (i >= count - period) peak = std::max(peak, std::abs(t.relay_input));
            const auto phasor = std::polar(1.0, -omega * static_cast<double>(i) * ts);
            y1 += t.plant_output * phasor;
            u1 += t.relay_output * phasor;
          }
          out.settled = true;
          out.omega_rad_s = omega;
          out.amplitude = peak;
          out.fourier_response = y1 / u1;
          out.samples_run = loop.samples();
          return out;
        }
      }
      have_rise = true;
      last_rise = n;
      peak = 0.0;
    }
    peak = std::max(peak, std::abs(s.relay_input));
  }
  out.samples_run = loop.samples();
  char tol[32];
  std::snprintf(tol, sizeof tol, "%g", rule.amplitude_rel_tol);
  const std::string limit = std::to_string(rule.max_samples) + " samples";
  out.failure_reason = seen_switch ? "expected " + std::to_string(rule.identical_periods) +
                                         " identical periods and a relay-input peak change below " + tol +
                                         " relative within " + limit
                                   : "the relay input never changed sign within " + limit +
                                         " (is the plant gain negative?)";
  return out;
}

relay_record record_relay_experiment(const first_order_plant& plant, const relay_experiment_config& config,
                                     std::size_t samples) {
  relay_loop loop(plant, config);
  relay_record rec;
  rec.relay_output.reserve(samples);
  rec.relay_input.reserve(samples);
  rec.plant_output.reserve(samples);
  for (std::size_t i = 0; i < samples; ++i) {
    const relay_sample s = loop.step();
    rec.relay_output.push_back(s.relay_output);
    rec.relay_input.push_back(s.relay_input);
    rec.plant_output.push_back(s.plant_output);
  }
  return rec;
}

}  // namespace relayrig::tuner
