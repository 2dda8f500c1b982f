#pragma once
// The subcommands of the `rig` executable; each registers its flags and its
// callback on `app`. `stop` becomes true on SIGINT/SIGTERM (rig/cli/main.cpp).
#include <CLI/CLI.hpp>

#include <atomic>

namespace relayrig::rig::cli {
// rig ctrl: the emulated controller under test (firmware/service.hpp).
void add_ctrl_command(CLI::App& app, const std::atomic<bool>& stop);
// rig tune: a relay tuning campaign on a rig over the bus.
void add_tune_command(CLI::App& app, const std::atomic<bool>& stop);
// rig serve: the dashboard's back end for the rigs on the bus.
// rig demo: plantsim + rig ctrl as separate processes on the bus, the dashboard,
// and tuning campaigns one after the other, every run kept in a SQLite store.
void add_dashboard_commands(CLI::App& app, const std::atomic<bool>& stop);
// rig runs: the runs of a store with their status (interrupted ones marked).
void add_runs_command(CLI::App& app);
// rig show: a stored run as the dashboard shows it (--json, --csv); rig export-gains:
// one design of a stored run in firmware form (a C header or JSON).
void add_show_commands(CLI::App& app);
// rig bridge: a board on a serial line relayed to the bus (firmware/link/bridge_runner.hpp).
void add_bridge_command(CLI::App& app, const std::atomic<bool>& stop);
// rig accept: an acceptance suite on rigs (JUnit, --json, the store); rig history: its results per firmware id.
void add_accept_commands(CLI::App& app, const std::atomic<bool>& stop);
// rig analyze: the relay analysis of a recorded campaign (an LCM log), offline.
void add_analyze_command(CLI::App& app);
// rig token: add, list and revoke the dashboard's access tokens (web/tokens.hpp).
void add_token_command(CLI::App& app);
}  // namespace relayrig::rig::cli
