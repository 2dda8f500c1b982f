// plantsim: thin main over the relayrig_plantsim library (plantsim/cli.hpp).
// Signal handling belongs to the executable: SIGINT and SIGTERM only raise the
// flag that `plantsim run` polls at every step boundary.
#include <atomic>
#include <csignal>
#include <iostream>

#include "plantsim/cli.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  return relayrig::plantsim::run_cli(argc, argv, std::cout, std::cerr, &g_stop);
}
