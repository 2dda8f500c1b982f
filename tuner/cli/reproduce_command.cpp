// tuner reproduce TABLE [--text]: a seed paper's table, printed value beside the
// value this library computes, and the errata that explain the differences.
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"

namespace relayrig::tuner::cli {
namespace {

std::string cell_text(const nlohmann::json& v) {
  if (v.is_null()) return "-";
  if (v.is_number()) return fmt::format("{:.6g}", v.get<double>());
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Readable table: one line per row; each cell "paper / computed (diff)",
// columns as wide as their widest cell.
void print_text(const std::string& name, const nlohmann::json& table) {
  std::vector<std::string> columns;
  for (const auto& c : table.at("columns")) columns.push_back(c.get<std::string>());
  std::vector<std::vector<std::string>> cells;
  for (const auto& row : table.at("rows")) {
    std::vector<std::string> line;
    for (const auto& c : columns) {
      const auto& cell = row.contains(c) ? row.at(c) : nlohmann::json();
      std::string t;
      if (cell.is_object()) {
        t = cell_text(cell.value("paper", nlohmann::json())) + " / " + cell_text(cell.value("computed", nlohmann::json()));
        if (cell.contains("diff") && !cell.at("diff").is_null()) t += " (" + cell_text(cell.at("diff")) + ")";
      } else {
        t = cell_text(cell);
      }
      line.push_back(t);
    }
    cells.push_back(std::move(line));
  }
  std::vector<std::size_t> width(columns.size());
  for (std::size_t i = 0; i < columns.size(); ++i) {
    width[i] = columns[i].size();
    for (const auto& line : cells) width[i] = std::max(width[i], line[i].size());
  }
  auto print_line = [&](const std::vector<std::string>& line) {
    std::string out;
    for (std::size_t i = 0; i < line.size(); ++i) out += "| " + line[i] + std::string(width[i] - line[i].size() + 1, ' ');
    fmt::print("{}|\n", out);
  };
  fmt::print("{}\n", name);
  print_line(columns);
  std::string rule;
  for (std::size_t i = 0; i < columns.size(); ++i) rule += "|" + std::string(width[i] + 2, '-');
  fmt::print("{}|\n", rule);
  for (const auto& line : cells) print_line(line);
  fmt::print("\ncells: paper / computed (computed - paper)\n");
  if (table.contains("errata")) {
    fmt::print("errata:\n");
    for (const auto& e : table.at("errata")) fmt::print("- {}\n", e.get<std::string>());
  }
}

}  // namespace

void add_reproduce_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("reproduce", "Recompute a table of a seed paper beside the printed values");
  static std::string table;
  static bool text = false;
  cmd->add_option("table", table,
                  "seed1-table1|seed1-table2|seed2-table1|seed2-table2|seed2-table3|seed2-table4")
      ->required();
  cmd->add_flag("--text", text, "print a readable table instead of JSON");
  cmd->callback([] {
    nlohmann::json result;
    if (table.rfind("seed1-", 0) == 0)
      result = reproduce_seed1(table);
    else if (table.rfind("seed2-", 0) == 0)
      result = reproduce_seed2(table);
    else
      throw usage_error("table", "expected seed1-table1|seed1-table2|seed2-table1..seed2-table4, got '" + table + "'");
    if (text)
      print_text(table, result);
    else
      print_json(result);
  });
}

}  // namespace relayrig::tuner::cli
