// The JSON the dashboard reads against its description in docs/web.md: the tables
// are parsed from the document itself, and every producer of dashboard/frames.hpp is
// checked against them, with the loop names and units of the code (the campaign's
// request, the firmware's loop codes). A running back end is checked in
// test_web_contract_over_bus.cpp.
#include <gtest/gtest.h>

#include <complex>
#include <map>
#include <numbers>
#include <set>

#include "dashboard/design_view.hpp"
#include "dashboard/frames.hpp"
#include "dashboard/history_view.hpp"
#include "dashboard/region_view.hpp"
#include "tuner/delay_roots.hpp"
#include "tuner/stability_region.hpp"
#include "tuner/nyquist_design.hpp"
#include "realtime/clock.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "rig/campaign.hpp"
#include "store/run_store.hpp"
#include "web/server.hpp"
#include "web_contract.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using test::web_contract;

const web_contract& contract() {
  static const web_contract c = web_contract::parse_file(RELAYRIG_WEB_DOC);
  return c;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

#define EXPECT_CONFORMS(value, shape)                                                            \
  do {                                                                                           \
    const auto problems_ = contract().check((value), (shape));                                   \
    EXPECT_TRUE(problems_.empty()) << joined(problems_) << (value).dump().substr(0, 1500);       \
  } while (0)

test_record_t record(std::int32_t count) {
  test_record_t r{};
  r.request_id = 7;
  r.first_step = 640;
  r.count = count;
  r.sample_time_s = 80e-6;
  for (int i = 0; i < count; ++i) {
    r.relay_output[i] = i % 2 ? 5.0 : -5.0;
    r.relay_input[i] = 0.01 * i;
    r.loop_input[i] = r.relay_output[i];
    r.loop_output[i] = 0.02 * i;
  }
  return r;
}

// A broadcast frame as the back end sends it: stamped with seq and t_wall_us.
json broadcast(json frame) { return frames::broadcast_stamper::stamp(std::move(frame), 1); }

tuning_event_t event_of(const std::string& kind, int point, const std::string& payload) {
  tuning_event_t e{};
  e.campaign_id = "c-1a2b";
  e.point_index = point;
  e.kind = kind;
  e.payload_json = payload;
  return e;
}

// A point as rig/campaign.cpp stores it: identified, two designs (one unreachable), curves.
json identified_point(int index) {
  const json nyq{{"magnitude", 0.42}, {"phase", -2.1}};
  const json design{{"phase_margin_deg", 60.0},
                    {"kp", 1.2},
                    {"ki", 900.0},
                    {"ti", 1.3e-3},
                    {"achieved_phase_margin_deg", 59.8},
                    {"bandwidth_hz", 310.0},
                    {"predicted", {{"stable", true}, {"overshoot_pct", 9.0}, {"rise_time_s", 4e-4}, {"settling_time_s", nullptr}}},
                    {"validation",
                     {{"overshoot_pct", 9.5}, {"rise_time_s", 4.1e-4}, {"settling_time_s", 1.2e-3}, {"final_error", 1e-4},
                      {"iae", 2e-4}, {"ise", 1e-7}}}};
  return {{"index", index},
          {"delay_samples", 3},
          {"filter_tc_s", 80e-6 / 0.3},
          {"sample_time_s", 80e-6},
          {"experiment_retries", 0},
          {"omega_rad_s", 3272.5},
          {"period_samples", 24.0},
          {"amplitude", 0.09},
          {"df", nyq},
          {"fourier", nyq},
          {"truth", nyq},
          {"quality",
           {{"clean_cycles", 20}, {"period_spread_rel", 0.0}, {"fourier_spread_rel", 1e-6}, {"output_first_harmonic_share", 0.97}}},
          {"designs", json::array({design, {{"phase_margin_deg", 89.0}, {"status", "margin unreachable: ..."}}})},
          {"phase_margin_deg", 60.0},
          {"kp", 1.2},
          {"ki", 900.0},
          {"ti", 1.3e-3},
          {"achieved_phase_margin_deg", 59.8},
          {"bandwidth_hz", 310.0},
          {"overshoot_pct", 9.5},
          {"status", "identified"},
          {"bode", {{"freq_hz", {10.0, 100.0}}, {"mag_db", {20.0, 0.0}}, {"phase_deg", {-95.0, -120.0}}, {"of", "open loop C P, ground truth"}}},
          {"step", {{"t_s", {0.0, 8e-5}}, {"y", {0.0, 0.3}}, {"of", "unit reference step, ground truth"}}}};
}

TEST(WebContract, TheDocumentsTablesAreWellFormed) {
  const auto& c = contract();
  for (const char* shape : {"rest/health", "rest/error", "rest/rigs", "rest/runs", "rest/run", "rest/campaign_accepted",
                            "ws/hello", "ws/rigs", "ws/status", "ws/scope", "ws/event", "ws/pong", "ws/error", "rig",
                            "run", "point", "design", "nyquist_point", "step_figures", "rest/session", "rest/disarm",
                            "rest/audit", "audit_entry", "ws/auth"})
    EXPECT_TRUE(c.shapes.count(shape)) << shape;
  EXPECT_EQ(joined(c.doc_problems()), "");
}

TEST(WebContract, TheCheckerRefusesUndocumentedMissingAndMistypedKeys) {
  // The checker can fail: each of these breaks the ws/status table in one way.
  plant_status_t s{};
  const json good = broadcast(frames::status("bench-1", s));
  ASSERT_TRUE(contract().check(good, "ws/status").empty());
  json extra = good;
  extra["run_id"] = 3;
  EXPECT_NE(joined(contract().check(extra, "ws/status")).find("run_id: not documented"), std::string::npos);
  json missing = good;
  missing.erase("time_s");
  EXPECT_NE(joined(contract().check(missing, "ws/status")).find("time_s: required"), std::string::npos);
  json mistyped = good;
  mistyped["step"] = 1.5;
  EXPECT_NE(joined(contract().check(mistyped, "ws/status")).find("step: expected integer"), std::string::npos);
  json wrong_literal = good;
  wrong_literal["type"] = "scope";
  EXPECT_FALSE(contract().check(wrong_literal, "ws/status").empty());
  // Nested: a point of a run reply without its required index.
  json point = identified_point(0);
  point.erase("index");
  point.erase("bode");
  point.erase("step");
  EXPECT_NE(joined(contract().check(point, "point")).find("index: required"), std::string::npos);
  json bad_nyquist = identified_point(0);
  bad_nyquist["df"]["phase_deg"] = 12.0;
  EXPECT_NE(joined(contract().check(bad_nyquist, "point")).find("df.phase_deg: not documented"), std::string::npos);
}

TEST(WebContract, LoopNamesAndUnitsAreThoseOfTheCode) {
  const auto& table = contract().tables.at("loop-units");
  ASSERT_EQ(table.header, (std::vector<std::string>{"loop", "firmware code", "u", "y", "plant", "kp", "ki"}));
  const std::map<std::string, std::int8_t> codes{{"LOOP_SCALAR", ctrl_command_t::LOOP_SCALAR},
                                                 {"LOOP_CURRENT_D", ctrl_command_t::LOOP_CURRENT_D},
                                                 {"LOOP_CURRENT_Q", ctrl_command_t::LOOP_CURRENT_Q},
                                                 {"LOOP_SPEED", ctrl_command_t::LOOP_SPEED}};
  std::set<std::string> documented;
  for (const auto& row : table.rows) {
    const std::string& loop = row[0];
    documented.insert(loop);
    const loop_units* u = units_of_loop(loop);
    ASSERT_NE(u, nullptr) << loop;
    EXPECT_EQ(std::vector<std::string>({std::string(u->u), std::string(u->y), std::string(u->plant), std::string(u->kp),
                                        std::string(u->ki)}),
              std::vector<std::string>(row.begin() + 2, row.end()))
        << loop;
    ASSERT_TRUE(codes.count(row[1])) << row[1];
    EXPECT_EQ(loop_name_of_code(codes.at(row[1])), loop);
    // The campaign request takes the name (the speed loop with its inner loop's gains and operating speed).
    json request{{"rig_id", "bench-1"}, {"loop", loop}};
    if (loop == "speed") request["inner_kp"] = 1.0, request["inner_ki"] = 100.0, request["speed_rad_s"] = 50.0;
    EXPECT_EQ(rig::campaign_request::from_json(request).loop, loop);
  }
  EXPECT_EQ(documented, std::set<std::string>(std::begin(kLoopNames), std::end(kLoopNames)));
  EXPECT_EQ(documented.size(), codes.size());
  // The names the documentation once used are no loop of the code.
  for (const char* old : {"current", "d", "q"}) {
    EXPECT_EQ(units_of_loop(old), nullptr);
    EXPECT_THROW(rig::campaign_request::from_json({{"rig_id", "bench-1"}, {"loop", old}}), std::invalid_argument);
  }
  // The loop keys of the tables offer exactly these names.
  for (const auto& [shape, path] : {std::pair{"run", "loop"}, std::pair{"ws/scope", "loop"}}) {
    std::set<std::string> names;
    for (const auto& t : contract().key(shape, path)->types)
      if (t.front() == '"') names.insert(t.substr(1, t.size() - 2));
    EXPECT_EQ(names, documented) << shape;
  }
}

TEST(WebContract, EveryWsFrameOfTheProducerConforms) {
  EXPECT_CONFORMS(frames::hello("relayrig 0.1.0"), "ws/hello");
  EXPECT_CONFORMS(broadcast(frames::rigs({})), "ws/rigs");
  EXPECT_CONFORMS(broadcast(frames::rigs({{"bench-1", "plantsim", 1, true, "hil-01", 4211, "lockstep", 0.4,
                                 rig_seen::plant_facts{"ema-pmsm-10pp", "pmsm", 270.0}},
                                {"bench-1", "ctrl", 2, false, "hil-01", 4215, "relay_test", 7.9, {}}})),
                  "ws/rigs");
  plant_status_t s{};
  s.preset = "seed1-first-order";
  s.trip_cause = "over-current 31 A";
  s.fault_flags = 1;
  EXPECT_CONFORMS(broadcast(frames::status("bench-1", s)), "ws/status");
  for (const std::string_view loop : kLoopNames)
    EXPECT_CONFORMS(broadcast(frames::scope("bench-1", record(64), loop)), "ws/scope");
  EXPECT_CONFORMS(broadcast(frames::scope("bench-1", record(1), "")), "ws/scope");  // the command was not heard
  EXPECT_THROW(frames::scope("bench-1", record(0), "scalar"), std::invalid_argument);
  EXPECT_THROW(frames::scope("bench-1", record(65), "scalar"), std::invalid_argument);
  EXPECT_CONFORMS(broadcast(frames::event(event_of("experiment_started", 0, R"({"delay_samples":3})"), 12)), "ws/event");
  EXPECT_CONFORMS(broadcast(frames::event(event_of("campaign_started", -1, "{}"), std::nullopt)), "ws/event");
  EXPECT_CONFORMS(broadcast(frames::event(event_of("error", -1, "not json"), std::nullopt)), "ws/event");
  EXPECT_CONFORMS(broadcast(frames::event(event_of("error", -1, "[1, 2]"), std::nullopt)), "ws/event");
  EXPECT_CONFORMS(frames::ws_error("type: expected \"ping\", got \"x\""), "ws/error");
}

TEST(WebContract, BroadcastFramesAreNumberedInTheOrderTheyGoOutAndStampedWithTheWallClock) {
  // Without the stamp a broadcast frame is not what the document promises.
  const json bare = frames::status("bench-1", plant_status_t{});
  EXPECT_NE(joined(contract().check(bare, "ws/status")).find("seq: required"), std::string::npos);
  EXPECT_NE(joined(contract().check(bare, "ws/status")).find("t_wall_us: required"), std::string::npos);
  frames::broadcast_stamper stamper;
  std::vector<json> sent;
  const auto before_us = realtime::wall_utime();
  for (int i = 0; i < 3; ++i)
    EXPECT_EQ(stamper.broadcast(frames::rigs({}), [&](const std::string& text) { sent.push_back(json::parse(text)); }),
              static_cast<std::uint64_t>(i + 1));
  const auto after_us = realtime::wall_utime();
  ASSERT_EQ(sent.size(), 3u);
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_EQ(sent[i]["seq"], i + 1);
    EXPECT_GE(sent[i]["t_wall_us"].get<std::int64_t>(), before_us);
    EXPECT_LE(sent[i]["t_wall_us"].get<std::int64_t>(), after_us);
    EXPECT_CONFORMS(sent[i], "ws/rigs");
  }
}

TEST(WebContract, ScopeFramesCarryTheUnitsOfTheirLoopPerChannelAndTheSampleTime) {
  for (const auto& row : contract().tables.at("loop-units").rows) {
    const json f = frames::scope("bench-1", record(10), row[0]);
    EXPECT_EQ(f["loop"], row[0]);
    EXPECT_EQ(f["units"], (json{{"relay_output", row[2]}, {"relay_input", row[3]}, {"loop_input", row[2]}, {"loop_output", row[3]}}))
        << row[0];
    EXPECT_DOUBLE_EQ(f["sample_time_s"].get<double>(), 80e-6);
    EXPECT_EQ(f["channels"]["loop_output"].size(), 10u);
    EXPECT_DOUBLE_EQ(f["channels"]["loop_output"][9].get<double>(), 0.18);
  }
  const json unknown = frames::scope("bench-1", record(10), "");
  EXPECT_TRUE(unknown["loop"].is_null());
  EXPECT_TRUE(unknown["units"].is_null());
}

TEST(WebContract, EventsNameTheirRunAndTheCampaignLevelHasNoPointIndex) {
  const json e = frames::event(event_of("validation_result", 2, R"({"kp":1.5})"), 12);
  EXPECT_EQ(e["run_id"], 12);
  EXPECT_EQ(e["campaign_id"], "c-1a2b");
  EXPECT_EQ(e["point_index"], 2);
  EXPECT_EQ(e["payload"]["kp"], 1.5);
  const json c = frames::event(event_of("campaign_finished", -1, "{}"), std::nullopt);
  EXPECT_TRUE(c["run_id"].is_null());
  EXPECT_TRUE(c["point_index"].is_null());
  EXPECT_EQ(frames::event(event_of("error", -1, "oops"), std::nullopt)["payload"], (json{{"unparsed", "oops"}}));
}

TEST(WebContract, EveryRestReplyOfTheProducerConforms) {
  EXPECT_CONFORMS(frames::health("relayrig 0.1.0", 1), "rest/health");
  EXPECT_CONFORMS(frames::rigs_reply({{"bench-1", "ctrl", 1, true, "hil-01", 4215, "disabled", 0.2, {}}}), "rest/rigs");
  EXPECT_CONFORMS(frames::campaign_accepted("c-1a2b", "bench-1"), "rest/campaign_accepted");
  EXPECT_CONFORMS(frames::disarm_reply({"bench-1", 77, true, 123456, "c-1a2b", true}), "rest/disarm");
  EXPECT_CONFORMS(frames::disarm_reply({"bench-1", 78, false, std::nullopt, "", false}), "rest/disarm");
  EXPECT_CONFORMS(json::parse(web::json_error("limit: expected an integer in [1, 1000], got '0'")), "rest/error");

  // Through a real store: a running run without points, a finished one with an
  // identified and an unidentified point, a failed one.
  store::run_store store(":memory:");
  const json request = rig::campaign_request::from_json({{"rig_id", "bench-1"}}).to_json();
  const auto running = store.begin_run({"c-1", "bench-1", "current_q", "ema-pmsm-10pp", request});
  const auto finished = store.begin_run({"c-2", "bench-1", "scalar", "seed1-first-order", request});
  store.add_point(finished, 0, identified_point(0));
  store.add_point(finished, 1,
                  {{"index", 1}, {"delay_samples", 9}, {"filter_tc_s", 2.7e-4}, {"sample_time_s", 8e-5},
                   {"experiment_retries", 2}, {"status", "not identified: relay did not settle"}});
  store.finish_run(finished, "finished", {{"status", "finished"}, {"error", ""}, {"truth_nyquist", {{0.5, -0.1}, {0.2, -0.3}}}});
  const auto failed = store.begin_run({"c-3", "bench-1", "speed", "ema-pmsm-10pp", request});
  store.finish_run(failed, "failed", {{"status", "failed"}, {"error", "plant: no answer"}, {"truth_nyquist", nullptr}});
  EXPECT_CONFORMS(frames::runs_reply(store.list_runs()), "rest/runs");
  store.add_audit({"2025-01-01T00:00:00Z", "t-1a2b3c4d", "viewer", "127.0.0.1", "POST", "/api/rigs/bench-1/disarm", 200});
  store.add_audit({"2025-01-01T00:00:01Z", "", "none", "10.0.0.9", "WS", "/ws", 401});
  const json audit = frames::audit_reply(store.list_audit());
  EXPECT_CONFORMS(audit, "rest/audit");
  ASSERT_EQ(audit["audit"].size(), 2u);
  EXPECT_TRUE(audit["audit"][0]["token_id"].is_null());  // newest first
  EXPECT_EQ(audit["audit"][1]["token_id"], "t-1a2b3c4d");
  for (const auto id : {running, finished, failed}) EXPECT_CONFORMS(run_view(*store.run_details(id)), "rest/run");
  EXPECT_CONFORMS(frames::stop_reply({"c-1a2b", "bench-1", "stopped from the dashboard by t-1a2b3c4d", true}), "rest/stop");

  // The regression trend: a suite on two firmware ids, the second failing a case.
  for (const char* fw : {"fw-1", "fw-2"}) {
    const auto a = store.begin_acceptance("ema-current-loops", fw, json::object());
    store.add_acceptance_result(a, {0, "current_d step", "current_d", "bench-1", fw, "2026-01-01T00:00:00Z",
                                    std::string(fw) == "fw-2" ? "failed" : "passed", "", {{"overshoot_pct", 9.0}}});
    store.finish_acceptance(a, "passed", json::object());
  }
  auto get = [](const std::string& path) {
    web::http_request r;
    r.method = "GET";
    r.path = path;
    return r;
  };
  const auto suites = history_route(store, get("/api/history"));
  EXPECT_EQ(suites.status, 200);
  EXPECT_CONFORMS(json::parse(suites.body), "rest/suites");
  EXPECT_EQ(json::parse(suites.body)["suites"], (json{"ema-current-loops"}));
  const auto history = history_route(store, get("/api/history/ema-current-loops"));
  ASSERT_EQ(history.status, 200) << history.body;
  EXPECT_CONFORMS(json::parse(history.body), "rest/history");
  EXPECT_EQ(json::parse(history.body)["regressions"].size(), 1u);
  EXPECT_EQ(history_route(store, get("/api/history/no-such-suite")).status, 404);
}

TEST(WebContract, RunReplyLiftsThePlotsOutOfThePointsAndNamesTheUnits) {
  store::run_store store(":memory:");
  const auto id = store.begin_run({"c-2", "bench-1", "speed", "ema-pmsm-10pp", json::object()});
  json second = identified_point(1);
  second["bode"]["freq_hz"] = {1.0};
  store.add_point(id, 0, identified_point(0));
  store.add_point(id, 1, second);
  store.finish_run(id, "finished", {{"status", "finished"}, {"error", ""}, {"truth_nyquist", {{0.5, -0.1}}}});
  const json r = frames::run_reply(*store.run_details(id));
  EXPECT_EQ(r["bode"], identified_point(0)["bode"]);  // the first point's
  EXPECT_EQ(r["step"], identified_point(0)["step"]);
  for (const auto& p : r["points"]) EXPECT_FALSE(p.contains("bode") || p.contains("step"));
  EXPECT_EQ(r["truth_nyquist"], (json{{0.5, -0.1}}));
  EXPECT_FALSE(r["summary"].contains("truth_nyquist"));
  EXPECT_EQ(r["units"], (json{{"u", "A"}, {"y", "rad/s"}, {"plant", "(rad/s)/A"}, {"kp", "A·s/rad"}, {"ki", "A/rad"}}));
}

// A finished current_d run of two identified points of the known plant
// M = k e^{-Ls}/(s + p) (k = 500 A/V rad/s, p = 250 rad/s, L = 200 us, T_s = 80 us),
// designed for 60 and 45 deg at each (seed 1 eqs. 16-17), an unreachable 89 deg,
// each point's first design stepped on the rig by 2 A.
struct known_plant {
  static constexpr double k = 500.0, p = 250.0, dead_time_s = 200e-6, ts = 80e-6, step_a = 2.0;
  static constexpr double omegas[2] = {1000.0, 2500.0};  // plant phases -88 and -113 deg: both margins reachable
  static std::complex<double> at(double w) {
    return k * std::exp(std::complex<double>(0, -w * dead_time_s)) / std::complex<double>(p, w);
  }
};

std::int64_t store_known_plant_run(store::run_store& store, const std::string& campaign_id = "c-9") {
  const double ts = known_plant::ts, step_a = known_plant::step_a;
  const auto id = store.begin_run({campaign_id, "bench-1", "current_d", "ema-pmsm-10pp", json::object()});
  for (int i = 0; i < 2; ++i) {
    const double w = known_plant::omegas[i];
    const auto g = known_plant::at(w);
    const json nyq{{"magnitude", std::abs(g)}, {"phase", std::arg(g)}};
    json designs = json::array();
    for (const double pm : {60.0, 45.0}) {
      const auto d = tuner::design_pi_from_point({w, std::abs(g), std::arg(g)}, pm * std::numbers::pi / 180.0);
      EXPECT_TRUE(d.reachable);
      designs.push_back({{"phase_margin_deg", pm}, {"kp", d.gains.kp}, {"ki", d.gains.ki}, {"ti", d.gains.ti_s}});
    }
    designs.push_back({{"phase_margin_deg", 89.0}, {"status", "margin unreachable: ..."}});
    designs[0]["validation"] = {{"overshoot_pct", 12.0}, {"rise_time_s", 2e-4}, {"settling_time_s", 1e-3},
                                {"final_error", 0.0}, {"iae", 1e-4}, {"ise", 1e-6}, {"step_amplitude", step_a}};
    store.add_point(id, i, {{"index", i}, {"delay_samples", 2 * i}, {"filter_tc_s", 2.7e-4}, {"sample_time_s", ts},
                            {"experiment_retries", 0}, {"omega_rad_s", w}, {"period_samples", 2 * 3.14159 / (w * ts)},
                            {"amplitude", 0.1}, {"df", nyq}, {"fourier", nyq}, {"truth", nyq}, {"status", "identified"},
                            {"designs", designs}});
    store.add_record(id, i * 100 + 0, "step", {{"sample_time_s", ts}, {"loop_output", {0.0, 1.0, 2.2, 2.0}}, {"loop_input", json::array()}});
  }
  store.finish_run(id, "finished", {{"status", "finished"}, {"error", ""}, {"truth_nyquist", nullptr}});
  return id;
}

// A design's curves are on the model the run's campaign fitted: points of a known
// plant M = k e^{-Ls}/(s + p) are fitted back to it (R = p/k and L = 1/k for a
// current loop), each design's phase margin on it is its target at the point's
// frequency (the design put C M(jw) on the unit circle at -180 deg + phi_m, seed 1
// eqs. 16-17), and the measured step is the record's output over the step applied.
TEST(WebContract, ADesignIsDrawnOnTheFittedModelWithItsMarginAtTheTargetAndTheMeasuredStep) {
  const double k = known_plant::k, p = known_plant::p, dead_time_s = known_plant::dead_time_s, ts = known_plant::ts;
  const auto& omegas = known_plant::omegas;
  store::run_store store(":memory:");
  const auto id = store_known_plant_run(store);
  const json details = *store.run_details(id);

  const json view = run_view(details);
  EXPECT_CONFORMS(view, "rest/run");
  // Exact data of the model's form: the fit recovers it (Levenberg-Marquardt to rounding, 1e-6 relative is loose).
  EXPECT_NEAR(view["model"]["k"].get<double>(), k, 1e-6 * k);
  EXPECT_NEAR(view["model"]["p_rad_s"].get<double>(), p, 1e-6 * p);
  EXPECT_NEAR(view["model"]["dead_time_s"].get<double>(), dead_time_s, 1e-6 * dead_time_s);
  EXPECT_NEAR(view["model"]["resistance_ohm"].get<double>(), p / k, 1e-6);
  EXPECT_NEAR(view["model"]["inductance_h"].get<double>(), 1.0 / k, 1e-9);
  // The default rule (fastest measured step within 10 % overshoot): the two measured steps overshoot 12 %.
  EXPECT_TRUE(view["recommendation"]["point_index"].is_null()) << view["recommendation"].dump();
  EXPECT_FALSE(view["recommendation"]["reason"].get<std::string>().empty());

  for (int i = 0; i < 2; ++i) {
    for (int d = 0; d < 2; ++d) {
      const json v = design_view(details, i, d, d == 0 ? store.record(id, i * 100, "step") : std::nullopt);
      EXPECT_CONFORMS(v, "rest/design");
      // compute_margins refines the crossover by bisection: far below 0.01 deg and 0.01 % here.
      EXPECT_NEAR(v["model_margins"]["phase_margin_deg"].get<double>(), d == 0 ? 60.0 : 45.0, 0.01) << i << "/" << d;
      EXPECT_NEAR(v["model_margins"]["crossover_hz"].get<double>(), omegas[i] / (2 * std::numbers::pi), 1e-4 * omegas[i]);
      EXPECT_TRUE(v["model_margins"]["stable"].get<bool>());
      EXPECT_GT(v["model_bode"]["freq_hz"].size(), 10u);
      EXPECT_GT(v["model_step"]["t_s"].size(), 10u);
      EXPECT_TRUE(v["truth_bode"].is_null());  // this run kept no true curves
      if (d == 0) {
        EXPECT_EQ(v["measured_step"]["y"], (json{0.0, 0.5, 1.1, 1.0}));
        EXPECT_EQ(v["measured_step"]["t_s"], (json{0.0, ts, 2 * ts, 3 * ts}));
      } else {
        EXPECT_TRUE(v["measured_step"].is_null());
      }
    }
  }
  EXPECT_EQ(validation_record_index(details, 1, 0), 100);
  EXPECT_EQ(validation_record_index(details, 1, 1), std::nullopt);  // not validated
  EXPECT_THROW(design_view(details, 7, 0, std::nullopt), std::out_of_range);
  EXPECT_THROW(design_view(details, 0, 3, std::nullopt), std::out_of_range);
  EXPECT_THROW(design_view(details, 0, 2, std::nullopt), std::invalid_argument);  // the unreachable margin

  // The routes: the design, its firmware form (as rig export-gains writes it), and bad paths named.
  auto get = [&](const std::string& path, std::map<std::string, std::string> query = {}) {
    web::http_request r;
    r.method = "GET";
    r.path = path;
    r.query = std::move(query);
    return run_route(store, r);
  };
  const std::string base = "/api/runs/" + std::to_string(id) + "/designs/1/0";
  EXPECT_EQ(get(base).status, 200);
  const auto gains = get(base + "/gains");
  ASSERT_EQ(gains.status, 200) << gains.body;
  EXPECT_EQ(json::parse(gains.body)["kp"]["value"], details["points"][1]["designs"][0]["kp"]);
  EXPECT_EQ(json::parse(gains.body)["kp"]["unit"], "V/A");
  const auto header = get(base + "/gains", {{"format", "c-header"}});
  ASSERT_EQ(header.status, 200) << header.body;
  EXPECT_EQ(header.content_type, "text/x-c; charset=utf-8");
  EXPECT_NE(header.body.find("#define RELAYRIG_CURRENT_D_KP " + details["points"][1]["designs"][0]["kp"].dump()), std::string::npos)
      << header.body;
  EXPECT_EQ(get(base + "/gains", {{"format", "yaml"}}).status, 400);
  EXPECT_EQ(get("/api/runs/" + std::to_string(id) + "/designs/1/2").status, 404);
  EXPECT_EQ(get("/api/runs/" + std::to_string(id) + "/designs/x/0").status, 400);
  EXPECT_EQ(get("/api/runs/" + std::to_string(id) + "/plots").status, 404);
}

// A cascade stage's run is recommended by its stage's own rule, kept with the
// cascade's request in the store: the same measured steps (12 % overshoot) are
// refused by the default rule (10 %) and chosen by a stage that allows 25 %.
TEST(WebContract, AStageOfACascadeIsRecommendedByItsStagesRule) {
  store::run_store store(":memory:");
  json cascade = json::parse(R"({"loop": "cascade", "rig_id": "bench-1", "preset": "ema-pmsm-10pp",
      "current": {"delays_samples": [1, 3], "phase_margins_deg": [60, 45]},
      "speed": {"delays_samples": [3], "speed_rad_s": 50, "select": {"rule": "target_bandwidth", "bandwidth_hz": 5}},
      "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 25}})");
  store.add_cascade("c-7", cascade);
  const auto stage = store_known_plant_run(store, "c-7-1");
  const auto alone = store_known_plant_run(store, "c-8-1");  // no such cascade: a run of its own
  web::http_request get{"GET", "/api/runs/" + std::to_string(stage), {}, "", "127.0.0.1"};
  const json view = json::parse(run_route(store, get).body);
  EXPECT_EQ(view["recommendation"]["rule"], (json{{"rule", "fastest_within_overshoot"}, {"max_overshoot_pct", 25.0}}));
  EXPECT_EQ(view["recommendation"]["point_index"], 0) << view["recommendation"].dump();
  EXPECT_EQ(view["recommendation"]["design_index"], 0);
  get.path = "/api/runs/" + std::to_string(alone);
  const json other = json::parse(run_route(store, get).body);
  EXPECT_EQ(other["recommendation"]["rule"]["max_overshoot_pct"], 10.0);
  EXPECT_TRUE(other["recommendation"]["point_index"].is_null());
  // The rule of each stage: the current loops' (stages 1, 2) and the speed stage's (3); a preparation step's is none of them.
  EXPECT_EQ(rig::stored_run_rule(store, {{"run", {{"campaign_id", "c-7-2"}}}, {"request", nullptr}}).max_overshoot_pct, 25.0);
  EXPECT_EQ(rig::stored_run_rule(store, {{"run", {{"campaign_id", "c-7-3"}}}, {"request", nullptr}}).rule,
            rig::selection_rule::kind::target_bandwidth);
  EXPECT_EQ(rig::stored_run_rule(store, {{"run", {{"campaign_id", "c-7-prep1"}}}, {"request", nullptr}}).max_overshoot_pct,
            10.0);
  EXPECT_EQ(rig::cascade_of_campaign(store, "c-7-3"), "c-7");
  EXPECT_EQ(rig::cascade_of_campaign(store, "c-7-prep2"), "c-7");
  EXPECT_EQ(rig::cascade_of_campaign(store, "c-7-x"), "");
  EXPECT_EQ(rig::cascade_of_campaign(store, "c-8-1"), "");
}

// The stabilising set served for a run's fitted model (D-partition, Silva, Datta
// and Bhattacharyya, "PI stabilization of first-order systems with time delay"):
// its K_p range is the closed form -p/k < K_p < sqrt(w1^2 + p^2)/k, w1 L the root in
// (pi/2, pi) of z cos z + pL sin z = 0 (the first crossing curve meets K_i = 0
// there: k K_i = w^2 cos(wL) + p w sin(wL) = 0); each design's `inside` agrees with
// the closed loop's rightmost root by the tuner's independent root finder; gains
// 5 % beyond the boundary are unstable, 5 % within it stable.
TEST(WebContract, TheRegionIsTheFittedModelsStabilisingSetWithTheDesignsPlacedInIt) {
  const double k = known_plant::k, p = known_plant::p, dead_time_s = known_plant::dead_time_s;
  store::run_store store(":memory:");
  const auto id = store_known_plant_run(store);
  json details = *store.run_details(id);
  // Newton on z cos z + pL sin z from pi/2 + pL (the root lies just above pi/2 for small pL).
  const double pl = p * dead_time_s;
  double z = std::numbers::pi / 2 + pl;
  for (int i = 0; i < 50; ++i) z -= (z * std::cos(z) + pl * std::sin(z)) / (std::cos(z) - z * std::sin(z) + pl * std::cos(z));
  const double w1 = z / dead_time_s, kp_max = std::hypot(w1, p) / k;
  // Two designs the campaign did not make: K_p beyond the range, and K_i twice the bound at K_p = 5.
  const auto model = tuner::first_order_plant{k, p, dead_time_s};
  const double ki_at_5 = *tuner::ki_upper_bound(model, 5.0);
  details["points"][0]["designs"].push_back({{"phase_margin_deg", 30.0}, {"kp", 1.1 * kp_max}, {"ki", 100.0}});
  details["points"][0]["designs"].push_back({{"phase_margin_deg", 20.0}, {"kp", 5.0}, {"ki", 2.0 * ki_at_5}});

  const json r = region_view(details);
  EXPECT_CONFORMS(r, "rest/region");
  ASSERT_TRUE(r["region"].is_object()) << r["reason"];
  EXPECT_EQ(r["reason"], "");
  // The model is fitted to exact points: k, p, L to 1e-6 relative (the fit test above), so the range too.
  EXPECT_NEAR(r["region"]["kp_min"].get<double>(), -p / k, 1e-6);
  EXPECT_NEAR(r["region"]["kp_max"].get<double>(), kp_max, 1e-5 * kp_max);
  const json& kps = r["region"]["kp"];
  const json& kis = r["region"]["ki_max"];
  ASSERT_EQ(kps.size(), kis.size());
  ASSERT_GT(kps.size(), 100u);
  EXPECT_EQ(kis.front(), 0.0);
  EXPECT_EQ(kis.back(), 0.0);
  auto rightmost = [&](double kp, double ki) {
    return tuner::rightmost_roots(tuner::pi_characteristic_equation::of(model, kp, ki), 1).front().real();
  };
  for (std::size_t i = 10; i + 10 < kps.size(); i += 30) {
    const double kp = kps[i].get<double>(), ki = kis[i].get<double>();
    EXPECT_LT(rightmost(kp, 0.95 * ki), 0.0) << "kp = " << kp;
    EXPECT_GT(rightmost(kp, 1.05 * ki), 0.0) << "kp = " << kp;
  }
  // 4 reachable designs and the 2 added, in the points' order; the unreachable 89 deg has no gains.
  ASSERT_EQ(r["designs"].size(), 6u);
  int inside = 0;
  for (const auto& d : r["designs"]) {
    const bool stable = rightmost(d["kp"].get<double>(), d["ki"].get<double>()) < 0.0;
    EXPECT_EQ(d["inside"].get<bool>(), stable) << d.dump();
    inside += stable ? 1 : 0;
  }
  EXPECT_EQ(inside, 4);  // the campaign's designs, at their 60 and 45 deg margins on this very model
  EXPECT_EQ(r["designs"][2]["design_index"], 3);
  EXPECT_TRUE(r["designs"][2]["ki_max"].is_null());  // K_p beyond the range: no K_i stabilises
  EXPECT_NEAR(r["designs"][3]["ki_max"].get<double>(), ki_at_5, 1e-9 * ki_at_5);

  // Through the route; a run without points has no model, and says so.
  web::http_request get;
  get.method = "GET";
  get.path = "/api/runs/" + std::to_string(id) + "/region";
  const auto reply = run_route(store, get);
  ASSERT_EQ(reply.status, 200) << reply.body;
  EXPECT_CONFORMS(json::parse(reply.body), "rest/region");
  EXPECT_EQ(json::parse(reply.body)["designs"].size(), 4u);
  const auto empty = store.begin_run({"c-10", "bench-1", "current_d", "ema-pmsm-10pp", json::object()});
  get.path = "/api/runs/" + std::to_string(empty) + "/region";
  const json none = json::parse(run_route(store, get).body);
  EXPECT_CONFORMS(none, "rest/region");
  EXPECT_TRUE(none["region"].is_null());
  EXPECT_NE(none["reason"].get<std::string>().find("no fitted model"), std::string::npos) << none.dump();
  get.path = "/api/runs/" + std::to_string(id) + "/regions";
  EXPECT_EQ(run_route(store, get).status, 404);
}

}  // namespace
}  // namespace relayrig::dashboard
