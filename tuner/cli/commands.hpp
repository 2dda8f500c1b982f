#pragma once
#include <CLI/CLI.hpp>

namespace relayrig::tuner::cli {
// Seed 1 (relay experiment): relay-design, relay-sim, grid, target search, fit,
// analyze, reproduce seed1-*. Defined in relay_commands.cpp.
void add_relay_commands(CLI::App& app);
// Seed 2 and evaluation: lambertw-pi, smith-pi, evaluate, stability-region,
// reproduce seed2-*. Defined in design_commands.cpp.
void add_design_commands(CLI::App& app);
// reproduce TABLE [--text]. Defined in reproduce_command.cpp.
void add_reproduce_command(CLI::App& app);
}  // namespace relayrig::tuner::cli

#include <nlohmann/json.hpp>
#include <string>

namespace relayrig::tuner::cli {
// A table of a seed paper recomputed: {"columns":[...],"rows":[{"<column>":{"paper","computed","diff"}}],
// "errata":[...]}; throws usage_error for an unknown table name.
// seed1-table1, seed1-table2: relay_commands.cpp. seed2-table1..4: design_commands.cpp.
nlohmann::json reproduce_seed1(const std::string& table);
nlohmann::json reproduce_seed2(const std::string& table);
}  // namespace relayrig::tuner::cli
