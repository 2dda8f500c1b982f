#pragma once
#include <CLI/CLI.hpp>

#include <atomic>

namespace relayrig::rig {
// rig serve: the dashboard's back end for the rigs on the bus.
// rig demo: plantsim + rig ctrl as separate processes on the bus, the dashboard,
// and tuning campaigns one after the other, every run kept in a SQLite store.
void add_demo_command(CLI::App& app, const std::atomic<bool>& stop);
}  // namespace relayrig::rig
