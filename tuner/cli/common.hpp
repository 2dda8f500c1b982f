#pragma once
// Shared pieces of the tuner command line: the plant flags, the two kinds of
// failure of the CLI contract and JSON output. Each subcommand family lives in
// its own file and registers itself on the CLI11 app (see main.cpp); flags are
// typed CLI11 options whose validators word a bad value as the contract's
// "error: <flag>: <what was expected>" (cli/validators.hpp).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <optional>
#include <string>

#include "cli/entry.hpp"
#include "cli/validators.hpp"
#include "tuner/plant.hpp"

namespace relayrig::tuner::cli {

// Exit 2 (the input is wrong) and exit 3 (well posed, no answer: relay not
// settled, margin unreachable, ...): the shared entry's two failures (cli/entry.hpp).
using relayrig::cli::no_answer;
using relayrig::cli::usage_error;

// The validators of the typed flags (cli/validators.hpp).
using relayrig::cli::finite_number;
using relayrig::cli::non_negative_number;
using relayrig::cli::positive_number;
using relayrig::cli::whole_number;

// --k K --p P  or  --km KM --tm TM, and --dead-time H (default 0).
struct plant_flags {
  std::optional<double> k, p, km, tm;
  double dead_time_s = 0.0;
  // Checks the flags together (one form, both of its flags, a non-zero gain)
  // and builds the plant; throws usage_error naming the flag.
  first_order_plant plant(bool dead_time_required = false) const;
};
void add_plant_flags(CLI::App& command, plant_flags& flags);

// A JSON number, or null when the value does not exist or is not finite
// (the contract never prints NaN or Inf).
nlohmann::json number_or_null(double value);
nlohmann::json number_or_null(const std::optional<double>& value);

// Prints one JSON object on stdout with full double precision.
void print_json(const nlohmann::json& object);

}  // namespace relayrig::tuner::cli
