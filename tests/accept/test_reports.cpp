// Judging a measurement, the JUnit file and the history of a suite across
// firmware ids: pure functions over results (the over-bus tests run them on real ones).
#include <gtest/gtest.h>

#include "rig/accept/history.hpp"
#include "rig/accept/junit.hpp"
#include "rig/accept/runner.hpp"

namespace relayrig::rig::accept {
namespace {

using json = nlohmann::json;

TEST(Judge, EachFailureNamesCriterionMeasuredValueAndLimit) {
  expectation e;
  e.overshoot_pct_max = 25;
  e.settling_time_s_max = 0.005;
  e.steady_error_max = 0.02;
  measurement m;
  m.overshoot_pct = 63.2;
  m.settling_time_s = 0.004;
  m.steady_error = 0.01;
  EXPECT_EQ(judge(e, m), std::vector<std::string>{"overshoot 63.2 % > 25 %"});
  m.overshoot_pct = 3.0;
  EXPECT_TRUE(judge(e, m).empty());
  m.settling_time_s.reset();  // still outside the band at the end
  ASSERT_EQ(judge(e, m).size(), 1u);
  EXPECT_EQ(judge(e, m)[0], "settling time never (still outside the 2 % band at the end), limit 0.005 s");
}

TEST(Judge, ATripIsJudgedAlone) {
  expectation none;
  none.overshoot_pct_max = 25;
  measurement tripped;
  tripped.trip = trip_kind::over_current;
  tripped.trip_time_s = 0.0021;
  tripped.overshoot_pct = 90;
  EXPECT_EQ(judge(none, tripped), std::vector<std::string>{"trip over_current at 0.0021 s, expected none"});
  expectation oc;
  oc.trip = trip_kind::over_current;
  oc.trip_within_s = 0.01;
  EXPECT_TRUE(judge(oc, tripped).empty());  // the figures before the trip are not judged
  tripped.trip_time_s = 0.0123;
  EXPECT_EQ(judge(oc, tripped), std::vector<std::string>{"trip time 0.0123 s > 0.01 s"});
  measurement untripped;
  untripped.overshoot_pct = 1;
  EXPECT_EQ(judge(oc, untripped), std::vector<std::string>{"trip none, expected over_current"});
  tripped.trip = trip_kind::watchdog;
  EXPECT_EQ(judge(oc, tripped)[0].rfind("trip watchdog at 0.0123 s, expected over_current", 0), 0u);
}

TEST(Measurement, ItsJsonFormRoundTrips) {
  measurement m;
  m.overshoot_pct = 4.5;
  m.rise_time_s = 0.0008;
  m.trip = trip_kind::watchdog;
  m.trip_time_s = 0.05;
  m.trip_cause = "watchdog: controller silent at step 9 (t = 0.000720 s)";
  m.bandwidth_hz = 440;
  const json j = m.to_json();
  EXPECT_TRUE(j.at("settling_time_s").is_null());
  EXPECT_EQ(measurement::from_json(j).to_json(), j);
}

suite_run sample_run() {
  suite_run run;
  run.suite = "s<&>";
  run.duration_s = 1.5;
  case_result a;
  a.name = "passes";
  a.loop = "current_d";
  a.status = "passed";
  a.firmware_id = "fw-1";
  case_result b = a;
  b.index = 1;
  b.name = "fails";
  b.status = "failed";
  b.reason = "overshoot 63.2 % > 25 %";
  case_result c = a;
  c.index = 2;
  c.name = "errs";
  c.status = "error";
  c.reason = "controller: no ctrl_ack_t \"x\" <y>";
  run.cases = {a, b, c};
  return run;
}

TEST(Junit, CountsMatchTheCasesAndTheReasonIsTheFailuresMessage) {
  const std::string x = junit_xml(sample_run(), {"host", "2026-01-01T00:00:00Z", "1/2"});
  EXPECT_NE(x.find("<testsuites name=\"s&lt;&amp;&gt;\" tests=\"3\" failures=\"1\" errors=\"1\" skipped=\"0\""), std::string::npos) << x;
  EXPECT_NE(x.find("<failure message=\"overshoot 63.2 % &gt; 25 %\" type=\"criterion\">"), std::string::npos) << x;
  EXPECT_NE(x.find("<error message=\"controller: no ctrl_ack_t &quot;x&quot; &lt;y&gt;\" type=\"rig\">"), std::string::npos) << x;
  EXPECT_NE(x.find("<property name=\"shard\" value=\"1/2\"/>"), std::string::npos);
  std::size_t cases = 0;
  for (auto at = x.find("<testcase "); at != std::string::npos; at = x.find("<testcase ", at + 1)) ++cases;
  EXPECT_EQ(cases, 3u);
}

TEST(Junit, EscapingLeavesNoMarkupAndNoIllegalCharacter) {
  EXPECT_EQ(xml_escape("a<b>&\"'"), "a&lt;b&gt;&amp;&quot;&apos;");
  EXPECT_EQ(xml_escape(std::string("x\x01y\tz\n", 6)), "x\xEF\xBF\xBDy\tz\n");
}

json result(const std::string& fw, const std::string& name, const std::string& status, double overshoot,
            const std::string& reason = "") {
  measurement m;
  m.overshoot_pct = overshoot;
  return {{"firmware_id", fw}, {"case", name}, {"loop", "current_d"}, {"status", status},
          {"reason", reason},  {"utc", "2026-01-01T00:00:00Z"},      {"measured", m.to_json()}};
}

TEST(History, TwoFirmwareIdsSideBySideWithTheRegressedMetric) {
  const json results = {result("good", "d", "passed", 3.0), result("good", "q", "passed", 2.0),
                        result("bad", "d", "failed", 63.2, "overshoot 63.2 % > 25 %"), result("bad", "q", "passed", 2.0)};
  const json h = history_json("s", results);
  ASSERT_EQ(h["firmware_ids"].size(), 2u);
  EXPECT_EQ(h["firmware_ids"][0]["firmware_id"], "good");  // in the order first seen
  ASSERT_EQ(h["regressions"].size(), 1u);
  const json& r = h["regressions"][0];
  EXPECT_EQ(r["case"], "d");
  EXPECT_EQ(r["from"], "good");
  EXPECT_EQ(r["to"], "bad");
  EXPECT_EQ(r["metrics"]["overshoot_pct"], json({3.0, 63.2}));
  const std::string text = history_text(h);
  EXPECT_NE(text.find("[1] good"), std::string::npos) << text;
  EXPECT_NE(text.find("63.2"), std::string::npos) << text;
  EXPECT_NE(text.find("d: passed on good, failed on bad: overshoot 63.2 % > 25 %"), std::string::npos) << text;
}

TEST(History, TheLatestResultOfACaseUnderAFirmwareIdCounts) {
  const json results = {result("fw", "d", "failed", 40.0, "overshoot 40 % > 25 %"), result("fw", "d", "passed", 3.0)};
  const json h = history_json("s", results);
  EXPECT_EQ(h["cases"][0]["by_firmware"]["fw"]["status"], "passed");
  EXPECT_EQ(h["firmware_ids"][0]["results"], 2);
  EXPECT_TRUE(h["regressions"].empty());
}

}  // namespace
}  // namespace relayrig::rig::accept
