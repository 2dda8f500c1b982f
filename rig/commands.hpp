#pragma once
#include <CLI/CLI.hpp>

#include <atomic>

namespace relayrig::rig {
// The orchestrator's subcommands beyond `ctrl`: tune, demo (commands.cpp).
void add_commands(CLI::App& app, const std::atomic<bool>& stop);
}  // namespace relayrig::rig
