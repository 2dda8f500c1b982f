#include "rig/accept/history.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>
#include <vector>

namespace relayrig::rig::accept {
namespace {

using json = nlohmann::json;

// The metrics a history shows, in this order (measurement::to_json's names).
constexpr const char* kMetrics[] = {"overshoot_pct", "rise_time_s",  "settling_time_s", "steady_error",
                                    "trip",          "trip_time_s",  "achieved_phase_margin_deg", "bandwidth_hz"};

std::string cell(const json& v) {
  if (v.is_null()) return "-";
  if (v.is_number()) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.4g", v.get<double>());
    return buf;
  }
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

std::string pad(const std::string& s, std::size_t width) { return s.size() >= width ? s + " " : s + std::string(width - s.size(), ' '); }

}  // namespace

json history_json(const std::string& suite, const json& results) {
  json ids = json::array();
  std::vector<std::string> order;
  std::vector<std::string> cases;
  json by_case = json::object();
  for (const auto& r : results) {
    const std::string fw = r.value("firmware_id", std::string("unknown"));
    const std::string name = r.value("case", std::string());
    auto it = std::find(order.begin(), order.end(), fw);
    if (it == order.end()) {
      order.push_back(fw);
      ids.push_back({{"firmware_id", fw}, {"first_utc", r.value("utc", "")}, {"last_utc", r.value("utc", "")}, {"results", 0}});
    }
    json& id = ids[static_cast<std::size_t>(std::find(order.begin(), order.end(), fw) - order.begin())];
    id["last_utc"] = r.value("utc", "");
    id["results"] = id["results"].get<int>() + 1;
    if (std::find(cases.begin(), cases.end(), name) == cases.end()) cases.push_back(name);
    // Oldest first: the latest result of a case under a firmware id wins.
    by_case[name]["loop"] = r.value("loop", "");
    by_case[name]["by_firmware"][fw] = {{"status", r.value("status", "")},
                                        {"reason", r.value("reason", "")},
                                        {"utc", r.value("utc", "")},
                                        {"measured", r.value("measured", json::object())}};
  }
  json case_rows = json::array();
  json regressions = json::array();
  for (const auto& name : cases) {
    const json& c = by_case[name];
    case_rows.push_back({{"case", name}, {"loop", c["loop"]}, {"by_firmware", c["by_firmware"]}});
    // Consecutive firmware ids that both ran the case.
    const json* previous = nullptr;
    std::string previous_id;
    for (const auto& fw : order) {
      if (!c["by_firmware"].contains(fw)) continue;
      const json& now = c["by_firmware"][fw];
      if (previous && (*previous)["status"] == "passed" && now["status"] != "passed") {
        json metrics = json::object();
        for (const char* m : kMetrics) {
          const json a = (*previous)["measured"].value(m, json(nullptr));
          const json b = now["measured"].value(m, json(nullptr));
          if (a != b) metrics[m] = {a, b};
        }
        regressions.push_back({{"case", name},
                               {"from", previous_id},
                               {"to", fw},
                               {"from_status", (*previous)["status"]},
                               {"to_status", now["status"]},
                               {"reason", now["reason"]},
                               {"metrics", metrics}});
      }
      previous = &now;
      previous_id = fw;
    }
  }
  return {{"suite", suite}, {"firmware_ids", ids}, {"cases", case_rows}, {"regressions", regressions}};
}

std::string history_text(const json& h) {
  std::ostringstream out;
  const json& ids = h.at("firmware_ids");
  out << "suite " << h.value("suite", "") << ": " << ids.size() << " firmware id" << (ids.size() == 1 ? "" : "s") << "\n";
  for (std::size_t i = 0; i < ids.size(); ++i)
    out << "  [" << i + 1 << "] " << ids[i].value("firmware_id", "") << "  (" << ids[i].value("results", 0)
        << " results, " << ids[i].value("first_utc", "") << " .. " << ids[i].value("last_utc", "") << ")\n";
  if (ids.empty()) return out.str();
  constexpr std::size_t kName = 22, kMetric = 27, kColumn = 14;
  out << "\n" << pad("case", kName) << pad("metric", kMetric);
  for (std::size_t i = 0; i < ids.size(); ++i) out << pad("[" + std::to_string(i + 1) + "]", kColumn);
  out << "\n";
  for (const auto& c : h.at("cases")) {
    const json& by = c.at("by_firmware");
    auto row = [&](const std::string& label, auto value_of, bool first) {
      out << pad(first ? c.value("case", "") : "", kName) << pad(label, kMetric);
      for (const auto& id : ids) {
        const std::string fw = id.value("firmware_id", "");
        out << pad(by.contains(fw) ? value_of(by.at(fw)) : std::string(), kColumn);
      }
      out << "\n";
    };
    row("status", [](const json& r) { return r.value("status", ""); }, true);
    for (const char* m : kMetrics) {
      bool any = false;
      for (const auto& [fw, r] : by.items()) any = any || !r["measured"].value(m, json(nullptr)).is_null();
      if (any) row(m, [m](const json& r) { return cell(r["measured"].value(m, json(nullptr))); }, false);
    }
  }
  const json& reg = h.at("regressions");
  out << "\nregressions: " << (reg.empty() ? "none" : std::to_string(reg.size())) << "\n";
  for (const auto& r : reg)
    out << "  " << r.value("case", "") << ": " << r.value("from_status", "") << " on " << r.value("from", "") << ", "
        << r.value("to_status", "") << " on " << r.value("to", "") << ": " << r.value("reason", "") << "\n";
  return out.str();
}

}  // namespace relayrig::rig::accept
