#pragma once
// --bus-key FILE, the same on every process of a rig (plantsim run, rig ctrl,
// rig tune, rig accept, rig serve, rig demo): the bus key of bus/auth.hpp.
// Header-only, for the executables that link relayrig_bus.
#include <CLI/CLI.hpp>

#include <string>

#include "bus/auth.hpp"
#include "cli/entry.hpp"

namespace relayrig::cli {

inline void add_bus_key_flag(CLI::App* cmd, std::string& path) {
  cmd->add_option("--bus-key", path,
                  "authenticate commands, scenarios and test records with the key in FILE (hex, mode 0600; the same "
                  "file on every process of the rig: docs/security.md)");
}

// Sets this process's bus key from --bus-key (nothing without it), before any
// bus is opened; a file that cannot serve is a usage_error (exit 2) naming the
// flag, the file and why.
inline void use_bus_key_flag(const std::string& path) {
  if (path.empty()) return;
  try {
    bus::set_process_bus_key(bus::bus_key::load(path));
  } catch (const bus::bus_key_error& e) {
    throw usage_error("--bus-key", e.what());
  }
}

}  // namespace relayrig::cli
