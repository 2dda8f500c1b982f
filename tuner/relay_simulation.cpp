#include "tuner/relay_simulation.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>

namespace relayrig::tuner {

namespace {

control::relay_test started_relay(const relay_experiment_config& config) {
  if (!(config.relay_amplitude > 0.0) || !std::isfinite(config.relay_amplitude))
    throw std::invalid_argument("relay_amplitude: expected > 0");
  if (!control::delay_line::fits(config.loop_delay_samples))
    throw std::invalid_argument("loop_delay_samples: expected 0.." + std::to_string(control::kMaxDelaySamples) +
                                ", got " + std::to_string(config.loop_delay_samples));
  control::relay_test relay;
  relay.start({config.relay_amplitude, 0.0, config.loop_delay_samples, config.effective_filter_tc_s()},
              config.sample_time_s);
  return relay;
}

control::zoh_first_order sampled_plant(const first_order_plant& plant, double sample_time_s) {
  const zoh_plant zp = discretize_zoh(plant, sample_time_s);
  if (!control::delay_line::fits(zp.delay_samples))
    throw std::invalid_argument("dead_time_s: expected below " + std::to_string(control::kMaxDelaySamples + 1) +
                                " sample periods, got " + std::to_string(plant.dead_time_s / sample_time_s));
  return control::zoh_first_order(zp);
}

}  // namespace

relay_loop::relay_loop(const first_order_plant& plant, const relay_experiment_config& config)
    : plant_(sampled_plant(plant, config.sample_time_s)), relay_(started_relay(config)) {}

relay_sample relay_loop::step() {
  // Reference 0: e[n] = -y[n]; the relay test delays and filters it, the plant
  // holds u[n] over the sample.
  const double y = plant_.output();
  const control::relay_sample r = relay_.step(-y);
  plant_.step(r.output);
  ++n_;
  return {r.output, r.input, y};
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
