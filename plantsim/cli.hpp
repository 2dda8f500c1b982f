// The plantsim command line: `preset`, `open-loop`, `bench`, `run`. The
// executable's main() only calls run_cli(). Errors of the user's making exit 2
// with "error: <flag>: <what was expected>". Not real-time.
#pragma once

#include <atomic>
#include <iosfwd>
#include <stdexcept>
#include <string>

namespace relayrig::plantsim {

/// A command-line value that is not what the flag expects.
class usage_error : public std::runtime_error {
 public:
  usage_error(const std::string& flag, const std::string& expected) : std::runtime_error(flag + ": " + expected) {}
};

// `stop` (may be null) ends `plantsim run` when it becomes true: the executable
// raises it from its SIGINT/SIGTERM handler.
int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err,
            const std::atomic<bool>* stop = nullptr);

/// Parses a finite number for `flag`; throws usage_error otherwise.
double parse_finite(const std::string& flag, const std::string& text);

}  // namespace relayrig::plantsim
