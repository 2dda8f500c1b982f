#pragma once
// The one entry of every RelayRig executable (tuner, plantsim, rig): parses the
// command line, runs the subcommand's callback and maps the outcome to the exit
// codes of the README ("Using the executables"):
//   0  success, and --help / --help-all
//   2  bad input: a CLI11 parse or validation error, or a usage_error thrown by a callback
//   3  the question was well posed but has no answer (no_answer: relay not settled, margin unreachable)
//   1  any other failure
// A command that has printed its own outcome may end with a code of its own by
// throwing CLI::RuntimeError(code) (rig tune, stopped by a signal: 130).
// Every failure prints one line "error: <flag>: <what was expected>" on stderr;
// stdout carries only the command's JSON. Logging goes through spdlog to stderr,
// at the level of --log-level, which run() registers on the app.
#include <CLI/CLI.hpp>

#include <iostream>
#include <stdexcept>
#include <string>

namespace relayrig::cli {

enum exit_code : int { kSuccess = 0, kFailure = 1, kBadInput = 2, kNoAnswer = 3 };

/// Exit 2: a value is not what its flag expects. what() is "<flag>: <expected>".
class usage_error : public std::runtime_error {
 public:
  usage_error(const std::string& flag, const std::string& expected)
      : std::runtime_error(flag + ": " + expected), flag_(flag) {}
  const std::string& flag() const { return flag_; }

 private:
  std::string flag_;
};

/// Exit 3: the input is well posed but the computation has no answer.
/// `subject` is the flag or quantity that has none ("--phase-margin", "relay oscillation").
class no_answer : public std::runtime_error {
 public:
  no_answer(const std::string& subject, const std::string& why) : std::runtime_error(subject + ": " + why) {}
};

/// Adds --log-level to `app` (trace|debug|info|warn|error|off, default info,
/// also accepted after the subcommand), parses argv, sets up the stderr logger
/// named after the program and its subcommand ("rig ctrl: [warning] ..."),
/// runs the callbacks and returns the exit code. Help goes to `out`, the error
/// line to `err`. Call it once per app: it owns the app's parse-complete
/// callback (the logger is set up there, before any subcommand's callback
/// runs). Not real-time.
int run(CLI::App& app, int argc, const char* const* argv, std::ostream& out = std::cout,
        std::ostream& err = std::cerr);

}  // namespace relayrig::cli
