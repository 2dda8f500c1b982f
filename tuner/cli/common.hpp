#pragma once
// Shared pieces of the tuner command line: the plant flags, the two kinds of
// failure of the CLI contract and JSON output. Each subcommand family lives in
// its own file and registers itself on the CLI11 app (see main.cpp).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <optional>
#include <stdexcept>
#include <string>

#include "tuner/plant.hpp"

namespace relayrig::tuner::cli {

// Exit 2: the input is wrong. `subject` is the flag or quantity ("--omega").
struct bad_input : std::runtime_error {
  bad_input(const std::string& subject, const std::string& expected)
      : std::runtime_error(subject + ": " + expected) {}
};

// Exit 3: the input is well posed but the computation has no answer
// (relay not settled, margin unreachable, ...).
struct no_answer : std::runtime_error {
  no_answer(const std::string& subject, const std::string& why) : std::runtime_error(subject + ": " + why) {}
};

// --k K --p P  or  --km KM --tm TM, and --dead-time H (default 0).
struct plant_flags {
  std::optional<double> k, p, km, tm;
  double dead_time_s = 0.0;
  // Validates the flags and builds the plant; throws bad_input naming the flag.
  first_order_plant plant(bool dead_time_required = false) const;
};
void add_plant_flags(CLI::App& command, plant_flags& flags);

// A JSON number, or null when the value does not exist or is not finite
// (the contract never prints NaN or Inf).
nlohmann::json number_or_null(double value);
nlohmann::json number_or_null(const std::optional<double>& value);

// Prints one JSON object on stdout with full double precision.
void print_json(const nlohmann::json& object);

// Throws bad_input unless x is finite (and > 0 / >= 0 where asked).
double require_finite(const std::string& flag, double x);
double require_positive(const std::string& flag, double x);
double require_non_negative(const std::string& flag, double x);

}  // namespace relayrig::tuner::cli
