// Recordings a CI job keeps (issue 10, item 4) as a user runs them: `rig tune
// --spawn-local --record-log F` (plantsim and rig ctrl as processes on the
// real UDP multicast bus) writes an LCM log of the rig's traffic, and `rig
// analyze F` re-runs the relay analysis offline. What could be wrong is checked
// against what could not have been copied from it: the live campaign's own
// JSON (number for number), liblcm's own reader (lcm::LogFile) and its own
// lcm-logplayer playing the file into liblcm's file:// provider, and logs
// damaged or of the wrong kind.
#include <gtest/gtest.h>
#include <lcm/lcm-cpp.hpp>

#include <sys/stat.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "relayrig/plant_status_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "support/child_process.hpp"

namespace relayrig {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

const std::string kRig = RELAYRIG_RIG;
const std::string kSeed1Table1 = std::string(RELAYRIG_SOURCE_DIR) + "/rig/campaigns/seed1-table1.json";
const std::string kDemoSuite = std::string(RELAYRIG_SOURCE_DIR) + "/tests/accept/suites/ci-demo.json";

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "recording-" + name + "-" + std::to_string(getpid());
}

struct command_result {
  int exit_code = -1;
  std::string out;  // stdout (with stderr when merged)
};

command_result run(std::vector<std::string> argv, bool merged = false, std::chrono::milliseconds timeout = 60s) {
  std::string line;
  for (const auto& a : argv) line += "'" + a + "' ";
  testing::child_process p({"/bin/sh", "-c", line + (merged ? " 2>&1" : " 2>/dev/null")});
  command_result r;
  r.exit_code = p.wait(timeout);
  r.out = p.output();
  return r;
}

json parse_json(const command_result& r) {
  const json j = json::parse(r.out, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << r.out.substr(0, 2000);
  return j;
}

std::int64_t file_size(const std::string& path) {
  struct stat st{};
  return ::stat(path.c_str(), &st) == 0 ? st.st_size : -1;
}

// Every event of a log as liblcm's own C++ reader gives them.
std::vector<lcm::LogEvent> read_with_logfile(const std::string& path) {
  lcm::LogFile log(path, "r");
  EXPECT_TRUE(log.good()) << path;
  std::vector<lcm::LogEvent> out;
  while (const lcm::LogEvent* e = log.readNextEvent()) {
    lcm::LogEvent copy = *e;
    copy.data = nullptr;  // the copy does not own the reader's buffer
    copy.datalen = e->datalen;
    out.push_back(copy);
  }
  return out;
}

// Every number of a point that the live run and the offline analysis both
// compute, compared exactly: the same record bytes through the same code.
void expect_same_points(const json& live, const json& offline) {
  ASSERT_EQ(live.size(), offline.size());
  for (std::size_t i = 0; i < live.size(); ++i) {
    SCOPED_TRACE("point " + std::to_string(i));
    const json& a = live[i];
    const json& b = offline[i];
    EXPECT_EQ(a.value("status", ""), b.value("status", ""));
    for (const char* k : {"delay_samples", "period_samples", "omega_rad_s", "amplitude", "filter_tc_s", "sample_time_s",
                          "experiment_retries"})
      EXPECT_EQ(a.value(k, json()), b.value(k, json())) << k;
    for (const char* k : {"df", "fourier", "truth", "quality", "saturation"}) EXPECT_EQ(a.value(k, json()), b.value(k, json())) << k;
    ASSERT_EQ(a.value("designs", json::array()).size(), b.value("designs", json::array()).size());
    for (std::size_t d = 0; d < a.value("designs", json::array()).size(); ++d) {
      SCOPED_TRACE("design " + std::to_string(d));
      const json& x = a["designs"][d];
      const json& y = b["designs"][d];
      for (const char* k : {"phase_margin_deg", "kp", "ki", "ti", "achieved_phase_margin_deg", "bandwidth_hz",
                            "predicted", "validation"})
        EXPECT_EQ(x.value(k, json()), y.value(k, json())) << k;
    }
    EXPECT_EQ(a, b);  // and nothing else differs either (the Bode and step curves included)
  }
}

// The "must be shown": an LCM log of a seed1-table1 campaign replays
// through rig analyze to the same points.
TEST(RecordingOverBus, Seed1Table1CampaignLogAnalysesOfflineToTheLivePoints) {
  const std::string log = temp_path("seed1.lcmlog");
  const command_result live_run = run({kRig, "tune", "--request", kSeed1Table1, "--spawn-local", "--lcm-url",
                                       testing::test_lcm_url(), "--record-log", log},
                                      false, 240s);
  ASSERT_EQ(live_run.exit_code, 0) << live_run.out.substr(0, 2000);
  const json live = parse_json(live_run);
  ASSERT_EQ(live["status"], "finished");
  ASSERT_EQ(live["points"].size(), 5u);
  for (const auto& p : live["points"]) ASSERT_EQ(p["status"], "identified") << p.dump();

  // What the run says it recorded is what is in the file.
  const json& rec = live["recording"];
  EXPECT_EQ(rec["file"], log);
  EXPECT_EQ(rec["capped"], false);
  EXPECT_EQ(rec["dropped"], 0);
  EXPECT_EQ(rec["bytes"].get<std::int64_t>(), file_size(log));

  // liblcm's own reader reads it back: every event, on the rig's channels only
  // (the real-time SENSORS/ACTUATION travel on port + 1: not in it).
  const std::vector<lcm::LogEvent> events = read_with_logfile(log);
  EXPECT_EQ(static_cast<std::int64_t>(events.size()), rec["messages"].get<std::int64_t>());
  std::map<std::string, int> per_name;
  std::set<std::string> rigs;
  std::int64_t last_number = -1;
  for (const auto& e : events) {
    ASSERT_EQ(e.channel.rfind("RIG.", 0), 0u) << e.channel;
    const auto dot = e.channel.rfind('.');
    rigs.insert(e.channel.substr(4, dot - 4));
    ++per_name[e.channel.substr(dot + 1)];
    EXPECT_EQ(e.eventnum, last_number + 1);  // numbered in order, none missing
    last_number = e.eventnum;
  }
  EXPECT_EQ(rigs.size(), 1u);
  for (const char* name : {"CTRL_CMD", "CTRL_ACK", "RECORD", "GROUND_TRUTH", "PLANT_STATUS", "EVENTS", "SCENARIO"})
    EXPECT_GT(per_name[name], 0) << name;
  EXPECT_EQ(per_name.count("SENSORS") + per_name.count("ACTUATION") + per_name.count("SENSORS1") +
                per_name.count("ACTUATION1"),
            0u);
  // 5 relay tests of 3000 samples and 5 steps of 1500, in blocks of 64: at least that many RECORD blocks.
  EXPECT_GE(per_name["RECORD"], 5 * (3000 / 64) + 5 * (1500 / 64));

  // rig analyze: the same points, number for number, and the same choice.
  const command_result analysed = run({kRig, "analyze", log, "--json"});
  ASSERT_EQ(analysed.exit_code, 0) << analysed.out.substr(0, 2000);
  const json offline = parse_json(analysed);
  ASSERT_EQ(offline["campaigns"].size(), 1u);
  const json& c = offline["campaigns"][0];
  EXPECT_EQ(c["campaign_id"], live["campaign_id"]);
  EXPECT_EQ(c["status"], "finished");
  EXPECT_EQ(c["tests_in_log"]["relay"], 5);
  EXPECT_EQ(c["tests_in_log"]["step"], 5);
  expect_same_points(live["points"], c["points"]);
  EXPECT_EQ(c["chosen"], live["chosen"]);
  EXPECT_EQ(c["stages"][0]["model"], live["stages"][0]["model"]);
  EXPECT_EQ(c["truth_nyquist"], live["truth_nyquist"]);

  // The readable form names the points' figures.
  const command_result text = run({kRig, "analyze", log});
  ASSERT_EQ(text.exit_code, 0);
  EXPECT_NE(text.out.find(live["campaign_id"].get<std::string>()), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("fourier"), std::string::npos) << text.out;

  // lcm-logplayer (liblcm's tool, not ours) plays the file into liblcm's file://
  // provider, which writes every message it is given as a log again: the copy
  // analyses to the same points. (Played onto a udpm bus, a loaded host's
  // receiver may drop datagrams, which nothing retransmits: that would test the
  // bus, not the file.)
  if (std::system("command -v lcm-logplayer >/dev/null") == 0) {
    const std::string copy = temp_path("replayed.lcmlog");
    const command_result played =
        run({"/usr/bin/env", "lcm-logplayer", "-s", "1000", "--lcm-url=file://" + copy + "?mode=w", log}, true, 120s);
    EXPECT_EQ(played.exit_code, 0) << played.out;
    EXPECT_EQ(read_with_logfile(copy).size(), events.size());
    const command_result again = run({kRig, "analyze", copy, "--json"});
    ASSERT_EQ(again.exit_code, 0) << again.out.substr(0, 2000);
    const json replayed = parse_json(again);
    ASSERT_EQ(replayed["campaigns"].size(), 1u);
    expect_same_points(live["points"], replayed["campaigns"][0]["points"]);
    fs::remove(copy);
  } else {
    ADD_FAILURE() << "lcm-logplayer (liblcm's tool) is not on PATH";
  }

  // A log cut short (its recorder killed mid-write) is refused, the file named.
  const std::string cut = temp_path("cut.lcmlog");
  fs::copy_file(log, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, static_cast<std::uintmax_t>(file_size(log) - 100));
  const command_result truncated = run({kRig, "analyze", cut}, true);
  EXPECT_EQ(truncated.exit_code, 2) << truncated.out;
  EXPECT_NE(truncated.out.find("'" + cut + "': truncated"), std::string::npos) << truncated.out;
  fs::remove(cut);
  fs::remove(log);
}

// Bad logs: each refused with exit 2 and a line naming the file and what is wrong.
TEST(RecordingOverBus, AnalyzeRefusesMissingForeignAndRelaylessLogsNamingTheFile) {
  const std::string missing = temp_path("missing.lcmlog");
  const command_result none = run({kRig, "analyze", missing}, true);
  EXPECT_EQ(none.exit_code, 2) << none.out;
  EXPECT_NE(none.out.find("'" + missing + "': cannot read the log: No such file"), std::string::npos) << none.out;

  const std::string foreign = temp_path("foreign.json");
  std::ofstream(foreign) << "{\"not\": \"an LCM log\"}\n";
  const command_result not_lcm = run({kRig, "analyze", foreign}, true);
  EXPECT_EQ(not_lcm.exit_code, 2) << not_lcm.out;
  EXPECT_NE(not_lcm.out.find("'" + foreign + "': not an LCM log"), std::string::npos) << not_lcm.out;
  fs::remove(foreign);

  // A well-formed log (written by liblcm) of a rig's status only: no relay test.
  const std::string statuses = temp_path("status-only.lcmlog");
  {
    lcm::LogFile log(statuses, "w");
    ASSERT_TRUE(log.good());
    plant_status_t s{};
    s.preset = "seed1-first-order";
    s.injected_faults = "";
    s.trip_cause = "";
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(s.getEncodedSize()));
    s.encode(buf.data(), 0, static_cast<int>(buf.size()));
    for (int i = 0; i < 3; ++i) {
      lcm::LogEvent e;
      e.eventnum = i;
      e.timestamp = 1000 * i;
      e.channel = "RIG.bench.PLANT_STATUS";
      e.datalen = static_cast<std::int32_t>(buf.size());
      e.data = buf.data();
      ASSERT_EQ(log.writeEvent(&e), 0);
    }
  }
  const command_result relayless = run({kRig, "analyze", statuses}, true);
  EXPECT_EQ(relayless.exit_code, 2) << relayless.out;
  EXPECT_NE(relayless.out.find("'" + statuses + "': no relay test in the log (3 events on RIG.bench.PLANT_STATUS)"),
            std::string::npos)
      << relayless.out;
  fs::remove(statuses);
}

// rig accept records too; its log (steps, no relay test) is readable by liblcm
// and is not taken for a campaign's.
TEST(RecordingOverBus, AcceptRunRecordsItsCasesAndAnalyzeSaysItHasNoRelayTest) {
  const std::string log = temp_path("accept.lcmlog");
  const command_result r = run({kRig, "accept", kDemoSuite, "--spawn-local", "--json", "--lcm-url",
                                testing::test_lcm_url(), "--record-log", log},
                               false, 120s);
  ASSERT_EQ(r.exit_code, 1) << r.out.substr(0, 2000);  // the demo suite's mistuned case fails
  const json report = parse_json(r);
  ASSERT_TRUE(report.contains("recording")) << report.dump();
  EXPECT_EQ(report["recording"]["capped"], false);
  const std::vector<lcm::LogEvent> events = read_with_logfile(log);
  EXPECT_EQ(static_cast<std::int64_t>(events.size()), report["recording"]["messages"].get<std::int64_t>());
  int records = 0, scenarios = 0;
  for (const auto& e : events) {
    records += e.channel.find(".RECORD") != std::string::npos;
    scenarios += e.channel.find(".SCENARIO") != std::string::npos;
  }
  EXPECT_GT(records, 0);
  EXPECT_GE(scenarios, 4);  // a scenario (with its faults) per case
  const command_result analysed = run({kRig, "analyze", log}, true);
  EXPECT_EQ(analysed.exit_code, 2) << analysed.out;
  EXPECT_NE(analysed.out.find("'" + log + "': no relay test in the log"), std::string::npos) << analysed.out;
  fs::remove(log);
}

// The size cap stops the recording (and says so) while the campaign goes on;
// a directory keeps the newest N logs.
TEST(RecordingOverBus, CapStopsTheRecordingNotTheRunAndTheDirectoryKeepsTheNewest) {
  const std::string dir = temp_path("logs");
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir + "/notes.txt") << "not a log: never removed\n";
  // One short campaign (one delay, no validation) per run: 3 runs, keep 2.
  std::vector<json> outs;
  for (int i = 0; i < 3; ++i) {
    std::vector<std::string> argv{kRig, "tune", "--request", kSeed1Table1, "--spawn-local", "--delays", "1",
                                  "--no-validate", "--lcm-url", testing::test_lcm_url(), "--record-log-dir", dir,
                                  "--record-log-keep", "2"};
    if (i == 2) argv.insert(argv.end(), {"--record-log-max-mb", "0.02"});  // 20 KiB: a few hundred messages
    const command_result r = run(argv, false, 120s);
    ASSERT_EQ(r.exit_code, 0) << r.out.substr(0, 2000);
    outs.push_back(parse_json(r));
    ASSERT_EQ(outs.back()["status"], "finished");  // the cap does not stop the campaign
  }
  std::set<std::string> logs;
  for (const auto& e : fs::directory_iterator(dir)) logs.insert(e.path().string());
  EXPECT_EQ(logs.size(), 3u);  // the two newest logs and the notes
  EXPECT_TRUE(logs.count(dir + "/notes.txt"));
  EXPECT_FALSE(logs.count(outs[0]["recording"]["file"].get<std::string>()));
  EXPECT_TRUE(logs.count(outs[1]["recording"]["file"].get<std::string>()));
  EXPECT_TRUE(logs.count(outs[2]["recording"]["file"].get<std::string>()));
  EXPECT_EQ(outs[1]["recording"]["capped"], false);
  const json& capped = outs[2]["recording"];
  EXPECT_EQ(capped["capped"], true);
  EXPECT_GT(capped["messages"].get<int>(), 0);
  EXPECT_LE(capped["bytes"].get<std::int64_t>(), static_cast<std::int64_t>(0.02 * 1024 * 1024));
  EXPECT_EQ(capped["bytes"].get<std::int64_t>(), file_size(capped["file"]));
  EXPECT_NE(capped["note"].get<std::string>().find("stopped at its cap"), std::string::npos);
  // Cut at an event's end: liblcm reads every event written.
  EXPECT_EQ(static_cast<std::int64_t>(read_with_logfile(capped["file"]).size()), capped["messages"].get<std::int64_t>());
  fs::remove_all(dir);
}

// Bad recording flags: exit 2 naming the flag, before anything starts.
TEST(RecordingOverBus, BadRecordingFlagsAreRefusedNamingTheFlag) {
  struct bad {
    std::vector<std::string> args;
    std::string says;
  };
  const std::string url = testing::test_lcm_url();
  const std::vector<bad> cases{
      {{"tune", "--request", kSeed1Table1, "--in-process", "--record-log", "x.lcmlog"}, "--record-log: records the bus"},
      {{"tune", "--request", kSeed1Table1, "--spawn-local", "--record-log", "a", "--record-log-dir", "b"},
       "--record-log: expected either"},
      {{"tune", "--request", kSeed1Table1, "--spawn-local", "--record-log", "a", "--record-log-max-mb", "0"},
       "--record-log-max-mb: expected a size in (0, 1e6] MiB, got 0"},
      {{"tune", "--request", kSeed1Table1, "--spawn-local", "--record-log-dir", "d", "--record-log-keep", "0"},
       "--record-log-keep: expected a count of logs in [1, 100000], got 0"},
      {{"tune", "--request", kSeed1Table1, "--spawn-local", "--lcm-url", url, "--record-log",
        "/nonexistent-dir/x.lcmlog"},
       "--record-log: cannot write '/nonexistent-dir/x.lcmlog'"},
      {{"accept", kDemoSuite, "--in-process", "--record-log", "x.lcmlog"}, "--record-log: records the bus"},
      {{"accept", kDemoSuite, "--spawn-local", "--record-log-dir", "d", "--record-log-max-mb", "-1"},
       "--record-log-max-mb: expected a size"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> argv{kRig};
    argv.insert(argv.end(), c.args.begin(), c.args.end());
    const command_result r = run(argv, true, 60s);
    EXPECT_EQ(r.exit_code, 2) << c.says << "\n" << r.out;
    EXPECT_NE(r.out.find(c.says), std::string::npos) << r.out;
  }
}

}  // namespace
}  // namespace relayrig
