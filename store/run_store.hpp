#pragma once
// Every tuning run, stored in a SQLite file: what was asked, every identified
// point with its design and validation, and the raw test records, so that a
// run can be shown, compared and replayed later (docs/architecture.md, "Run store"). Thread-safe:
// the campaign writes while the web server reads.
//
// Interrupted runs: a run is `running` while its owner works on it. The owner
// is the process that began it, kept as host, boot id, pid and the process's
// start time (so that a recycled pid is not taken for it), and the run's
// last-seen time is renewed on every write and by touch_run(). Every open of the
// store marks `interrupted` the runs left `running` by an owner that is gone:
// on this host, a process that no longer exists (or another one under the same
// pid, or a previous boot); on another host sharing the file, one whose run was
// not seen for kForeignOwnerStaleS.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

struct sqlite3;

namespace relayrig::store {

struct store_error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct run_info {
  std::string campaign_id;
  std::string rig_id;
  std::string loop;        // "scalar", "current_d", "current_q", "speed"
  std::string plant;       // plant preset or description as the plant reports it
  nlohmann::json request;  // the campaign request as given
};

// One line of the dashboard's audit log (web::audit_record, stored): who did what, and the answer.
struct audit_entry {
  std::string utc;             // ISO 8601
  std::string token_id;        // "" when not signed in or on an open server
  std::string role;            // "none", "viewer", "operator", "admin"
  std::string client_address;
  std::string method;          // "POST", ...; "WS" for a WebSocket sign-in
  std::string path;
  int status = 0;
};

// One case of an acceptance run (rig accept), kept for rig history: the
// firmware it judged, what it measured and the verdict.
struct acceptance_result {
  int case_index = 0;
  std::string case_name;
  std::string loop;
  std::string rig_id;
  std::string firmware_id;   // heartbeat_t.firmware_id of the controller, or rig accept --firmware-id
  std::string utc;           // when the case ended, ISO 8601
  std::string status;        // "passed", "failed", "error"
  std::string reason;        // why it failed ("overshoot 63.2 % > 25 %"), "" when passed
  nlohmann::json measured;   // rig::accept::measurement::to_json()
};

// A run id as a user writes it (`rig show 3`, GET /api/runs/3): a positive
// decimal integer and nothing else; empty otherwise.
std::optional<std::int64_t> parse_run_id(const std::string& text);

class run_store {
 public:
  // Opens (creating if needed) the store at `path`; ":memory:" for tests.
  explicit run_store(const std::string& path);
  ~run_store();
  run_store(const run_store&) = delete;
  run_store& operator=(const run_store&) = delete;

  std::int64_t begin_run(const run_info& info);
  void add_point(std::int64_t run_id, int index, const nlohmann::json& point);
  // A test record (relay or step test) of one point, for replay: columns of samples.
  void add_record(std::int64_t run_id, int index, const std::string& kind, const nlohmann::json& record);
  void finish_run(std::int64_t run_id, const std::string& status, const nlohmann::json& summary);
  // The owner is alive and working on the run (call at least every few seconds).
  void touch_run(std::int64_t run_id);
  // Marks `interrupted` every run and acceptance run left `running` by an owner
  // that is gone (a run's summary with the time it was last seen); returns how
  // many. Also done by the constructor.
  int mark_interrupted_runs();

  // How long a run owned by another host may go unseen before it counts as interrupted [s].
  static constexpr double kForeignOwnerStaleS = 60.0;

  // Newest first: [{"id","campaign_id","started_utc","finished_utc","last_seen_utc","rig_id","loop","plant","status","points"}].
  nlohmann::json list_runs(int limit = 100) const;
  // {"run":{...},"points":[...],"summary":{...}} or empty if there is no such run.
  std::optional<nlohmann::json> run_details(std::int64_t id) const;
  std::optional<nlohmann::json> record(std::int64_t run_id, int index, const std::string& kind) const;
  // Every test record of a run, by index then kind (rig tune --resume replays them).
  struct stored_record {
    int index = 0;
    std::string kind;
    nlohmann::json record;
  };
  std::vector<stored_record> records_of(std::int64_t run_id) const;
  // This process takes over an interrupted or stopped run (rig tune --resume):
  // running again, its owner now, its end and summary cleared; its points and
  // records stay. False, and nothing changed, when a process runs it already.
  [[nodiscard]] bool resume_run(std::int64_t run_id);

  // Acceptance runs (tables `acceptance_runs`, `acceptance_results`): one row
  // per `rig accept` (suite, firmware ids, shard, rigs, status), one per case,
  // committed as each case ends.
  std::int64_t begin_acceptance(const std::string& suite, const std::string& firmware_id, const nlohmann::json& info);
  void add_acceptance_result(std::int64_t acceptance_id, const acceptance_result& result);
  void finish_acceptance(std::int64_t acceptance_id, const std::string& status, const nlohmann::json& summary);
  // One acceptance run (rig accept --resume): its suite, firmware id, status
  // ("running" until finished, "interrupted" when its process is gone; "passed",
  // "failed", "stopped") and info
  // ({"suite_file", "preset", "rigs", "shard", "cases"}); empty if there is none.
  struct acceptance_run {
    std::int64_t id = 0;
    std::string suite, firmware_id, status;
    nlohmann::json info;
  };
  std::optional<acceptance_run> find_acceptance(std::int64_t acceptance_id) const;
  // This process takes over an interrupted or stopped acceptance run (rig accept --resume): running again, its owner
  // now. False, and nothing changed, when a process runs it already.
  [[nodiscard]] bool resume_acceptance(std::int64_t acceptance_id);
  // The case results committed for one acceptance run, by case index.
  std::vector<acceptance_result> acceptance_results_of(std::int64_t acceptance_id) const;
  // Every case result of a suite, oldest first:
  // [{"acceptance_id","case_index","case","loop","rig_id","firmware_id","utc","status","reason","measured"}].
  nlohmann::json acceptance_results(const std::string& suite) const;
  // The suites with results, by name (the dashboard's regression trend).
  std::vector<std::string> acceptance_suites() const;
  // Cascades (table `cascades`, schema 4): a cascade's request as given, under
  // its id; its stages and preparation steps are runs whose campaign ids are
  // "<id>-<k>" and "<id>-prep<k>" (rig tune --resume continues a cascade from them).
  void add_cascade(const std::string& cascade_id, const nlohmann::json& request);
  void finish_cascade(const std::string& cascade_id, const std::string& status);
  struct cascade_info {
    std::string id, status;  // "running" until finished; then the cascade's status
    nlohmann::json request;
  };
  std::optional<cascade_info> find_cascade(const std::string& cascade_id) const;
  // The newest run of a campaign id, 0 if there is none.
  std::int64_t run_of_campaign(const std::string& campaign_id) const;
  // The schema's version (PRAGMA user_version): 2 since the acceptance tables,
  // every open migrates an older file (tables and columns added, nothing lost).
  // 3 since acceptance runs keep their owner (interrupted ones marked as campaigns are).
  // 4 since cascades keep their request (rig tune --resume of a cascade).
  static constexpr int kSchemaVersion = 4;
  int schema_version() const;

  // The audit log (table `audit`), newest first: [{"id","utc","token_id","role","client","method","path","status"}]
  // with token_id null when there was none.
  void add_audit(const audit_entry& entry);
  nlohmann::json list_audit(int limit = 100) const;

 private:
  void exec(const char* sql);
  void seen(std::int64_t run_id);  // last-seen time now; the caller holds the lock
  sqlite3* db_ = nullptr;
  std::string path_;
  mutable std::mutex mutex_;
};

}  // namespace relayrig::store
