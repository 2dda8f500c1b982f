#pragma once
// Flag parsing shared by the relay subcommands (relay_commands.cpp): numbers are
// taken as text and converted here, so that every bad value gets the contract's
// message "error: <flag>: <what was expected>" and exit 2.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tuner/campaign.hpp"
#include "tuner/cli/common.hpp"
#include "tuner/relay_analysis.hpp"

namespace relayrig::tuner::cli {

// Text values of named flags, filled by CLI11 and converted on demand.
class relay_flag_values {
 public:
  // type_name is what --help shows for the value (NUMBER unless said otherwise).
  void add(CLI::App& command, const std::string& flag, const std::string& help,
           const std::string& type_name = "NUMBER");
  bool given(const std::string& flag) const;
  // A finite number; throws bad_input("--flag", ...) when missing or not a number.
  double number(const std::string& flag) const;
  double number_or(const std::string& flag, double fallback) const;
  double positive(const std::string& flag) const;
  double non_negative(const std::string& flag) const;
  // A phase margin in degrees, in (0, 90).
  double phase_margin_deg(const std::string& flag) const;
  // A whole number >= 0 (2.5 and -1 are rejected).
  int whole(const std::string& flag) const;
  int whole_or(const std::string& flag, int fallback) const;
  // A comma-separated list of numbers.
  std::vector<double> numbers(const std::string& flag) const;
  const std::string& text(const std::string& flag) const;

 private:
  std::map<std::string, std::optional<std::string>> values_;
};

// Parses a whole text as a double; throws bad_input(flag, ...) otherwise.
double parse_number(const std::string& flag, const std::string& text);
int parse_whole(const std::string& flag, double value);
// A relay-loop delay M in whole samples, 0..control::kMaxDelaySamples (the firmware's limit).
int parse_delay_samples(const std::string& flag, double value);
// The plant's dead time must fit the simulated loop's delay line (--dead-time below
// kMaxDelaySamples + 1 sample periods); throws bad_input("--dead-time", ...) otherwise.
void require_relay_plant(const first_order_plant& plant, const relay_experiment_config& config);

// --ts, --relay, --filter-tc, --filter tustin|none [, --delay-samples].
void add_relay_loop_flags(CLI::App& command, relay_flag_values& flags, bool with_delay);
relay_experiment_config relay_loop_config(const relay_flag_values& flags, bool with_delay);
// --estimator df|fourier (default fourier: exact for a sampled linear plant).
nyquist_estimator estimator_flag(const relay_flag_values& flags);
// --max-samples (default 1e6, the contract's limit).
relay_settle_rule settle_rule_flag(const relay_flag_values& flags);

// JSON pieces shared by the relay subcommands.
nlohmann::json point_json(const nyquist_point& point);
nlohmann::json gains_json(const pi_gains& gains);
nlohmann::json model_json(const model_fit_result& fit);
std::string unreachable_reason(const nyquist_point& point, const pi_design& design, double phase_margin_deg);

}  // namespace relayrig::tuner::cli
