// A durable store for campaigns (issue 10, item 6): `rig tune --store F`
// killed with SIGKILL right after its n-th committed point (the hidden
// --kill-after-results n: a deterministic kill point, not a timing), for
// several n, then continued by `rig tune --resume RUN`. Checked by what the
// run could not have written itself: SQLite's own `PRAGMA integrity_check`
// (the sqlite3 tool), the rows committed before the kill against the resumed
// run's, and the table of an uninterrupted run. The plants are noise-free
// (seed1-first-order), so a test run again and a test analysed from its
// stored record give the same numbers: the resumed table must equal the
// uninterrupted one exactly.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "support/child_process.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

struct result {
  int exit_code = -1;
  std::string out;
};

result run(const std::vector<std::string>& argv, std::chrono::milliseconds timeout = 120s) {
  testing::child_process p(argv);
  result r;
  r.exit_code = p.wait(timeout);
  r.out = p.output();
  return r;
}

// SQLite's own tool on the file, each row's columns joined by '|'.
std::string sqlite(const std::string& store, const std::string& sql) {
  return run({"/usr/bin/env", "sqlite3", store, sql}, 30s).out;
}

// What must not depend on the interruption: everything printed (every point,
// design and validation, the model, the ranging, seed 2's designs, the choice)
// but the run's identity (each run has its own campaign id), the wall time,
// what the bus lost on the way, and the resumption's own report.
json table_of(json printed) {
  auto strip = [](json& j) {
    for (const char* key : {"campaign_id", "wall_time_s", "losses", "resumed"}) j.erase(key);
  };
  strip(printed);
  for (auto& stage : printed["stages"]) strip(stage);
  return printed;
}

std::string temp_dir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + name + "-" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Every stored point and test record, one row each.
constexpr const char* kPointsSql = "SELECT run_id, idx, point_json FROM points ORDER BY run_id, idx";
constexpr const char* kRecordsSql = "SELECT run_id, idx, kind, record_json FROM records ORDER BY run_id, idx, kind";

// Every row of `before` is in `after`, unchanged.
void expect_rows_kept(const std::string& before, const std::string& after) {
  std::istringstream rows(before);
  for (std::string row; std::getline(rows, row);)
    EXPECT_NE(after.find(row + "\n"), std::string::npos) << "lost or changed: " << row.substr(0, 200);
}

// The first differences of two documents of megabytes (a JSON patch, not gtest's diff of their text).
std::string first_differences(const json& a, const json& b) {
  const json patch = json::diff(a, b);
  if (patch.empty()) return {};
  json first = json::array();
  for (std::size_t i = 0; i < std::min<std::size_t>(5, patch.size()); ++i) first.push_back(patch[i]);
  return std::to_string(patch.size()) + " differences, first: " + first.dump().substr(0, 2000);
}

// A campaign's points, or a cascade's stages' points in the order they ran.
std::vector<json> points_of(const json& printed) {
  std::vector<json> out;
  if (!printed.contains("stages") || !printed.contains("preparation")) {
    for (const auto& p : printed.at("points")) out.push_back(p);
    return out;
  }
  for (const auto& stage : printed.at("stages"))
    for (const auto& p : stage.at("points")) out.push_back(p);
  return out;
}

enum class sameness {
  // A noise-free plant: the tests run after the resume are the uninterrupted
  // run's too, so the whole table is the same, number for number.
  whole_table,
  // A plant with noise: the committed points are replayed number for number;
  // the tests run after the resume follow another history of the rig (see
  // TuneResumeInProcess.ACascade... below) and are compared by shape only.
  committed_points,
};

// Kills `tune` (argv without --store) after its n-th committed point for each
// n, resumes it, and compares with an uninterrupted run.
void kill_and_resume(const std::vector<std::string>& tune, const std::vector<std::string>& resume_rig,
                     const std::vector<int>& kill_points, std::size_t points, sameness same, const std::string& dir) {
  auto with = [&](std::vector<std::string> argv, const std::vector<std::string>& extra) {
    argv.insert(argv.end(), extra.begin(), extra.end());
    return argv;
  };
  const result whole = run(with(tune, {"--store", dir + "/whole.sqlite"}));
  ASSERT_EQ(whole.exit_code, 0) << whole.out.substr(0, 3000);
  const json reference = json::parse(whole.out);
  const bool cascade = reference.contains("preparation");
  const std::vector<json> reference_points = points_of(reference);
  ASSERT_EQ(reference_points.size(), points);
  EXPECT_FALSE(reference.contains("resumed"));

  for (const int n : kill_points) {
    SCOPED_TRACE("killed after point " + std::to_string(n));
    const std::string store = dir + "/killed-" + std::to_string(n) + ".sqlite";
    const result killed = run(with(tune, {"--store", store, "--kill-after-results", std::to_string(n)}));
    ASSERT_EQ(killed.exit_code, -SIGKILL) << killed.out.substr(0, 2000);
    EXPECT_EQ(sqlite(store, "PRAGMA integrity_check"), "ok\n");
    EXPECT_EQ(sqlite(store, "SELECT count(*) FROM points"), std::to_string(n) + "\n");
    const std::string committed = sqlite(store, kPointsSql);
    const std::string committed_records = sqlite(store, kRecordsSql);
    ASSERT_FALSE(committed_records.empty());

    const result resumed = run(with(with({RELAYRIG_RIG, "tune", "--resume", "1", "--store", store}, resume_rig),
                                    {"--lcm-url", testing::test_lcm_url()}));
    ASSERT_EQ(resumed.exit_code, 0) << resumed.out.substr(0, 3000);
    const json report = json::parse(resumed.out);
    EXPECT_EQ(report["status"], "finished");
    // At least the committed points' relay tests were analysed from their records, not run again.
    EXPECT_GE(report["resumed"]["tests_replayed"].get<int>(), n);
    const std::vector<json> report_points = points_of(report);
    ASSERT_EQ(report_points.size(), points);
    if (same == sameness::whole_table) {
      const std::string differences = first_differences(table_of(reference), table_of(report));
      EXPECT_TRUE(differences.empty()) << differences;
    } else {
      for (int i = 0; i < n; ++i) {
        const std::string differences = first_differences(reference_points[i], report_points[i]);
        EXPECT_TRUE(differences.empty()) << "committed point " << i << ": " << differences;
      }
      for (std::size_t i = 0; i < points; ++i)
        EXPECT_EQ(report_points[i]["delay_samples"], reference_points[i]["delay_samples"]) << "point " << i;
      for (const auto& stage : report["stages"]) EXPECT_EQ(stage["status"], "finished") << stage["loop"];
    }
    // Nothing committed was lost or changed, and the file is sound.
    expect_rows_kept(committed, sqlite(store, kPointsSql));
    expect_rows_kept(committed_records, sqlite(store, kRecordsSql));
    EXPECT_EQ(sqlite(store, "SELECT count(*) FROM points"), std::to_string(points) + "\n");
    EXPECT_EQ(sqlite(store, "PRAGMA integrity_check"), "ok\n");
    if (cascade) {
      // Each stage is one run, continued, now finished (the preparation ran again: runs of their own).
      EXPECT_EQ(sqlite(store, "SELECT count(*), status FROM runs WHERE campaign_id NOT LIKE '%-prep%' GROUP BY status"),
                std::to_string(report["stages"].size()) + "|finished\n");
      EXPECT_EQ(sqlite(store, "SELECT status FROM cascades"), "finished\n");
    } else {
      EXPECT_EQ(report["run_id"], 1);
      EXPECT_EQ(report["campaign_id"].get<std::string>() + "\n", sqlite(store, "SELECT campaign_id FROM runs"));
      EXPECT_EQ(sqlite(store, "SELECT count(*), status FROM runs"), "1|finished\n");
    }
    // A finished run has nothing to continue.
    const result again = run(with({RELAYRIG_RIG, "tune", "--resume", "1", "--store", store}, resume_rig), 30s);
    EXPECT_EQ(again.exit_code, 2);
  }
}

// Over the bus: plantsim and rig ctrl as processes (--spawn-local), 4 delays x
// 2 margins, every design step-tested on the rig; the resumed run starts a
// local rig of its own, under a new rig id.
TEST(TuneResumeOverBus, SigkillAfterTheNthCommittedPointLosesNothingAndResumeEndsWithTheSameTable) {
  const std::string dir = temp_dir("tune-resume");
  kill_and_resume({RELAYRIG_RIG, "tune", "--preset", "seed1-first-order", "--spawn-local", "--delays", "1,3,5,7",
                   "--phase-margins", "60,45", "--relay-amplitude", "2", "--lcm-url", testing::test_lcm_url()},
                  {"--spawn-local"}, {1, 2, 3}, 4, sameness::whole_table, dir);
  std::filesystem::remove_all(dir);
}

// In-process, the paths the grid above does not take: relay auto-ranging (its
// result kept as a record of its own) and seed 2's designs stepped on the last
// usable point after the grid.
TEST(TuneResumeInProcess, RangingAndSeed2DesignsResumeToTheSameTable) {
  const std::string dir = temp_dir("tune-resume-in-process");
  const std::string request = dir + "/request.json";
  std::ofstream(request) << json{{"preset", "seed1-first-order"},
                                 {"loop", "scalar"},
                                 {"delays_samples", {1, 4, 7}},
                                 {"phase_margins_deg", {60}},
                                 {"relay_amplitude", 0.5},
                                 {"relay_target_amplitude", 0.5},
                                 {"lambert_w", {{{"zeta", 0.7}, {"omega_n_dead_time", 0.5}}}}}
                                .dump();
  kill_and_resume({RELAYRIG_RIG, "tune", "--request", request, "--in-process"}, {"--in-process"}, {1, 3}, 3,
                  sameness::whole_table, dir);
  std::filesystem::remove_all(dir);
}

// The PMSM cascade (current d, current q, the resolver alignment, speed; 15
// points), in-process, killed inside each stage and between two. The resumed
// cascade runs the preparation again on the controller in hand and continues
// each stage's run. Its committed points are replayed number for number. The
// tests it runs after them are not bit-identical to the uninterrupted run's:
// the plant's noise is drawn per experiment, and the replays reset the plant as
// the tests did (so the noise is the same), but the firmware's speed periods
// are counted from the plant's absolute step (docs/lcm-contract.md), and a
// replay does not step the plant for as long as its test did, so the first
// speed window of the tests after it has another phase (current q: the angle
// advance by about 1e-5 of the amplitudes). (This test also found a test that
// inherited the previous test's speed estimate: a disabled controller now
// clears it.) docs/cascade.md, "Resuming".
TEST(TuneResumeInProcess, ACascadeKilledInAnyStageReplaysItsCommittedPointsAndFinishesEveryStage) {
  const std::string dir = temp_dir("tune-resume-cascade");
  kill_and_resume({RELAYRIG_RIG, "tune", "--request", std::string(RELAYRIG_SOURCE_DIR) + "/rig/campaigns/pmsm-cascade.json",
                   "--in-process"},
                  {"--in-process"}, {3, 5, 8, 12}, 15, sameness::committed_points, dir);
  std::filesystem::remove_all(dir);
}

// Bad --resume: exit 2 naming the flag, before any rig starts.
TEST(TuneResume, BadResumeIsRefusedNamingTheFlag) {
  const std::string dir = temp_dir("tune-resume-bad");
  const std::string store = dir + "/s.sqlite";
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"--resume", "1"},                                 // no --store
        std::vector<std::string>{"--store", store, "--resume", "abc"},             // not an id
        std::vector<std::string>{"--store", store, "--resume", "7"},               // no such run
        std::vector<std::string>{"--store", store, "--resume", "1", "--delays", "1,3"},  // its own request
        std::vector<std::string>{"--store", store, "--resume", "1", "--rigs", "2"}}) {
    std::string line = std::string("'") + RELAYRIG_RIG + "' tune --in-process";
    for (const auto& a : args) line += " '" + a + "'";
    const result r = run({"/bin/sh", "-c", line + " 2>&1"}, 30s);
    EXPECT_EQ(r.exit_code, 2) << line << "\n" << r.out;
    EXPECT_NE(r.out.find("--resume: "), std::string::npos) << line << "\n" << r.out;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace relayrig
