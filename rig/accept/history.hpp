#pragma once
// A suite's regression history across firmware builds (rig history), from the
// case results the store keeps (store::run_store::acceptance_results): per
// firmware id, in the order the ids were first seen, the latest result of each
// case with its measured metrics; and the regressions, a case that passed on
// one firmware id and does not on the next, with the criterion that broke.
// Pure functions over JSON. Not real-time.
#include <nlohmann/json.hpp>

#include <string>

namespace relayrig::rig::accept {

// {"suite", "firmware_ids": [{"firmware_id", "first_utc", "last_utc", "results"}],
//  "cases": [{"case", "loop", "by_firmware": {"<id>": {"status", "reason", "utc", "measured"}}}],
//  "regressions": [{"case", "from", "to", "from_status", "to_status", "reason", "metrics": {"<name>": [from, to]}}]}
nlohmann::json history_json(const std::string& suite, const nlohmann::json& results);

// The same as a table: one column per firmware id, one row per case and metric.
std::string history_text(const nlohmann::json& history);

}  // namespace relayrig::rig::accept
