#pragma once
// CLI11 validators that say what a flag expects and echo the value given, so
// that a bad value reads "error: --omega: expected a value > 0, got '-1'"
// (cli/entry.hpp). They run on the text before CLI11 converts it, so a typed
// option never reaches CLI11's own conversion error.
#include <CLI/CLI.hpp>

#include <cstdint>
#include <functional>
#include <string>

namespace relayrig::cli {

/// A finite number x (NaN, inf and trailing text refused) with inside(x).
/// `expected` completes "expected ..." ("a phase margin in (0, 90) degrees");
/// `help` is what --help shows beside the type ("in (0, 90)").
CLI::Validator finite_number(const std::string& expected, std::function<bool(double)> inside,
                             const std::string& help);
CLI::Validator finite_number();        // any finite number
CLI::Validator positive_number();      // finite, > 0
CLI::Validator non_negative_number();  // finite, >= 0

/// A whole number in [lo, hi], written as one ("2.5" and "1e3" are refused).
CLI::Validator whole_number(std::int64_t lo, std::int64_t hi);

}  // namespace relayrig::cli
