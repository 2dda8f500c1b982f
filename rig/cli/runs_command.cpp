// rig runs: the runs kept in a store, with their status. Opening the store
// marks `interrupted` the runs left `running` by a process that is gone
// (store/run_store.hpp), so this is also how a user sees them.
#include <cstdio>
#include <memory>
#include <string>

#include "rig/cli/commands.hpp"
#include "store/run_store.hpp"

namespace relayrig::rig::cli {
namespace {

struct runs_flags {
  std::string store_path = "build/runs.sqlite";
  bool json = false;
  int limit = 100;
};

std::string text_or(const nlohmann::json& v, const char* otherwise) {
  return v.is_string() ? v.get<std::string>() : otherwise;
}

}  // namespace

void add_runs_command(CLI::App& app) {
  auto f = std::make_shared<runs_flags>();
  auto* cmd = app.add_subcommand("runs", "List the runs kept in a store, newest first, with their status");
  cmd->add_option("--store", f->store_path, "SQLite file of the runs")->capture_default_str();
  cmd->add_flag("--json", f->json, "print the list as JSON");
  cmd->add_option("--limit", f->limit, "at most this many runs")->check(CLI::Range(1, 100000))->capture_default_str();
  cmd->callback([f] {
    const store::run_store store(f->store_path);
    const nlohmann::json runs = store.list_runs(f->limit);
    if (f->json) {
      std::printf("%s\n", nlohmann::json{{"store", f->store_path}, {"runs", runs}}.dump(2).c_str());
      return;
    }
    std::printf("%6s  %-11s  %-20s  %-20s  %-16s  %-9s  %-18s  %s\n", "id", "status", "started", "last seen", "rig",
                "loop", "plant", "points");
    for (const auto& r : runs)
      std::printf("%6lld  %-11s  %-20s  %-20s  %-16s  %-9s  %-18s  %lld\n", r["id"].get<long long>(),
                  r["status"].get<std::string>().c_str(), r["started_utc"].get<std::string>().c_str(),
                  text_or(r["last_seen_utc"], "-").c_str(), r["rig_id"].get<std::string>().c_str(),
                  r["loop"].get<std::string>().c_str(), r["plant"].get<std::string>().c_str(),
                  r["points"].get<long long>());
  });
}

}  // namespace relayrig::rig::cli
