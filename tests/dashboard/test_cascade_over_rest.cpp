// A cascade started from the dashboard's REST API (what the page's form and
// `rig demo` do): the back end in this process on the real UDP multicast bus,
// plantsim (EMA PMSM) and the emulated controller as separate processes. The
// three stages end as three runs of the store, `<campaign_id>-1..3`; a cascade
// that does not fit the plant is refused with 400 naming the field, before
// anything moves (./rig.sh test runs it in a private network namespace).
#include <gtest/gtest.h>

#include <map>
#include <thread>

#include "dashboard/backend.hpp"
#include "support/child_process.hpp"
#include "web/socket_client.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

class CascadeOverRest : public ::testing::Test {
 protected:
  const std::string rig = relayrig::testing::unique_rig_id("cascrest");
  const std::string url = relayrig::testing::test_lcm_url();
  relayrig::testing::child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig,
                                          "--mode", "lockstep", "--lcm-url", url}};
  relayrig::testing::child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url}};
  store::run_store store{":memory:"};
  backend board{[this] {
                  backend_options o;
                  o.lcm_url = url;
                  o.port = 0;
                  return o;
                }(),
                store};

  web::test::http_response post(const json& body) {
    return web::test::http_exchange(board.port(), "POST", "/api/campaigns", body.dump());
  }
  json cascade(double current_relay_v) const {
    json j = json::parse(R"({"loop": "cascade", "preset": "ema-pmsm-10pp",
      "current": {"delays_samples": [1], "phase_margins_deg": [60]},
      "speed": {"delays_samples": [3], "phase_margins_deg": [60], "relay_amplitude": 2, "speed_rad_s": 50,
                "record_samples": 700, "validation_samples": 250},
      "select": {"rule": "fastest_within_overshoot", "max_overshoot_pct": 30}})");
    j["rig_id"] = rig;
    j["current"]["relay_amplitude"] = current_relay_v;
    return j;
  }
  // Waits (bounded) until the bus has described the rig's plant to the back end.
  bool plant_heard() {
    for (int i = 0; i < 100; ++i) {
      if (!board.plant_facts(rig).machine.empty()) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }
};

TEST_F(CascadeOverRest, ACascadeFromTheApiEndsAsThreeRunsOneAStageWithTheSpeedStageOnTheChosenCurrentGains) {
  board.start();
  ASSERT_TRUE(plant_heard());
  const auto accepted = post(cascade(10.0));
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string id = json::parse(accepted.body).at("campaign_id");
  // A second campaign on the busy rig is refused.
  json scalar{{"rig_id", rig}, {"loop", "current_d"}, {"delays_samples", {1}}};
  EXPECT_EQ(post(scalar).status, 409);

  std::map<std::string, json> stages;  // campaign_id -> run
  std::string runs_body;
  const auto deadline = std::chrono::steady_clock::now() + 150s;
  while (std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(500ms);
    if (board.campaign_running(rig)) continue;
    const auto runs = web::test::http_exchange(board.port(), "GET", "/api/runs", "");
    runs_body = runs.body;
    const json listed = json::parse(runs.body);
    for (const auto& r : listed.at("runs"))
      if (r.at("campaign_id").get<std::string>().rfind(id + "-", 0) == 0) stages[r.at("campaign_id")] = r;
    break;
  }
  ASSERT_FALSE(board.campaign_running(rig)) << "the cascade did not end within 150 s";
  ASSERT_EQ(stages.size(), 3u) << id << ": " << runs_body.substr(0, 2000);
  const char* loops[] = {"current_d", "current_q", "speed"};
  for (int k = 0; k < 3; ++k) {
    const json& run = stages.at(id + "-" + std::to_string(k + 1));
    EXPECT_EQ(run.at("loop"), loops[k]);
    EXPECT_EQ(run.at("status"), "finished") << run.dump();
    EXPECT_EQ(run.at("points"), 1) << run.dump();
  }
  // The speed stage's request carries the chosen current_q design's gains: the
  // one design of the current_q stage.
  const auto q = web::test::http_exchange(board.port(), "GET", "/api/runs/" + stages.at(id + "-2").at("id").dump(), "");
  const auto s = web::test::http_exchange(board.port(), "GET", "/api/runs/" + stages.at(id + "-3").at("id").dump(), "");
  const json qd = json::parse(q.body), sd = json::parse(s.body);
  const json& q_design = qd.at("points").at(0).at("designs").at(0);
  EXPECT_EQ(sd.at("request").at("inner_kp"), q_design.at("kp")) << sd.at("request").dump();
  EXPECT_EQ(sd.at("request").at("inner_ki"), q_design.at("ki")) << sd.at("request").dump();
  board.stop();
}

TEST_F(CascadeOverRest, ACascadeThatDoesNotFitThePlantIsRefusedWith400NamingTheFieldBeforeAnythingMoves) {
  board.start();
  ASSERT_TRUE(plant_heard());
  // 200 V is beyond the inverter's linear range V_dc/sqrt(3) = 155.9 V of the 270 V link.
  const auto refused = post(cascade(200.0));
  EXPECT_EQ(refused.status, 400) << refused.body;
  EXPECT_NE(refused.body.find("relay_amplitude: expected relay_amplitude + |relay_bias| <= 155.9 V"), std::string::npos)
      << refused.body;
  json bad = cascade(10.0);
  bad["speed"]["speed_rad_s"] = -1;
  const auto named = post(bad);
  EXPECT_EQ(named.status, 400);
  EXPECT_NE(named.body.find("speed.speed_rad_s: expected an operating speed"), std::string::npos) << named.body;
  EXPECT_FALSE(board.campaign_running(rig));
  EXPECT_TRUE(store.list_runs(10).empty()) << "nothing was started";
  board.stop();
}

}  // namespace
}  // namespace relayrig::dashboard
