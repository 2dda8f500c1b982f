// The plantsim command line: `preset`, `open-loop`, `bench`, `run`. The
// executable's main() only calls run_cli(). On the shared entry (cli/entry.hpp):
// errors of the user's making exit 2 with "error: <flag>: <what was expected>".
// Not real-time.
#pragma once

#include <atomic>
#include <iosfwd>

#include "cli/entry.hpp"

namespace relayrig::plantsim {

/// A command-line value that is not what the flag expects (exit 2).
using relayrig::cli::usage_error;

// `stop` (may be null) ends `plantsim run` when it becomes true: the executable
// raises it from its SIGINT/SIGTERM handler. The JSON goes to `out`, help too,
// the error line to `err`; log lines go to stderr through spdlog.
int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err,
            const std::atomic<bool>* stop = nullptr);

}  // namespace relayrig::plantsim
