// A durable store (issue 10, item 6) as a CI job meets it: `rig accept
// --spawn-local --store F` (plantsim and rig ctrl as processes on the real bus)
// killed with SIGKILL right after its n-th committed case result (the hidden
// --kill-after-results n: a deterministic kill point, not a timing), for
// several n. Checked by what the run could not have written itself: SQLite's
// own `PRAGMA integrity_check` (the sqlite3 tool), the rows committed before
// the kill against the resumed report, and an uninterrupted run's table.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <csignal>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "support/child_process.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

const std::string kDemoSuite = std::string(RELAYRIG_SOURCE_DIR) + "/tests/accept/suites/ci-demo.json";

struct result {
  int exit_code = -1;
  std::string out;
};

result run(std::vector<std::string> argv, std::chrono::milliseconds timeout = 120s) {
  testing::child_process p(argv);
  result r;
  r.exit_code = p.wait(timeout);
  r.out = p.output();
  return r;
}

result rig_accept(const std::string& store, std::vector<std::string> extra) {
  std::vector<std::string> argv{RELAYRIG_RIG, "accept", kDemoSuite, "--spawn-local", "--json", "--store", store,
                                "--lcm-url", testing::test_lcm_url()};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return run(argv);
}

// SQLite's own tool on the file, each row's columns joined by '|'.
std::string sqlite(const std::string& store, const std::string& sql) {
  return run({"/usr/bin/env", "sqlite3", store, sql}, 30s).out;
}

std::map<std::string, std::string> statuses(const json& report) {
  std::map<std::string, std::string> out;
  for (const auto& c : report["cases"]) out[c["name"]] = c["status"];
  return out;
}

TEST(AcceptResumeOverBus, SigkillAfterTheNthCommittedResultLosesNothingAndResumeEndsWithTheSameTable) {
  const std::string dir = ::testing::TempDir() + "resume-" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  // The table of an uninterrupted run.
  const result whole = rig_accept(dir + "/whole.sqlite", {});
  ASSERT_EQ(whole.exit_code, 1) << whole.out.substr(0, 2000);  // the demo's mistuned case fails
  const json reference = json::parse(whole.out);
  ASSERT_EQ(reference["cases"].size(), 4u);

  for (const int n : {1, 2, 3}) {
    SCOPED_TRACE("killed after result " + std::to_string(n));
    const std::string store = dir + "/killed-" + std::to_string(n) + ".sqlite";
    const result killed = rig_accept(store, {"--kill-after-results", std::to_string(n)});
    ASSERT_EQ(killed.exit_code, -SIGKILL) << killed.out.substr(0, 2000);
    EXPECT_EQ(sqlite(store, "PRAGMA integrity_check"), "ok\n");
    // Every result committed before the kill is there, and nothing after it.
    const std::string before = sqlite(store, "SELECT case_index, status, reason, measured_json FROM acceptance_results "
                                             "ORDER BY case_index");
    EXPECT_EQ(sqlite(store, "SELECT count(*) FROM acceptance_results"), std::to_string(n) + "\n");

    const result resumed = rig_accept(store, {"--resume", "1"});
    ASSERT_EQ(resumed.exit_code, 1) << resumed.out.substr(0, 2000);
    const json report = json::parse(resumed.out);
    ASSERT_EQ(report["cases"].size(), 4u);
    for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(report["cases"][i]["index"], i);  // each case once, in order
    EXPECT_EQ(statuses(report), statuses(reference));
    // The committed results are reported as they were committed, not run again.
    const std::string after = sqlite(store, "SELECT case_index, status, reason, measured_json FROM acceptance_results "
                                            "WHERE case_index < " + std::to_string(n) + " ORDER BY case_index");
    EXPECT_EQ(after, before);
    for (int i = 0; i < n; ++i)
      EXPECT_EQ(report["cases"][i]["measured"].dump(),
                json::parse(sqlite(store, "SELECT measured_json FROM acceptance_results WHERE case_index = " +
                                              std::to_string(i)))
                    .dump());
    EXPECT_EQ(sqlite(store, "SELECT count(*) FROM acceptance_results"), "4\n");
    EXPECT_EQ(sqlite(store, "SELECT status FROM acceptance_runs WHERE id = 1"), "failed\n");
    EXPECT_EQ(sqlite(store, "PRAGMA integrity_check"), "ok\n");
    // A finished run has nothing to resume.
    const result again = run({RELAYRIG_RIG, "accept", kDemoSuite, "--spawn-local", "--store", store, "--resume", "1"}, 30s);
    EXPECT_EQ(again.exit_code, 2);
  }
  std::filesystem::remove_all(dir);
}

// Bad --resume: exit 2 naming the flag, before any rig starts.
TEST(AcceptResumeOverBus, BadResumeIsRefusedNamingTheFlag) {
  const std::string store = ::testing::TempDir() + "resume-bad-" + std::to_string(getpid()) + ".sqlite";
  std::filesystem::remove(store);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"--resume", "1"},                       // no --store
        std::vector<std::string>{"--store", store, "--resume", "abc"},   // not an id
        std::vector<std::string>{"--store", store, "--resume", "7"},     // no such run
        std::vector<std::string>{"--store", store, "--resume", "1", "--shard", "1/2"}}) {
    std::vector<std::string> argv{RELAYRIG_RIG, "accept", kDemoSuite, "--spawn-local"};
    argv.insert(argv.end(), args.begin(), args.end());
    const result r = run({"/bin/sh", "-c", [&] {
                            std::string line;
                            for (const auto& a : argv) line += "'" + a + "' ";
                            return line + "2>&1";
                          }()},
                         30s);
    EXPECT_EQ(r.exit_code, 2) << r.out;
    EXPECT_NE(r.out.find("--resume: "), std::string::npos) << r.out;
  }
  std::filesystem::remove(store);
}

}  // namespace
}  // namespace relayrig
