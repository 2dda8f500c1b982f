// tuner reproduce TABLE [--text]: a seed paper's table, printed value beside the
// value this library computes, and the errata that explain the differences.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "tuner/cli/commands.hpp"
#include "tuner/cli/common.hpp"

namespace relayrig::tuner::cli {
namespace {

std::string cell_text(const nlohmann::json& v) {
  if (v.is_null()) return "-";
  if (v.is_number()) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v.get<double>());
    return buf;
  }
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Readable table: one line per row, "paper | computed | diff" per column.
void print_text(const std::string& name, const nlohmann::json& table) {
  std::printf("%s\n", name.c_str());
  std::vector<std::string> columns;
  for (const auto& c : table.at("columns")) columns.push_back(c.get<std::string>());
  std::string header = "";
  for (const auto& c : columns) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "| %-34s", c.c_str());
    header += buf;
  }
  std::printf("%s|\n", header.c_str());
  std::string rule;
  for (std::size_t i = 0; i < columns.size(); ++i) rule += "|" + std::string(35, '-');
  std::printf("%s|\n", rule.c_str());
  for (const auto& row : table.at("rows")) {
    std::string line;
    for (const auto& c : columns) {
      const auto& cell = row.at(c);
      std::string s;
      if (cell.is_object()) {
        s = cell_text(cell.value("paper", nlohmann::json())) + " / " + cell_text(cell.value("computed", nlohmann::json()));
        if (cell.contains("diff") && !cell.at("diff").is_null()) s += " (" + cell_text(cell.at("diff")) + ")";
      } else {
        s = cell_text(cell);
      }
      char buf[96];
      std::snprintf(buf, sizeof buf, "| %-34s", s.c_str());
      line += buf;
    }
    std::printf("%s|\n", line.c_str());
  }
  std::printf("\ncells: paper / computed (computed - paper)\n");
  if (table.contains("errata")) {
    std::printf("errata:\n");
    for (const auto& e : table.at("errata")) std::printf("- %s\n", e.get<std::string>().c_str());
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
      throw bad_input("table", "expected seed1-table1|seed1-table2|seed2-table1..seed2-table4, got '" + table + "'");
    if (text)
      print_text(table, result);
    else
      print_json(result);
  });
}

}  // namespace relayrig::tuner::cli
