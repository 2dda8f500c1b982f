#pragma once
// The machine-readable tables of docs/web.md ("The JSON the dashboard reads"), parsed,
// and a checker of JSON values against them. A table follows a line
// `<!-- contract: NAME -->`; shape tables have the columns key | type | unit |
// required | meaning (the grammar of the types is in docs/web.md). The headless-
// browser test parses the same tables in JavaScript (tests/web/dashboard_test.mjs).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace relayrig::dashboard::test {

struct contract_key {
  std::string path;                // "units.u": key u of the inline object units
  std::vector<std::string> types;  // alternatives: "number", "null", "point[]", "\"scope\"", ...
  std::string unit;
  bool required = false;
  int line = 0;                    // in docs/web.md
};

class web_contract {
 public:
  // Every table after a contract marker: its header and rows (cells trimmed, backticks removed).
  struct table {
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> rows;
    std::vector<int> lines;
  };
  std::map<std::string, table> tables;
  std::map<std::string, std::vector<contract_key>> shapes;  // tables with the shape columns

  static web_contract parse_file(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot read");
    std::stringstream s;
    s << in.rdbuf();
    return parse(s.str(), path);
  }

  static web_contract parse(const std::string& markdown, const std::string& where = "docs/web.md") {
    web_contract c;
    std::istringstream in(markdown);
    std::string line, name;
    int n = 0;
    const std::string marker = "<!-- contract: ";
    table* current = nullptr;
    while (std::getline(in, line)) {
      ++n;
      if (line.rfind(marker, 0) == 0) {
        const auto end = line.find(" -->");
        if (end == std::string::npos) throw std::runtime_error(where + ":" + std::to_string(n) + ": unclosed marker");
        name = line.substr(marker.size(), end - marker.size());
        if (c.tables.count(name)) throw std::runtime_error(where + ":" + std::to_string(n) + ": table '" + name + "' twice");
        current = &c.tables[name];
        continue;
      }
      if (!current) continue;
      if (line.empty() || line[0] != '|') {
        if (!current->header.empty()) current = nullptr;  // the table ended
        continue;
      }
      std::vector<std::string> cells = split_row(line);
      if (current->header.empty()) {
        current->header = cells;
      } else if (cells.empty() || cells[0].rfind("---", 0) != 0) {
        if (cells.size() != current->header.size())
          throw std::runtime_error(where + ":" + std::to_string(n) + ": " + std::to_string(cells.size()) +
                                   " cells, the header has " + std::to_string(current->header.size()));
        current->rows.push_back(cells);
        current->lines.push_back(n);
      }
    }
    const std::vector<std::string> shape_header{"key", "type", "unit", "required", "meaning"};
    for (const auto& [table_name, t] : c.tables) {
      if (t.header != shape_header) continue;
      auto& keys = c.shapes[table_name];
      for (std::size_t i = 0; i < t.rows.size(); ++i) {
        const auto& r = t.rows[i];
        if (r[3] != "yes" && r[3] != "no")
          throw std::runtime_error(where + ":" + std::to_string(t.lines[i]) + ": required: expected yes or no, got '" +
                                   r[3] + "'");
        keys.push_back({r[0], split_types(r[1]), r[2], r[3] == "yes", t.lines[i]});
      }
    }
    return c;
  }

  const contract_key* key(const std::string& shape, const std::string& path) const {
    const auto it = shapes.find(shape);
    if (it == shapes.end()) return nullptr;
    for (const auto& k : it->second)
      if (k.path == path) return &k;
    return nullptr;
  }

  // What is wrong with `value` as the shape `shape`; empty when it conforms.
  std::vector<std::string> check(const nlohmann::json& value, const std::string& shape) const {
    std::vector<std::string> problems;
    if (!shapes.count(shape)) return {"no table '" + shape + "' in docs/web.md"};
    check_type(value, "object", shape, "", shape, problems);
    check_object(value, shape, "", shape, problems);
    return problems;
  }

  // Problems of the document itself: unknown type names, dotted keys without an
  // object parent, units inconsistent with the key's suffix.
  std::vector<std::string> doc_problems() const {
    std::vector<std::string> out;
    const std::pair<const char*, const char*> suffixes[] = {{"_rad_s", "rad/s"}, {"_deg", "deg"}, {"_hz", "Hz"},
                                                            {"_pct", "%"},       {"_db", "dB"},   {"_us", "µs"},
                                                            {"_s", "s"}};
    for (const auto& [name, keys] : shapes) {
      for (const auto& k : keys) {
        const std::string at = "docs/web.md:" + std::to_string(k.line) + " " + name + "." + k.path + ": ";
        for (const auto& t : k.types)
          if (!known_type(t)) out.push_back(at + "unknown type '" + t + "'");
        if (const auto dot = k.path.rfind('.'); dot != std::string::npos) {
          const contract_key* parent = key(name, k.path.substr(0, dot));
          if (!parent || std::find(parent->types.begin(), parent->types.end(), "object") == parent->types.end())
            out.push_back(at + "its parent '" + k.path.substr(0, dot) + "' is not an inline object of the table");
        }
        const std::string leaf = k.path.substr(k.path.rfind('.') == std::string::npos ? 0 : k.path.rfind('.') + 1);
        for (const auto& [suffix, unit] : suffixes) {
          const std::string s = suffix;
          if (leaf.size() > s.size() && leaf.compare(leaf.size() - s.size(), s.size(), s) == 0) {
            if (k.unit != unit) out.push_back(at + "a key ending in " + s + " is in " + unit + ", the table says '" + k.unit + "'");
            break;
          }
        }
      }
    }
    return out;
  }

 private:
  static std::string trim(std::string s) {
    const auto b = s.find_first_not_of(" \t");
    const auto e = s.find_last_not_of(" \t");
    return b == std::string::npos ? "" : s.substr(b, e - b + 1);
  }

  // Cells of "| a | b |"; "\|" is a literal bar inside a cell.
  static std::vector<std::string> split_row(const std::string& line) {
    std::vector<std::string> cells;
    std::string cell;
    for (std::size_t i = 1; i < line.size(); ++i) {
      if (line[i] == '\\' && i + 1 < line.size() && line[i + 1] == '|') {
        cell += '|';
        ++i;
      } else if (line[i] == '|') {
        std::string clean;
        for (char ch : cell)
          if (ch != '`') clean += ch;
        cells.push_back(trim(clean));
        cell.clear();
      } else {
        cell += line[i];
      }
    }
    return cells;
  }

  static std::vector<std::string> split_types(const std::string& cell) {
    std::vector<std::string> out;
    std::size_t start = 0;
    for (;;) {
      const auto at = cell.find(" or ", start);
      out.push_back(trim(cell.substr(start, at == std::string::npos ? std::string::npos : at - start)));
      if (at == std::string::npos) return out;
      start = at + 4;
    }
  }

  bool known_type(const std::string& t) const {
    if (t.size() > 2 && t.compare(t.size() - 2, 2, "[]") == 0) return known_type(t.substr(0, t.size() - 2));
    static const char* primitive[] = {"string", "integer", "number", "boolean", "null", "object", "object (open)"};
    for (const char* p : primitive)
      if (t == p) return true;
    if (t.size() >= 2 && t.front() == '"' && t.back() == '"') return true;
    return shapes.count(t) > 0;
  }

  static std::string brief(const nlohmann::json& v) {
    std::string s = v.dump();
    return s.size() > 80 ? s.substr(0, 77) + "..." : s;
  }

  // Checks the keys of the object at `prefix` of `shape`.
  void check_object(const nlohmann::json& v, const std::string& shape, const std::string& prefix,
                    const std::string& where, std::vector<std::string>& problems) const {
    if (!v.is_object()) return;
    const std::string dotted = prefix.empty() ? "" : prefix + ".";
    for (const auto& [k, value] : v.items()) {
      const contract_key* ck = key(shape, dotted + k);
      if (!ck) {
        problems.push_back(where + "." + k + ": not documented in docs/web.md table '" + shape + "'");
        continue;
      }
      bool ok = false;
      std::vector<std::string> first_problems;
      for (const auto& t : ck->types) {
        std::vector<std::string> p;
        check_type(value, t, shape, dotted + k, where + "." + k, p);
        if (p.empty()) {
          ok = true;
          break;
        }
        if (first_problems.empty() || kind_matches(value, t)) first_problems = p;
      }
      if (!ok) problems.insert(problems.end(), first_problems.begin(), first_problems.end());
    }
    for (const auto& ck : shapes.at(shape)) {
      if (!ck.required || ck.path.size() <= dotted.size() || ck.path.compare(0, dotted.size(), dotted) != 0) continue;
      const std::string leaf = ck.path.substr(dotted.size());
      if (leaf.find('.') == std::string::npos && !v.contains(leaf))
        problems.push_back(where + "." + leaf + ": required by docs/web.md table '" + shape + "', absent");
    }
  }

  // Whether the JSON kind of `v` is the one `t` wants (to report the relevant alternative).
  bool kind_matches(const nlohmann::json& v, const std::string& t) const {
    if (t.size() > 2 && t.compare(t.size() - 2, 2, "[]") == 0) return v.is_array();
    if (t == "null") return v.is_null();
    if (t == "object" || t == "object (open)" || shapes.count(t)) return v.is_object();
    return !v.is_object() && !v.is_array() && !v.is_null();
  }

  void check_type(const nlohmann::json& v, const std::string& t, const std::string& shape, const std::string& path,
                  const std::string& where, std::vector<std::string>& problems) const {
    auto expect = [&](bool ok) {
      if (!ok) problems.push_back(where + ": expected " + t + ", got " + brief(v));
    };
    if (t.size() > 2 && t.compare(t.size() - 2, 2, "[]") == 0) {
      expect(v.is_array());
      if (!v.is_array()) return;
      const std::string element = t.substr(0, t.size() - 2);
      for (std::size_t i = 0; i < v.size(); ++i)
        check_type(v[i], element, shape, path, where + "[" + std::to_string(i) + "]", problems);
    } else if (t == "string") {
      expect(v.is_string());
    } else if (t == "integer") {
      expect(v.is_number_integer());
    } else if (t == "number") {
      expect(v.is_number());
    } else if (t == "boolean") {
      expect(v.is_boolean());
    } else if (t == "null") {
      expect(v.is_null());
    } else if (t == "object (open)") {
      expect(v.is_object());
    } else if (t == "object") {
      expect(v.is_object());
      if (!path.empty()) check_object(v, shape, path, where, problems);
    } else if (t.size() >= 2 && t.front() == '"') {
      expect(v.is_string() && v.get<std::string>() == t.substr(1, t.size() - 2));
    } else if (shapes.count(t)) {
      expect(v.is_object());
      check_object(v, t, "", where, problems);
    } else {
      problems.push_back(where + ": docs/web.md names an unknown type '" + t + "'");
    }
  }
};

}  // namespace relayrig::dashboard::test
