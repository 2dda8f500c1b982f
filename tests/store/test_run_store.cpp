// The run store keeps what a campaign writes and gives it back.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <sqlite3.h>

#include <filesystem>

#include "store/run_store.hpp"

namespace relayrig::store {
namespace {

nlohmann::json json_object() { return nlohmann::json::object(); }

TEST(RunStore, RunPointsAndRecordsSurviveReopening) {
  const auto path = std::filesystem::temp_directory_path() / ("relayrig-store-" + std::to_string(::getpid()) + ".sqlite");
  std::filesystem::remove(path);
  std::int64_t id = 0;
  {
    run_store store(path.string());
    id = store.begin_run({"c-1", "bench", "scalar", "seed1-first-order", {{"delays_samples", {1, 3}}}});
    store.add_point(id, 0, {{"delay_samples", 1}, {"kp", 7.5}});
    store.add_point(id, 1, {{"delay_samples", 3}, {"kp", 4.4}});
    store.add_record(id, 0, "relay", {{"loop_output", {0.0, 0.1, 0.2}}});
    store.finish_run(id, "finished", {{"status", "finished"}});
  }
  run_store store(path.string());
  const auto runs = store.list_runs();
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0]["status"], "finished");
  EXPECT_EQ(runs[0]["points"], 2);
  const auto details = store.run_details(id);
  ASSERT_TRUE(details);
  EXPECT_EQ((*details)["points"][1]["kp"], 4.4);
  EXPECT_EQ((*details)["request"]["delays_samples"][1], 3);
  EXPECT_EQ((*store.record(id, 0, "relay"))["loop_output"][2], 0.2);
  EXPECT_FALSE(store.run_details(id + 1));
  EXPECT_FALSE(store.record(id, 5, "relay"));
  std::filesystem::remove(path);
}

TEST(RunStore, AcceptanceResultsAreKeptPerSuiteInTheOrderTheyCame) {
  run_store store(":memory:");
  const auto a = store.begin_acceptance("suite-a", "fw-1", {{"rigs", {"r1"}}});
  store.add_acceptance_result(a, {0, "d", "current_d", "r1", "fw-1", "2026-01-01T00:00:00Z", "passed", "", {{"overshoot_pct", 3.0}}});
  store.add_acceptance_result(a, {1, "q", "current_q", "r1", "fw-1", "2026-01-01T00:00:01Z", "failed",
                                  "overshoot 63.2 % > 25 %", {{"overshoot_pct", 63.2}}});
  store.finish_acceptance(a, "failed", {{"tests", 2}});
  const auto b = store.begin_acceptance("suite-b", "fw-1", json_object());
  store.add_acceptance_result(b, {0, "x", "speed", "r1", "fw-1", "2026-01-01T00:00:02Z", "passed", "", {}});
  const auto rows = store.acceptance_results("suite-a");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0]["case"], "d");
  EXPECT_EQ(rows[1]["reason"], "overshoot 63.2 % > 25 %");
  EXPECT_EQ(rows[1]["measured"]["overshoot_pct"], 63.2);
  EXPECT_EQ(rows[1]["firmware_id"], "fw-1");
  EXPECT_EQ(store.acceptance_results("suite-b").size(), 1u);
  EXPECT_TRUE(store.acceptance_results("none").empty());
}

TEST(RunStore, AStoreOfTheFirstSchemaGainsTheAcceptanceTablesAndKeepsItsRuns) {
  const auto path = std::filesystem::temp_directory_path() / ("relayrig-store-v1-" + std::to_string(::getpid()) + ".sqlite");
  std::filesystem::remove(path);
  {
    // The schema before acceptance results (user_version 0), written by SQLite directly.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.string().c_str(), &db), SQLITE_OK);
    const char* v1 = R"(CREATE TABLE runs(id INTEGER PRIMARY KEY AUTOINCREMENT, campaign_id TEXT NOT NULL,
        started_utc TEXT NOT NULL, finished_utc TEXT, rig_id TEXT NOT NULL, loop TEXT NOT NULL, plant TEXT NOT NULL,
        status TEXT NOT NULL, request_json TEXT NOT NULL, summary_json TEXT, owner TEXT, last_seen_us INTEGER);
      INSERT INTO runs(campaign_id, started_utc, rig_id, loop, plant, status, request_json)
        VALUES('c-old', '2025-01-01T00:00:00Z', 'bench', 'scalar', 'seed1-first-order', 'finished', '{}');)";
    ASSERT_EQ(sqlite3_exec(db, v1, nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  run_store store(path.string());
  EXPECT_EQ(store.schema_version(), run_store::kSchemaVersion);
  ASSERT_EQ(store.list_runs().size(), 1u);
  EXPECT_EQ(store.list_runs()[0]["campaign_id"], "c-old");
  const auto a = store.begin_acceptance("s", "fw", json_object());
  store.add_acceptance_result(a, {0, "d", "current_d", "r", "fw", "", "passed", "", {}});
  EXPECT_EQ(store.acceptance_results("s").size(), 1u);
}

TEST(RunStore, RunIdsAreWholePositiveDecimalsAndNothingElse) {
  EXPECT_EQ(parse_run_id("1"), 1);
  EXPECT_EQ(parse_run_id("9007199254740993"), 9007199254740993LL);  // beyond a double's integers
  for (const char* bad : {"", "0", "-3", "+3", " 3", "3 ", "3a", "abc", "1e3", "0x10", "99999999999999999999"})
    EXPECT_FALSE(parse_run_id(bad).has_value()) << "'" << bad << "'";
}

TEST(RunStore, UnwritablePathIsAnErrorNamingIt) {
  try {
    run_store store("/nonexistent-dir/x.sqlite");
    FAIL();
  } catch (const store_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x.sqlite"), std::string::npos);
  }
}

}  // namespace
}  // namespace relayrig::store

// Interrupted runs (store/run_store.hpp): a run left `running` by a process that
// is gone is marked `interrupted` on the next open, with when it was last seen;
// a run whose owner is alive (here: this very process) is left alone.
namespace relayrig::store {
namespace {
// A store file of this test's own, its WAL files with it, removed at the end.
struct temp_store_file {
  explicit temp_store_file(const std::string& name)
      : path(std::filesystem::temp_directory_path() / ("relayrig-store-" + name + "-" + std::to_string(::getpid()) + ".sqlite")) {
    remove();
  }
  ~temp_store_file() { remove(); }
  void remove() const {
    for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path.string() + suffix);
  }
  std::filesystem::path path;
};

// `write` in a child process that exits without finishing what it began, like a killed one.
template <class Write>
void in_a_process_that_dies(Write write) {
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    write();
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
}

TEST(RunStore, RunOfADeadProcessIsInterruptedOnTheNextOpenAndALiveOnesIsNot) {
  const temp_store_file file("owner");
  const auto& path = file.path;
  // Gone without finish_run, like a killed campaign.
  in_a_process_that_dies([&] {
    run_store store(path.string());
    store.begin_run({"c-dead", "bench", "scalar", "seed1-first-order", nlohmann::json::object()});
  });
  std::int64_t live = 0;
  {
    run_store mine(path.string());
    live = mine.begin_run({"c-live", "bench", "scalar", "seed1-first-order", nlohmann::json::object()});
  }
  run_store reopened(path.string());
  const auto runs = reopened.list_runs();
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0]["id"], live);
  EXPECT_EQ(runs[0]["status"], "running");  // this process owns it and is alive
  EXPECT_EQ(runs[1]["campaign_id"], "c-dead");
  EXPECT_EQ(runs[1]["status"], "interrupted");
  EXPECT_TRUE(runs[1]["last_seen_utc"].is_string());
  const auto details = reopened.run_details(runs[1]["id"].get<std::int64_t>());
  ASSERT_TRUE(details);
  EXPECT_EQ((*details)["summary"]["status"], "interrupted");
  EXPECT_EQ(reopened.mark_interrupted_runs(), 0);  // nothing more to mark
}
TEST(RunStore, AcceptanceRunOfADeadProcessIsInterruptedKeepsItsResultsAndCanBeTakenOver) {
  const temp_store_file file("accept-owner");
  const auto& path = file.path;
  // Gone without finish_acceptance, like a killed rig accept.
  in_a_process_that_dies([&] {
    run_store store(path.string());
    const auto a = store.begin_acceptance("s", "fw-1", {{"cases", {0, 1, 2}}});
    store.add_acceptance_result(a, {0, "d", "current_d", "r", "fw-1", "", "passed", "", {{"overshoot_pct", 4.5}}});
    store.add_acceptance_result(a, {1, "q", "current_q", "r", "fw-1", "", "failed", "overshoot 63 % > 25 %", {}});
  });
  std::int64_t live = 0;
  {
    run_store mine(path.string());
    live = mine.begin_acceptance("s", "fw-2", json_object());
  }
  run_store reopened(path.string());
  ASSERT_TRUE(reopened.find_acceptance(1));
  EXPECT_EQ(reopened.find_acceptance(1)->status, "interrupted");
  EXPECT_EQ(reopened.find_acceptance(1)->info["cases"], nlohmann::json({0, 1, 2}));
  EXPECT_EQ(reopened.find_acceptance(live)->status, "running");  // this process owns it and is alive
  EXPECT_FALSE(reopened.find_acceptance(99));
  const auto results = reopened.acceptance_results_of(1);
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].case_name, "d");
  EXPECT_EQ(results[0].measured["overshoot_pct"], 4.5);
  EXPECT_EQ(results[1].reason, "overshoot 63 % > 25 %");
  EXPECT_TRUE(reopened.resume_acceptance(1));
  EXPECT_EQ(reopened.find_acceptance(1)->status, "running");
  EXPECT_FALSE(reopened.resume_acceptance(1));  // running: a second resume is refused
  EXPECT_EQ(reopened.mark_interrupted_runs(), 0);  // its owner is now this live process
}
TEST(RunStore, RunOfADeadProcessKeepsItsRecordsAndCanBeTakenOverByResume) {
  const temp_store_file file("run-resume");
  const auto& path = file.path;
  // Gone without finish_run, like a killed rig tune.
  in_a_process_that_dies([&] {
    run_store store(path.string());
    const auto r = store.begin_run({"c-1", "rig", "scalar", "seed1-first-order", {{"delays_samples", {1, 3}}}});
    store.add_record(r, 0, "relay", {{"loop_output", {0.5, 1.0}}});
    store.add_record(r, 0, "step", {{"loop_output", {0.25}}});
    store.add_record(r, -1, "ranging", {{"relay_amplitude", 2.0}});
    store.add_point(r, 0, {{"index", 0}});
  });
  run_store reopened(path.string());
  EXPECT_EQ((*reopened.run_details(1))["run"]["status"], "interrupted");
  const auto records = reopened.records_of(1);
  ASSERT_EQ(records.size(), 3u);  // by index, then kind
  EXPECT_EQ(records[0].index, -1);
  EXPECT_EQ(records[0].kind, "ranging");
  EXPECT_EQ(records[1].kind, "relay");
  EXPECT_EQ(records[1].record["loop_output"], nlohmann::json({0.5, 1.0}));
  EXPECT_EQ(records[2].kind, "step");
  EXPECT_TRUE(reopened.records_of(2).empty());
  EXPECT_TRUE(reopened.resume_run(1));
  EXPECT_FALSE(reopened.resume_run(1));  // running: a second resume is refused
  const auto resumed = *reopened.run_details(1);
  EXPECT_EQ(resumed["run"]["status"], "running");
  EXPECT_TRUE(resumed["summary"].is_null());             // the interruption's summary is gone
  EXPECT_EQ(resumed["points"].size(), 1u);                // what it committed stays
  EXPECT_EQ(reopened.mark_interrupted_runs(), 0);         // its owner is now this live process
}
}  // namespace
}  // namespace relayrig::store
