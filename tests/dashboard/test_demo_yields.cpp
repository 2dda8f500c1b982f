// `rig demo` yields to a user, across processes on the real UDP multicast bus:
// `rig demo --preset seed1-first-order` (its dashboard, and its own plantsim and
// rig ctrl) runs seed 1's study back to back; a user's POST /api/campaigns during
// one of the demo's campaigns is accepted on its first try (202, not 409): the
// demo's campaign ends "stopped" with the reason, de-energised, and the user's
// runs. After the user's campaign the demo starts nothing for --yield-s, then
// resumes. ./rig.sh test runs it in a private network namespace.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <optional>
#include <thread>

#include "support/child_process.hpp"
#include "web/socket_client.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
using relayrig::testing::child_process;
using clock_type = std::chrono::steady_clock;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("relayrig_demo_yield_" + std::to_string(::getpid()) + "_" + name)).string();
}

class DemoYields : public ::testing::Test {
 protected:
  ~DemoYields() override {
    for (const auto& f : {store, store + "-wal", store + "-shm"}) std::filesystem::remove(f);
  }
  // The demo's hold after a user's campaign [s]: long enough to tell from the demo's own pace (3 s between
  // campaigns, then its rig restarted), short enough for the test.
  static constexpr double kYieldS = 8.0;
  const std::string rig = relayrig::testing::unique_rig_id("demoyield");
  const std::string url = relayrig::testing::test_lcm_url();
  const std::string store = temp_path("runs.sqlite");
  const unsigned short port = static_cast<unsigned short>(30000 + (::getpid() + 13) % 20000);
  child_process demo{{RELAYRIG_RIG, "demo", "--preset", "seed1-first-order", "--rig-id", rig, "--port",
                      std::to_string(port), "--store", store, "--lcm-url", url, "--yield-s", "8"}};

  json runs() {
    try {
      const json j = json::parse(web::test::http_exchange(port, "GET", "/api/runs", "").body, nullptr, false);
      if (j.is_object() && j.contains("runs")) return j["runs"];
    } catch (const std::exception&) {
    }
    return json::array();
  }
  // The newest run for which pred(run) holds, waiting at most `timeout`.
  std::optional<json> wait_for_run(const std::function<bool(const json&)>& pred, std::chrono::milliseconds timeout) {
    const auto end = clock_type::now() + timeout;
    do {
      for (const auto& r : runs())
        if (pred(r)) return r;
      std::this_thread::sleep_for(100ms);
    } while (clock_type::now() < end && demo.running());
    return std::nullopt;
  }
};

TEST_F(DemoYields, AUsersCampaignIsAcceptedAtOnceTheDemosStopsAndTheDemoWaitsItsHoldBeforeResuming) {
  // One of the demo's campaigns, mid-way (a point stored: its relay tests are under way).
  const auto demos = wait_for_run([](const json& r) { return r["status"] == "running" && r["points"] >= 1; }, 60s);
  ASSERT_TRUE(demos) << "no demo campaign under way within 60 s: " << runs().dump() << demo.output();
  const std::string demo_campaign = (*demos)["campaign_id"];

  // The user's campaign: accepted on the first try.
  const json request{{"rig_id", rig}, {"delays_samples", {2}}, {"phase_margins_deg", {60}}, {"validate", false}};
  const auto sent = clock_type::now();
  const auto accepted = web::test::http_exchange(port, "POST", "/api/campaigns", request.dump());
  const double answer_s = std::chrono::duration<double>(clock_type::now() - sent).count();
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string user_campaign = json::parse(accepted.body)["campaign_id"];
  std::printf("the user's POST /api/campaigns during the demo's campaign: 202 after %.3f s\n", answer_s);
  RecordProperty("yield_answer_ms", static_cast<int>(answer_s * 1e3));

  // The demo's campaign stopped for it, de-energised, with the reason.
  const auto yielded = wait_for_run([&](const json& r) { return r["campaign_id"] == demo_campaign && r["status"] != "running"; }, 10s);
  ASSERT_TRUE(yielded);
  EXPECT_EQ((*yielded)["status"], "stopped") << yielded->dump();
  const json details = json::parse(web::test::http_exchange(port, "GET", "/api/runs/" + (*yielded)["id"].dump(), "").body);
  EXPECT_EQ(details["summary"]["error"], "yielded to a campaign started from the dashboard") << details["summary"].dump();
  EXPECT_EQ(details["summary"]["de_energised"]["acknowledged"], true) << details["summary"].dump();

  // The user's campaign runs to its end.
  const auto user_run = wait_for_run([&](const json& r) { return r["campaign_id"] == user_campaign && r["status"] != "running"; }, 60s);
  ASSERT_TRUE(user_run) << runs().dump();
  EXPECT_EQ((*user_run)["status"], "finished") << user_run->dump();
  const auto user_ended = clock_type::now();
  const std::int64_t last_id = (*user_run)["id"];

  // The hold: nothing new for most of kYieldS after the user's campaign ended (the run list is read
  // every 100 ms; without the hold the demo starts again about 4 s after: 3 s of its pace and its rig's restart).
  const auto early = wait_for_run([&](const json& r) { return r["id"].get<std::int64_t>() > last_id; },
                                  std::chrono::milliseconds(static_cast<int>((kYieldS - 1.0) * 1e3)));
  EXPECT_FALSE(early) << "the demo started " << (early ? early->dump() : "") << " during its hold";
  // Then it resumes.
  const auto resumed = wait_for_run([&](const json& r) { return r["id"].get<std::int64_t>() > last_id; }, 30s);
  ASSERT_TRUE(resumed) << "the demo did not resume: " << runs().dump();
  const double resumed_after_s = std::chrono::duration<double>(clock_type::now() - user_ended).count();
  std::printf("the demo resumed %.1f s after the user's campaign ended (hold %.0f s)\n", resumed_after_s, kYieldS);
  EXPECT_GE(resumed_after_s, kYieldS - 1.0);

  demo.terminate();
  EXPECT_EQ(demo.wait(20s), 0) << demo.output();
}

}  // namespace
}  // namespace relayrig::dashboard
