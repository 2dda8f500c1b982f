#include "store/run_store.hpp"

#include <sqlite3.h>

#include <unistd.h>

#include <cctype>
#include <chrono>
#include <ctime>
#include <fstream>
#include <sstream>
#include <vector>

namespace relayrig::store {
namespace {

// RAII statement with positional binding; errors name the statement's SQL.
class statement {
 public:
  statement(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK)
      throw store_error(std::string("store: cannot prepare '") + sql + "': " + sqlite3_errmsg(db));
  }
  ~statement() { sqlite3_finalize(stmt_); }
  statement& bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  statement& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw store_error(std::string("store: ") + sqlite3_errmsg(db_));
  }
  std::string text(int col) const {
    const auto* p = sqlite3_column_text(stmt_, col);
    return p ? reinterpret_cast<const char*>(p) : "";
  }
  std::int64_t integer(int col) const { return sqlite3_column_int64(stmt_, col); }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

std::string utc_now() {
  const auto t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string utc_of_us(std::int64_t us) {
  const std::time_t t = static_cast<std::time_t>(us / 1000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string first_line(const char* path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

// Field 22 of /proc/<pid>/stat: the process's start time in clock ticks since
// boot; "" if there is no such process.
std::string process_start_time(long pid) {
  const std::string stat = first_line(("/proc/" + std::to_string(pid) + "/stat").c_str());
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return {};
  std::istringstream rest(stat.substr(close + 1));
  std::string field;
  for (int i = 3; i <= 22 && rest >> field; ++i)
    if (i == 22) return field;
  return {};
}

std::string host_name() {
  char buf[256] = {};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

// "<host> <boot id> <pid> <start time>" of this process.
std::string this_owner() {
  return host_name() + " " + first_line("/proc/sys/kernel/random/boot_id") + " " + std::to_string(::getpid()) + " " +
         process_start_time(::getpid());
}

// Whether the owner of a run still works on it (see run_store.hpp).
bool owner_alive(const std::string& owner, std::int64_t last_seen_us) {
  std::istringstream in(owner);
  std::string host, boot, start;
  long pid = 0;
  if (!(in >> host >> boot >> pid >> start)) return false;  // a run from before owners were kept
  if (host != host_name())
    return static_cast<double>(wall_us() - last_seen_us) * 1e-6 < run_store::kForeignOwnerStaleS;
  if (boot != first_line("/proc/sys/kernel/random/boot_id")) return false;
  return process_start_time(pid) == start;
}

nlohmann::json parse_or_null(const std::string& s) {
  if (s.empty()) return nullptr;
  return nlohmann::json::parse(s, nullptr, false);
}

// Adds owner and last_seen_us to a table of an older schema that lacks them.
void add_owner_columns(sqlite3* db, const std::string& path, const char* table) {
  bool has_owner = false;
  {
    statement cols(db, (std::string("PRAGMA table_info(") + table + ")").c_str());
    while (cols.step()) has_owner = has_owner || cols.text(1) == "owner";
  }
  if (has_owner) return;
  for (const char* column : {" ADD COLUMN owner TEXT", " ADD COLUMN last_seen_us INTEGER"}) {
    char* err = nullptr;
    if (sqlite3_exec(db, (std::string("ALTER TABLE ") + table + column).c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string why = err ? err : "unknown";
      sqlite3_free(err);
      throw store_error("store '" + path + "': " + why);
    }
  }
}

// This process takes over a run of `table` (runs, acceptance_runs) that it
// continues: running again, its owner now, its end and summary cleared. One
// statement, and only if no process runs it: of two that resume the same run at
// once, one takes it and the other gets false.
bool take_over(sqlite3* db, const char* table, std::int64_t id) {
  statement st(db, (std::string("UPDATE ") + table + " SET status = 'running', finished_utc = NULL, "
                    "summary_json = NULL, owner = ?, last_seen_us = ? WHERE id = ? AND status <> 'running'").c_str());
  st.bind(1, this_owner()).bind(2, wall_us()).bind(3, id);
  st.step();
  return sqlite3_changes(db) == 1;
}

}  // namespace

std::optional<std::int64_t> parse_run_id(const std::string& text) {
  try {
    std::size_t used = 0;
    const long long id = std::stoll(text, &used);
    if (used == text.size() && id >= 1 && std::isdigit(static_cast<unsigned char>(text.front()))) return id;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

run_store::run_store(const std::string& path) : path_(path) {
  if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw store_error("--store: cannot open SQLite file '" + path + "': " + why);
  }
  sqlite3_busy_timeout(db_, 2000);
  exec("PRAGMA journal_mode=WAL");
  exec("PRAGMA foreign_keys=ON");
  exec(R"(CREATE TABLE IF NOT EXISTS runs(
           id INTEGER PRIMARY KEY AUTOINCREMENT,
           campaign_id TEXT NOT NULL, started_utc TEXT NOT NULL, finished_utc TEXT,
           rig_id TEXT NOT NULL, loop TEXT NOT NULL, plant TEXT NOT NULL,
           status TEXT NOT NULL, request_json TEXT NOT NULL, summary_json TEXT,
           owner TEXT, last_seen_us INTEGER))");
  // Stores from before owners were kept: add the columns (their running runs
  // have no owner and count as interrupted).
  add_owner_columns(db_, path_, "runs");
  exec(R"(CREATE TABLE IF NOT EXISTS points(
           run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
           idx INTEGER NOT NULL, point_json TEXT NOT NULL, PRIMARY KEY(run_id, idx)))");
  exec(R"(CREATE TABLE IF NOT EXISTS records(
           run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
           idx INTEGER NOT NULL, kind TEXT NOT NULL, record_json TEXT NOT NULL,
           PRIMARY KEY(run_id, idx, kind)))");
  exec(R"(CREATE TABLE IF NOT EXISTS audit(
           id INTEGER PRIMARY KEY AUTOINCREMENT, utc TEXT NOT NULL, token_id TEXT, role TEXT NOT NULL,
           client TEXT NOT NULL, method TEXT NOT NULL, path TEXT NOT NULL, status INTEGER NOT NULL))");
  // Schema 2: acceptance runs and their case results (rig accept, rig history).
  exec(R"(CREATE TABLE IF NOT EXISTS acceptance_runs(
           id INTEGER PRIMARY KEY AUTOINCREMENT, suite TEXT NOT NULL, firmware_id TEXT NOT NULL,
           started_utc TEXT NOT NULL, finished_utc TEXT, status TEXT NOT NULL, info_json TEXT NOT NULL,
           summary_json TEXT))");
  exec(R"(CREATE TABLE IF NOT EXISTS acceptance_results(
           acceptance_id INTEGER NOT NULL REFERENCES acceptance_runs(id) ON DELETE CASCADE,
           case_index INTEGER NOT NULL, case_name TEXT NOT NULL, loop TEXT NOT NULL, rig_id TEXT NOT NULL,
           firmware_id TEXT NOT NULL, utc TEXT NOT NULL, status TEXT NOT NULL, reason TEXT NOT NULL,
           measured_json TEXT NOT NULL, PRIMARY KEY(acceptance_id, case_index)))");
  exec(R"(CREATE INDEX IF NOT EXISTS acceptance_runs_by_suite ON acceptance_runs(suite))");
  // Schema 3: an acceptance run's owner, as a campaign's (interrupted runs, rig accept --resume).
  add_owner_columns(db_, path_, "acceptance_runs");
  // Schema 4: a cascade's request, for rig tune --resume.
  exec(R"(CREATE TABLE IF NOT EXISTS cascades(
           id TEXT PRIMARY KEY, started_utc TEXT NOT NULL, status TEXT NOT NULL, request_json TEXT NOT NULL))");
  exec(("PRAGMA user_version = " + std::to_string(kSchemaVersion)).c_str());
  mark_interrupted_runs();
}

int run_store::schema_version() const {
  std::lock_guard lock(mutex_);
  statement st(db_, "PRAGMA user_version");
  return st.step() ? static_cast<int>(st.integer(0)) : 0;
}

std::int64_t run_store::begin_acceptance(const std::string& suite, const std::string& firmware_id,
                                         const nlohmann::json& info) {
  std::lock_guard lock(mutex_);
  statement st(db_,
               "INSERT INTO acceptance_runs(suite, firmware_id, started_utc, status, info_json, owner, last_seen_us) "
               "VALUES(?,?,?,'running',?,?,?)");
  st.bind(1, suite).bind(2, firmware_id).bind(3, utc_now()).bind(4, info.dump()).bind(5, this_owner()).bind(6, wall_us());
  st.step();
  return sqlite3_last_insert_rowid(db_);
}

void run_store::add_acceptance_result(std::int64_t id, const acceptance_result& r) {
  std::lock_guard lock(mutex_);
  statement st(db_,
               "INSERT OR REPLACE INTO acceptance_results(acceptance_id, case_index, case_name, loop, rig_id, firmware_id, "
               "utc, status, reason, measured_json) VALUES(?,?,?,?,?,?,?,?,?,?)");
  st.bind(1, id).bind(2, std::int64_t{r.case_index}).bind(3, r.case_name).bind(4, r.loop).bind(5, r.rig_id);
  st.bind(6, r.firmware_id).bind(7, r.utc.empty() ? utc_now() : r.utc).bind(8, r.status).bind(9, r.reason);
  st.bind(10, r.measured.dump());
  st.step();
  statement seen(db_, "UPDATE acceptance_runs SET last_seen_us = ? WHERE id = ?");
  seen.bind(1, wall_us()).bind(2, id);
  seen.step();
}

bool run_store::resume_acceptance(std::int64_t id) {
  std::lock_guard lock(mutex_);
  return take_over(db_, "acceptance_runs", id);
}

void run_store::finish_acceptance(std::int64_t id, const std::string& status, const nlohmann::json& summary) {
  std::lock_guard lock(mutex_);
  statement st(db_, "UPDATE acceptance_runs SET status = ?, finished_utc = ?, summary_json = ? WHERE id = ?");
  st.bind(1, status).bind(2, utc_now()).bind(3, summary.dump()).bind(4, id);
  st.step();
}

std::optional<run_store::acceptance_run> run_store::find_acceptance(std::int64_t id) const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT id, suite, firmware_id, status, info_json FROM acceptance_runs WHERE id = ?");
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  return acceptance_run{st.integer(0), st.text(1), st.text(2), st.text(3), parse_or_null(st.text(4))};
}

std::vector<acceptance_result> run_store::acceptance_results_of(std::int64_t id) const {
  std::lock_guard lock(mutex_);
  statement st(db_,
               "SELECT case_index, case_name, loop, rig_id, firmware_id, utc, status, reason, measured_json "
               "FROM acceptance_results WHERE acceptance_id = ? ORDER BY case_index");
  st.bind(1, id);
  std::vector<acceptance_result> out;
  while (st.step())
    out.push_back({static_cast<int>(st.integer(0)), st.text(1), st.text(2), st.text(3), st.text(4), st.text(5),
                   st.text(6), st.text(7), parse_or_null(st.text(8))});
  return out;
}

nlohmann::json run_store::acceptance_results(const std::string& suite) const {
  std::lock_guard lock(mutex_);
  statement st(db_,
               "SELECT r.acceptance_id, r.case_index, r.case_name, r.loop, r.rig_id, r.firmware_id, r.utc, r.status, "
               "r.reason, r.measured_json FROM acceptance_results r JOIN acceptance_runs a ON a.id = r.acceptance_id "
               "WHERE a.suite = ? ORDER BY r.acceptance_id, r.case_index");
  st.bind(1, suite);
  nlohmann::json out = nlohmann::json::array();
  while (st.step())
    out.push_back({{"acceptance_id", st.integer(0)}, {"case_index", st.integer(1)}, {"case", st.text(2)},
                   {"loop", st.text(3)},          {"rig_id", st.text(4)},     {"firmware_id", st.text(5)},
                   {"utc", st.text(6)},           {"status", st.text(7)},     {"reason", st.text(8)},
                   {"measured", parse_or_null(st.text(9))}});
  return out;
}

std::vector<std::string> run_store::acceptance_suites() const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT DISTINCT suite FROM acceptance_runs ORDER BY suite");
  std::vector<std::string> out;
  while (st.step()) out.push_back(st.text(0));
  return out;
}

run_store::~run_store() { sqlite3_close(db_); }

void run_store::exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string why = err ? err : "unknown";
    sqlite3_free(err);
    throw store_error("store '" + path_ + "': " + why);
  }
}

std::int64_t run_store::begin_run(const run_info& info) {
  std::lock_guard lock(mutex_);
  statement st(db_,
               "INSERT INTO runs(campaign_id, started_utc, rig_id, loop, plant, status, request_json, owner, "
               "last_seen_us) VALUES(?,?,?,?,?,'running',?,?,?)");
  st.bind(1, info.campaign_id).bind(2, utc_now()).bind(3, info.rig_id).bind(4, info.loop).bind(5, info.plant);
  st.bind(6, info.request.dump()).bind(7, this_owner()).bind(8, wall_us());
  st.step();
  return sqlite3_last_insert_rowid(db_);
}

void run_store::add_point(std::int64_t run_id, int index, const nlohmann::json& point) {
  std::lock_guard lock(mutex_);
  statement st(db_, "INSERT OR REPLACE INTO points(run_id, idx, point_json) VALUES(?,?,?)");
  st.bind(1, run_id).bind(2, std::int64_t{index}).bind(3, point.dump());
  st.step();
  seen(run_id);
}

void run_store::add_record(std::int64_t run_id, int index, const std::string& kind, const nlohmann::json& record) {
  std::lock_guard lock(mutex_);
  statement st(db_, "INSERT OR REPLACE INTO records(run_id, idx, kind, record_json) VALUES(?,?,?,?)");
  st.bind(1, run_id).bind(2, std::int64_t{index}).bind(3, kind).bind(4, record.dump());
  st.step();
  seen(run_id);
}

void run_store::seen(std::int64_t run_id) {
  statement st(db_, "UPDATE runs SET last_seen_us = ? WHERE id = ?");
  st.bind(1, wall_us()).bind(2, run_id);
  st.step();
}

void run_store::touch_run(std::int64_t run_id) {
  std::lock_guard lock(mutex_);
  seen(run_id);
}

int run_store::mark_interrupted_runs() {
  std::lock_guard lock(mutex_);
  struct row {
    std::int64_t id, last_seen_us;
    std::string owner;
  };
  std::vector<row> gone;
  {
    statement st(db_, "SELECT id, COALESCE(owner, ''), COALESCE(last_seen_us, 0) FROM runs WHERE status = 'running'");
    while (st.step())
      if (!owner_alive(st.text(1), st.integer(2))) gone.push_back({st.integer(0), st.integer(2), st.text(1)});
  }
  for (const auto& r : gone) {
    const std::string last = r.last_seen_us > 0 ? utc_of_us(r.last_seen_us) : "never";
    const nlohmann::json summary{
        {"status", "interrupted"},
        {"error", "interrupted: its process (" + (r.owner.empty() ? std::string("unknown") : r.owner) +
                      ") ended without finishing it; last seen " + last},
        {"last_seen_utc", r.last_seen_us > 0 ? nlohmann::json(last) : nlohmann::json(nullptr)}};
    // Only if still running: the owner may have finished it meanwhile.
    statement st(db_, "UPDATE runs SET status = 'interrupted', summary_json = ? WHERE id = ? AND status = 'running'");
    st.bind(1, summary.dump()).bind(2, r.id);
    st.step();
  }
  // Acceptance runs the same way (schema 3); the results they committed stay, for rig accept --resume.
  std::vector<std::int64_t> gone_acceptance;
  {
    statement st(db_, "SELECT id, COALESCE(owner, ''), COALESCE(last_seen_us, 0) FROM acceptance_runs WHERE status = 'running'");
    while (st.step())
      if (!owner_alive(st.text(1), st.integer(2))) gone_acceptance.push_back(st.integer(0));
  }
  for (const auto id : gone_acceptance) {
    statement st(db_, "UPDATE acceptance_runs SET status = 'interrupted' WHERE id = ? AND status = 'running'");
    st.bind(1, id);
    st.step();
  }
  return static_cast<int>(gone.size() + gone_acceptance.size());
}

void run_store::finish_run(std::int64_t run_id, const std::string& status, const nlohmann::json& summary) {
  std::lock_guard lock(mutex_);
  statement st(db_, "UPDATE runs SET status = ?, finished_utc = ?, summary_json = ?, last_seen_us = ? WHERE id = ?");
  st.bind(1, status).bind(2, utc_now()).bind(3, summary.dump()).bind(4, wall_us()).bind(5, run_id);
  st.step();
}

static nlohmann::json run_row(statement& st) {
  return {{"id", st.integer(0)},     {"campaign_id", st.text(1)}, {"started_utc", st.text(2)},
          {"finished_utc", st.text(3).empty() ? nlohmann::json(nullptr) : nlohmann::json(st.text(3))},
          {"rig_id", st.text(4)},    {"loop", st.text(5)},        {"plant", st.text(6)},
          {"status", st.text(7)},    {"points", st.integer(8)},
          {"last_seen_utc", st.integer(11) > 0 ? nlohmann::json(utc_of_us(st.integer(11))) : nlohmann::json(nullptr)}};
}

static constexpr const char* kRunColumns =
    "SELECT r.id, r.campaign_id, r.started_utc, r.finished_utc, r.rig_id, r.loop, r.plant, r.status, "
    "(SELECT COUNT(*) FROM points p WHERE p.run_id = r.id), r.request_json, r.summary_json, "
    "COALESCE(r.last_seen_us, 0) FROM runs r ";

nlohmann::json run_store::list_runs(int limit) const {
  std::lock_guard lock(mutex_);
  statement st(db_, (std::string(kRunColumns) + "ORDER BY r.id DESC LIMIT ?").c_str());
  st.bind(1, std::int64_t{limit});
  nlohmann::json runs = nlohmann::json::array();
  while (st.step()) runs.push_back(run_row(st));
  return runs;
}

std::optional<nlohmann::json> run_store::run_details(std::int64_t id) const {
  std::lock_guard lock(mutex_);
  statement st(db_, (std::string(kRunColumns) + "WHERE r.id = ?").c_str());
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  nlohmann::json out{{"run", run_row(st)}, {"request", parse_or_null(st.text(9))}, {"summary", parse_or_null(st.text(10))}};
  statement pts(db_, "SELECT point_json FROM points WHERE run_id = ? ORDER BY idx");
  pts.bind(1, id);
  nlohmann::json points = nlohmann::json::array();
  while (pts.step()) points.push_back(parse_or_null(pts.text(0)));
  out["points"] = std::move(points);
  return out;
}

std::optional<nlohmann::json> run_store::record(std::int64_t run_id, int index, const std::string& kind) const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT record_json FROM records WHERE run_id = ? AND idx = ? AND kind = ?");
  st.bind(1, run_id).bind(2, std::int64_t{index}).bind(3, kind);
  if (!st.step()) return std::nullopt;
  return parse_or_null(st.text(0));
}

std::vector<run_store::stored_record> run_store::records_of(std::int64_t run_id) const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT idx, kind, record_json FROM records WHERE run_id = ? ORDER BY idx, kind");
  st.bind(1, run_id);
  std::vector<stored_record> out;
  while (st.step()) out.push_back({static_cast<int>(st.integer(0)), st.text(1), parse_or_null(st.text(2))});
  return out;
}

bool run_store::resume_run(std::int64_t run_id) {
  std::lock_guard lock(mutex_);
  return take_over(db_, "runs", run_id);
}

void run_store::add_cascade(const std::string& cascade_id, const nlohmann::json& request) {
  std::lock_guard lock(mutex_);
  statement st(db_, "INSERT INTO cascades(id, started_utc, status, request_json) VALUES(?,?,'running',?)");
  st.bind(1, cascade_id).bind(2, utc_now()).bind(3, request.dump());
  st.step();
}

void run_store::finish_cascade(const std::string& cascade_id, const std::string& status) {
  std::lock_guard lock(mutex_);
  statement st(db_, "UPDATE cascades SET status = ? WHERE id = ?");
  st.bind(1, status).bind(2, cascade_id);
  st.step();
}

std::optional<run_store::cascade_info> run_store::find_cascade(const std::string& cascade_id) const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT id, status, request_json FROM cascades WHERE id = ?");
  st.bind(1, cascade_id);
  if (!st.step()) return std::nullopt;
  return cascade_info{st.text(0), st.text(1), parse_or_null(st.text(2))};
}

std::int64_t run_store::run_of_campaign(const std::string& campaign_id) const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT id FROM runs WHERE campaign_id = ? ORDER BY id DESC LIMIT 1");
  st.bind(1, campaign_id);
  return st.step() ? st.integer(0) : 0;
}

void run_store::add_audit(const audit_entry& e) {
  std::lock_guard lock(mutex_);
  statement st(db_, "INSERT INTO audit(utc, token_id, role, client, method, path, status) VALUES (?, ?, ?, ?, ?, ?, ?)");
  st.bind(1, e.utc).bind(3, e.role).bind(4, e.client_address).bind(5, e.method).bind(6, e.path);
  if (!e.token_id.empty()) st.bind(2, e.token_id);  // else NULL
  st.bind(7, std::int64_t{e.status});
  st.step();
}

nlohmann::json run_store::list_audit(int limit) const {
  std::lock_guard lock(mutex_);
  statement st(db_, "SELECT id, utc, token_id, role, client, method, path, status FROM audit ORDER BY id DESC LIMIT ?");
  st.bind(1, std::int64_t{limit});
  nlohmann::json out = nlohmann::json::array();
  while (st.step())
    out.push_back({{"id", st.integer(0)},
                   {"utc", st.text(1)},
                   {"token_id", st.text(2).empty() ? nlohmann::json(nullptr) : nlohmann::json(st.text(2))},
                   {"role", st.text(3)},
                   {"client", st.text(4)},
                   {"method", st.text(5)},
                   {"path", st.text(6)},
                   {"status", st.integer(7)}});
  return out;
}

}  // namespace relayrig::store
