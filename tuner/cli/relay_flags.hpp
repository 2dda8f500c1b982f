#pragma once
// Flags shared by the relay subcommands (relay_commands.cpp): typed CLI11
// options checked by validators, so that every bad value gets the contract's
// message "error: <flag>: <what was expected>" and exit 2.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "tuner/campaign.hpp"
#include "tuner/cli/common.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::tuner::cli {

// A phase margin in degrees, in (0, 90).
CLI::Validator phase_margin_deg();
// A relay-loop delay M in whole samples, 0..control::kMaxDelaySamples (the firmware's limit).
CLI::Validator delay_samples();
// A comma-separated list option (--delays 1,3,5): each item is checked by the option's validator.
template <class T>
CLI::Option* add_list_option(CLI::App& command, const std::string& flag, std::vector<T>& values,
                             const std::string& help) {
  return command.add_option(flag, values, help)->delimiter(',')->type_name("LIST");
}
// The plant's dead time must fit the simulated loop's delay line (--dead-time below
// kMaxDelaySamples + 1 sample periods); throws usage_error("--dead-time", ...) otherwise.
void require_relay_plant(const first_order_plant& plant, const relay_experiment_config& config);

// --ts, --relay, --filter-tc, --filter tustin|none [, --delay-samples], --max-samples.
struct relay_loop_flags {
  std::optional<double> sample_time_s, relay_amplitude, filter_tc_s;
  int loop_delay_samples = 0;
  std::string filter = "tustin";
  std::size_t max_samples = relay_settle_rule{}.max_samples;
  // --filter-tc is required with --filter tustin; --ts and --relay always.
  relay_experiment_config config() const;
  relay_settle_rule settle_rule() const;
};
// `required`: --ts, --relay (and --delay-samples) are required flags of the
// command (fit needs them only with --delays, and config() checks them then).
void add_relay_loop_flags(CLI::App& command, relay_loop_flags& flags, bool with_delay, bool required = true);

// --estimator df|fourier (default fourier: exact for a sampled linear plant).
void add_estimator_flag(CLI::App& command, std::string& estimator, const std::string& help);
nyquist_estimator estimator_of(const std::string& estimator);

// JSON pieces shared by the relay subcommands.
nlohmann::json point_json(const nyquist_point& point);
nlohmann::json gains_json(const pi_gains& gains);
nlohmann::json model_json(const model_fit_result& fit);
std::string unreachable_reason(const nyquist_point& point, const pi_design& design, double phase_margin_deg);

}  // namespace relayrig::tuner::cli
