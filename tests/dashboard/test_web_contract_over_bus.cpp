// A running back end against docs/web.md: the dashboard's back end (in this
// process, with an in-memory store) on the real UDP multicast bus with plantsim
// (seed 1's first-order plant) and the emulated controller as separate processes;
// a campaign started over REST; every /ws frame it broadcasts and every REST reply
// checked against the document's tables (./rig.sh test runs it in a private
// network namespace).
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "dashboard/backend.hpp"
#include "realtime/clock.hpp"
#include "support/child_process.hpp"
#include "web/socket_client.hpp"
#include "web_contract.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
using test::web_contract;

backend_options loopback_options(const std::string& lcm_url) {
  backend_options o;
  o.lcm_url = lcm_url;
  o.port = 0;
  return o;
}

class RunningBackEnd : public ::testing::Test {
 protected:
  const web_contract contract = web_contract::parse_file(RELAYRIG_WEB_DOC);
  const std::string rig = relayrig::testing::unique_rig_id("webcontract");
  const std::string url = relayrig::testing::test_lcm_url();
  relayrig::testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "seed1-first-order", "--rig-id", rig,
                                          "--mode", "lockstep", "--lcm-url", url}};
  relayrig::testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url}};
  store::run_store store{":memory:"};
  backend board{loopback_options(url), store};

  // Problems of a reply or frame against its table, at most a few per shape reported.
  std::map<std::string, int> checked;
  std::vector<std::string> problems;
  void conforms(const json& value, const std::string& shape) {
    ++checked[shape];
    for (const auto& p : contract.check(value, shape))
      if (problems.size() < 20) problems.push_back(p + "  in " + value.dump().substr(0, 300));
  }
  json rest(const std::string& method, const std::string& target, int status, const std::string& shape,
            const std::string& body = "") {
    const auto r = web::test::http_exchange(board.port(), method, target, body);
    EXPECT_EQ(r.status, status) << method << " " << target << ": " << r.body;
    const json j = json::parse(r.body, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << r.body;
    conforms(j, shape);
    return j;
  }
};

TEST_F(RunningBackEnd, EveryFrameAndReplyOfACampaignOverUdpmIsTheDocumentedShape) {
  // Before the server starts: a frame stamped while the test connects and posts is read only after.
  const std::int64_t began_us = realtime::wall_utime();
  board.start();
  web::test::ws_client ws(board.port());
  ASSERT_TRUE(ws.upgraded()) << ws.handshake();

  // One delay, a reachable and an unreachable margin, each design step-tested on
  // the rig; a seed 2 design that one point cannot give (no model to fit).
  const json request{{"rig_id", rig},           {"loop", "scalar"},         {"delays_samples", {3}},
                     {"phase_margins_deg", {60.0, 89.0}}, {"validate", true}, {"validation_samples", 500},
                     {"lambert_w", json::parse(R"([{"zeta": 1.0, "omega_n_dead_time": 0.3}])")}};
  const json accepted = rest("POST", "/api/campaigns", 202, "rest/campaign_accepted", request.dump());
  const std::string campaign = accepted.value("campaign_id", "");
  ASSERT_FALSE(campaign.empty());

  std::map<std::string, std::string> payload_shape;
  for (const auto& row : contract.tables.at("payload-kinds").rows) payload_shape[row[0]] = row[1];
  std::multiset<std::string> kinds;
  std::set<json> event_run_ids, scope_loops, scope_units;
  std::set<std::string> roles_heard;
  bool finished = false;
  std::uint64_t last_seq = 0;           // broadcast frames: numbered in the order they go out
  std::int64_t stamps_out_of_time = 0;  // stamped before the test began or after their arrival
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  // Bounded in frames and time; after the campaign, until a rigs frame lists the plant and the controller.
  for (int frames = 0; frames < 50000 && std::chrono::steady_clock::now() < deadline; ++frames) {
    if (finished && roles_heard.count("plantsim") && roles_heard.count("ctrl")) break;
    const auto text = ws.receive_text(5s);
    ASSERT_TRUE(text) << "no /ws frame within 5 s";
    const json f = json::parse(*text, nullptr, false);
    ASSERT_TRUE(f.is_object()) << *text;
    const std::string type = f.value("type", "");
    conforms(f, "ws/" + type);
    if (f.contains("seq")) {
      EXPECT_GT(f["seq"].get<std::uint64_t>(), last_seq) << type;
      last_seq = f["seq"].get<std::uint64_t>();
      const auto stamp_us = f["t_wall_us"].get<std::int64_t>();
      stamps_out_of_time += stamp_us < began_us || stamp_us > realtime::wall_utime();
    }
    if (type == "scope") {
      scope_loops.insert(f["loop"]);
      scope_units.insert(f["units"]);
    } else if (type == "rigs") {
      for (const auto& r : f["rigs"])
        if (r.value("rig_id", "") == rig) roles_heard.insert(r.value("role", ""));
    } else if (type == "event" && f.value("campaign_id", "") == campaign) {
      const std::string kind = f.value("kind", "");
      kinds.insert(kind);
      event_run_ids.insert(f["run_id"]);
      ASSERT_TRUE(payload_shape.count(kind)) << kind;
      conforms(f["payload"], payload_shape[kind]);
      if (kind == "campaign_finished") {
        EXPECT_EQ(f["payload"].value("status", ""), "finished") << f.dump();
        finished = true;
      }
    }
  }
  ASSERT_TRUE(finished) << "campaign_finished of " << campaign << " not seen";
  EXPECT_GT(last_seq, 0u);
  EXPECT_EQ(stamps_out_of_time, 0);
  EXPECT_EQ(checked["ws/hello"], 1);
  EXPECT_GT(checked["ws/scope"], 0);
  EXPECT_GT(checked["ws/status"], 0);
  EXPECT_GT(checked["ws/rigs"], 0);
  for (const char* kind : {"campaign_started", "experiment_started", "point_identified", "campaign_finished"})
    EXPECT_EQ(kinds.count(kind), 1u) << kind;
  EXPECT_EQ(kinds.count("gains_designed"), 1u);     // the 89 deg margin is unreachable
  EXPECT_EQ(kinds.count("validation_result"), 1u);
  EXPECT_EQ(kinds.count("pole_placement_design"), 1u);  // its failure, in the documented shape

  // Every scope frame names the tested loop and its units; every event of the campaign its run.
  EXPECT_EQ(scope_loops, (std::set<json>{"scalar"}));
  EXPECT_EQ(scope_units, (std::set<json>{{{"relay_output", "V"}, {"relay_input", "A"}, {"loop_input", "V"}, {"loop_output", "A"}}}));
  const json runs = rest("GET", "/api/runs", 200, "rest/runs");
  ASSERT_EQ(runs["runs"].size(), 1u);
  const json run_id = runs["runs"][0]["id"];
  EXPECT_EQ(runs["runs"][0]["campaign_id"], campaign);
  EXPECT_EQ(event_run_ids, (std::set<json>{run_id}));

  const json details = rest("GET", "/api/runs/" + run_id.dump(), 200, "rest/run");
  EXPECT_EQ(details["run"]["loop"], "scalar");
  EXPECT_EQ(details["units"]["plant"], "A/V");
  ASSERT_EQ(details["points"].size(), 1u);
  EXPECT_EQ(details["points"][0]["designs"].size(), 2u);
  EXPECT_TRUE(details["bode"].is_object());          // the plant reports its ground truth
  EXPECT_TRUE(details["truth_nyquist"].is_array());
  EXPECT_TRUE(details["model"].is_null());  // one point: no model to fit
  // The design picker's: the reachable design with its step measured on the rig, the truth's curves kept for it.
  const json design = rest("GET", "/api/runs/" + run_id.dump() + "/designs/0/0", 200, "rest/design");
  ASSERT_TRUE(design["measured_step"].is_object()) << design.dump().substr(0, 800);
  EXPECT_GT(design["measured_step"]["y"].size(), 10u);
  EXPECT_TRUE(design["truth_bode"].is_object());
  EXPECT_TRUE(design["model_bode"].is_null());
  rest("GET", "/api/runs/" + run_id.dump() + "/designs/0/1", 404, "rest/error");  // the unreachable 89 deg
  // The stabilising region needs the model: null, and why (a fitted model's: test_web_contract).
  const json region = rest("GET", "/api/runs/" + run_id.dump() + "/region", 200, "rest/region");
  EXPECT_TRUE(region["region"].is_null());
  EXPECT_NE(region["reason"].get<std::string>().find("no fitted model"), std::string::npos) << region.dump();
  EXPECT_EQ(region["designs"].size(), 1u);  // the reachable design, placed nowhere
  EXPECT_TRUE(region["designs"][0]["inside"].is_null());

  rest("GET", "/api/health", 200, "rest/health");
  const json rigs = rest("GET", "/api/rigs", 200, "rest/rigs");
  EXPECT_GE(rigs["rigs"].size(), 2u);
  rest("GET", "/api/runs/999", 404, "rest/error");
  rest("GET", "/api/runs?limit=0", 400, "rest/error");
  rest("POST", "/api/campaigns", 400, "rest/error", json{{"rig_id", rig}, {"loop", "current"}}.dump());

  // Answers to the page's own messages (broadcasts may come in between).
  ws.send(R"({"type":"ping"})");
  ws.send(R"({"type":"subscribe"})");
  std::set<std::string> answers;
  for (int frames = 0; frames < 1000 && answers.size() < 2; ++frames) {
    const auto text = ws.receive_text(5s);
    ASSERT_TRUE(text);
    const json f = json::parse(*text);
    const std::string type = f.value("type", "");
    conforms(f, "ws/" + type);
    if (type == "pong" || type == "error") answers.insert(type);
  }
  EXPECT_EQ(answers, (std::set<std::string>{"pong", "error"}));

  std::string all;
  for (const auto& p : problems) all += p + "\n";
  EXPECT_TRUE(problems.empty()) << all;
  board.stop();
}

}  // namespace
}  // namespace relayrig::dashboard
