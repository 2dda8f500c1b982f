// The emergency stop during a relay test, and the page's stop of a campaign
// (POST /api/campaigns/<id>/stop), across processes on the real UDP
// multicast bus: plantsim (the PMSM preset, lockstep), the emulated controller
// (`rig ctrl`, its lease set to 10 s so that only the stop can be what disarms it)
// and `rig serve --tokens`. An operator starts a campaign from the REST API (an
// endless relay test on the d axis); once the record streams and the inverter
// switches, a viewer presses the stop. Measured, in plant periods from the newest
// step the test heard answered before the request: until the controller's
// MODE_DISABLED acts (its acknowledgement's effective step), until the last
// actuation with the inverter enabled, and until the plant reports the inverter
// off for good. ./rig.sh test runs it in a private network namespace.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <optional>

#include "bus/contract.hpp"
#include "bus/lcm_bus.hpp"
#include "relayrig/ctrl_ack_t.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/plant_status_t.hpp"
#include "relayrig/test_record_t.hpp"
#include "relayrig/tuning_event_t.hpp"
#include "support/bus_wait.hpp"
#include "support/child_process.hpp"
#include "web/socket_client.hpp"
#include "web/tokens.hpp"

namespace relayrig::dashboard {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;
using relayrig::testing::child_process;
using clock_type = std::chrono::steady_clock;

// What the test hears of the rig, period by period where the bus carries it.
class rig_listener {
 public:
  // The plant's channels travel on the bus's port + 1 (bus::realtime_channels_url).
  rig_listener(const std::string& url, const std::string& rig) : lcm_(url), rt_lcm_(bus::realtime_channels_url(url)) {
    namespace ch = bus::channel_name;
    rt_lcm_.subscribe<phase_actuation_t>(bus::channel(rig, ch::kActuation), [this](const phase_actuation_t& a, const bus::message_info&) {
      newest_answered = std::max(newest_answered, a.answers_step);
      if (a.inverter_enable) last_enabled = std::max(last_enabled, a.answers_step);
    });
    lcm_.subscribe<plant_status_t>(bus::channel(rig, ch::kPlantStatus), [this](const plant_status_t& s, const bus::message_info&) {
      status = s;
      ++statuses;
      // The first report of the inverter off after which none reports it on.
      if (s.inverter_enabled) first_off_step.reset();
      else if (!first_off_step) first_off_step = s.step;
    });
    lcm_.subscribe<ctrl_ack_t>(bus::channel(rig, ch::kCtrlAck), [this](const ctrl_ack_t& a, const bus::message_info&) {
      acks.push_back(a);
      if (!a.accepted && a.reason.rfind("lease:", 0) == 0) lease_lapse = a.reason;
    });
    lcm_.subscribe<test_record_t>(bus::channel(rig, ch::kTestRecord),
                                  [this](const test_record_t&, const bus::message_info&) { ++record_blocks; });
    lcm_.subscribe<tuning_event_t>(bus::channel(rig, ch::kEvents), [this](const tuning_event_t& e, const bus::message_info&) {
      if (e.kind == "campaign_finished") finished = json::parse(e.payload_json, nullptr, false);
    });
  }
  template <class Pred>
  bool wait_for(Pred pred, std::chrono::milliseconds timeout) {
    return testing::listen_until(lcm_, [&] { return drain_realtime(), pred(); }, timeout);
  }
  void drain() {
    for (int i = 0; i < 100000 && lcm_.wait(0ms) > 0; ++i) {
    }
    drain_realtime();
  }

  std::int64_t newest_answered = -1, last_enabled = -1;
  plant_status_t status{};
  std::int64_t statuses = 0, record_blocks = 0;
  std::optional<std::int64_t> first_off_step;
  std::vector<ctrl_ack_t> acks;
  std::string lease_lapse;
  std::optional<json> finished;

 private:
  void drain_realtime() {
    for (int i = 0; i < 100000 && rt_lcm_.wait(0ms) > 0; ++i) {
    }
  }
  bus::lcm_bus lcm_, rt_lcm_;
};

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("relayrig_estop_" + std::to_string(::getpid()) + "_" + name)).string();
}

class EmergencyStop : public ::testing::Test {
 protected:
  ~EmergencyStop() override {
    for (const auto& f : {tokens_file, tokens_file + ".lock", store, store + "-wal", store + "-shm"})
      std::filesystem::remove(f);
  }
  const std::string rig = relayrig::testing::unique_rig_id("estop");
  const std::string url = relayrig::testing::test_lcm_url();
  const std::string tokens_file = temp_path("tokens.json");
  const std::string store = temp_path("runs.sqlite");
  const unsigned short port = static_cast<unsigned short>(30000 + (::getpid() + 7) % 20000);
  const web::added_token operator_ = web::add_token(tokens_file, web::role::operator_);
  const web::added_token viewer = web::add_token(tokens_file, web::role::viewer);
  const web::added_token admin = web::add_token(tokens_file, web::role::admin);
  rig_listener bus{url, rig};
  child_process plant{{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig, "--mode", "lockstep",
                       "--lcm-url", url}};
  child_process ctrl{{RELAYRIG_RIG, "ctrl", "--rig-id", rig, "--lcm-url", url, "--lease-s", "10"}};
  child_process serve{{RELAYRIG_RIG, "serve", "--port", std::to_string(port), "--tokens", tokens_file, "--store", store,
                       "--lcm-url", url}};

  web::test::http_response request(const std::string& method, const std::string& target, const web::added_token& who,
                                   const std::string& body = "") {
    return web::test::http_exchange(port, method, target, body, "Authorization: Bearer " + who.token + "\r\n");
  }

  // Waits (bounded) until the dashboard has heard the plant (POST /api/campaigns checks a request against it).
  std::string plant_heard() {
    std::string last;
    const bool heard = bus.wait_for(
        [&] {
          try {
            const auto r = request("GET", "/api/rigs", viewer);
            last = r.body;
            const json rigs = json::parse(r.body);
            for (const auto& peer : rigs["rigs"])
              if (peer["rig_id"] == rig && peer.contains("plant")) return true;
          } catch (const std::exception& e) {
            last = e.what();
          }
          return false;
        },
        20s);
    return heard ? "" : "the dashboard did not hear the plant within 20 s: " + last;
  }
  // A relay test on the d axis that outlasts the test (10^6 samples = 80 s of plant time).
  json endless_relay_test() const {
    return {{"rig_id", rig},        {"loop", "current_d"},       {"delays_samples", {5}},
            {"relay_amplitude", 20}, {"record_samples", 1000000}, {"validate", false}};
  }
};

TEST_F(EmergencyStop, DisarmDuringARelayTestTurnsTheInverterOffAndEndsTheCampaign) {
  const std::string not_heard = plant_heard();
  ASSERT_TRUE(not_heard.empty()) << not_heard;
  const json campaign = endless_relay_test();
  EXPECT_EQ(request("POST", "/api/campaigns", viewer, campaign.dump()).status, 403);  // a viewer may not start one
  const auto accepted = request("POST", "/api/campaigns", operator_, campaign.dump());
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string campaign_id = json::parse(accepted.body)["campaign_id"];
  ASSERT_TRUE(bus.wait_for([&] { return bus.record_blocks > 0 && bus.status.inverter_enabled && bus.last_enabled > 0; }, 20s))
      << "no relay test under way within 20 s";

  // The stop, by a viewer. The plant step at the request: at least the newest one answered so far.
  bus.drain();
  const std::int64_t at_request = bus.newest_answered;
  const auto stopped = request("POST", "/api/rigs/" + rig + "/disarm", viewer);
  ASSERT_EQ(stopped.status, 200) << stopped.body;  // 200: the controller acknowledged it
  const json d = json::parse(stopped.body);
  EXPECT_EQ(d["acknowledged"], true);
  EXPECT_EQ(d["campaign_id"], campaign_id);
  EXPECT_EQ(d["plant_reset"], true);
  const std::int64_t effective = d["effective_step"].get<std::int64_t>();

  // Until the plant reports the inverter off and the campaign has ended (bounded).
  ASSERT_TRUE(bus.wait_for([&] { return bus.finished.has_value(); }, 10s)) << "campaign_finished not heard";
  const std::int64_t statuses_then = bus.statuses;
  bus.wait_for([&] { return bus.statuses >= statuses_then + 3; }, 1s);  // three more reports stay off
  ASSERT_TRUE(bus.first_off_step) << "the plant never reported the inverter off";
  EXPECT_FALSE(bus.status.inverter_enabled);

  const std::int64_t to_disarm = effective - at_request;
  const std::int64_t to_last_enabled = bus.last_enabled + 1 - at_request;
  const std::int64_t to_report = *bus.first_off_step - at_request;
  std::printf("emergency stop: the controller's MODE_DISABLED acts %lld periods after the request, the last actuation "
              "with the inverter on answers step +%lld, the plant reports it off at +%lld periods (T_s = 80 us)\n",
              static_cast<long long>(to_disarm), static_cast<long long>(to_last_enabled),
              static_cast<long long>(to_report));
  RecordProperty("periods_to_disarm", static_cast<int>(to_disarm));
  RecordProperty("periods_to_last_enabled_actuation", static_cast<int>(to_last_enabled));
  RecordProperty("periods_to_plant_report", static_cast<int>(to_report));
  // The bounds (docs/web.md, "Emergency stop"): nothing on the path waits for a
  // period of its own — one request, one datagram, the controller's next step —
  // so it takes what the host's latency costs: 3-90 periods measured with the two
  // cores loaded by other builds (load average 15). 1250 periods are 100 ms of plant
  // time, 14 times the most measured. The plant reports at 10 Hz of wall time,
  // which lockstep makes up to 2100 periods (21,100 steps/s, README), and at once
  // after the stop's reset scenario: its report is bounded by the two together.
  EXPECT_GE(to_disarm, 0);
  EXPECT_LE(to_disarm, 1250);
  EXPECT_LE(to_last_enabled, to_disarm + 1);  // no actuation enabled after the disarm acted
  EXPECT_LE(to_report, 1250 + 2100);
  EXPECT_TRUE(bus.lease_lapse.empty()) << "the lease, not the stop, disarmed it: " << bus.lease_lapse;
  bool disarm_acknowledged = false;
  for (const auto& a : bus.acks)
    if (a.request_id == d["request_id"].get<std::int64_t>() && a.accepted)
      disarm_acknowledged = a.applied.mode == ctrl_command_t::MODE_DISABLED;
  EXPECT_TRUE(disarm_acknowledged);

  // The campaign ended with the reason, in its event and in the store.
  EXPECT_EQ(bus.finished->value("status", ""), "stopped") << bus.finished->dump();
  EXPECT_EQ(bus.finished->value("error", ""), "emergency stop") << bus.finished->dump();
  const json runs = json::parse(request("GET", "/api/runs", viewer).body);
  ASSERT_EQ(runs["runs"].size(), 1u);
  EXPECT_EQ(runs["runs"][0]["status"], "stopped");
  const json run = json::parse(request("GET", "/api/runs/" + runs["runs"][0]["id"].dump(), viewer).body);
  EXPECT_EQ(run["summary"]["error"], "emergency stop");
  EXPECT_EQ(run["summary"]["de_energised"]["inverter_off"], true) << run["summary"].dump();

  // The audit log names the viewer who pressed it.
  const json audit = json::parse(request("GET", "/api/audit", admin).body)["audit"];
  bool pressed = false;
  for (const auto& a : audit)
    pressed = pressed || (a["path"] == "/api/rigs/" + rig + "/disarm" && a["token_id"] == viewer.id && a["status"] == 200);
  EXPECT_TRUE(pressed) << audit.dump(2);

  // Pressed again with nothing running: still disarms, ends no campaign.
  const auto again = request("POST", "/api/rigs/" + rig + "/disarm", operator_);
  EXPECT_EQ(again.status, 200) << again.body;
  EXPECT_TRUE(json::parse(again.body)["campaign_id"].is_null());
  serve.terminate();
  EXPECT_EQ(serve.wait(10s), 0);
}

// The stop button of the page (POST /api/campaigns/<id>/stop): an operator ends a campaign started over
// REST during its relay test; it ends "stopped" with the reason naming who, de-energised (the controller's
// MODE_DISABLED acknowledged and the plant reporting the inverter off: the lease of 10 s cannot be what
// disarmed it), and nothing is held: the next campaign is accepted at once.
TEST_F(EmergencyStop, AnOperatorStopsACampaignStartedOverRestAndThePlantReportsTheInverterOff) {
  const std::string not_heard = plant_heard();
  ASSERT_TRUE(not_heard.empty()) << not_heard;
  const auto accepted = request("POST", "/api/campaigns", operator_, endless_relay_test().dump());
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string campaign_id = json::parse(accepted.body)["campaign_id"];
  ASSERT_TRUE(bus.wait_for([&] { return bus.record_blocks > 0 && bus.status.inverter_enabled && bus.last_enabled > 0; }, 20s))
      << "no relay test under way within 20 s";

  EXPECT_EQ(request("POST", "/api/campaigns/" + campaign_id + "/stop", viewer).status, 403);  // a viewer may not
  const auto stopped = request("POST", "/api/campaigns/" + campaign_id + "/stop", operator_);
  ASSERT_EQ(stopped.status, 200) << stopped.body;  // 200: it ended within the answer's 2 s
  const json s = json::parse(stopped.body);
  const std::string reason = "stopped from the dashboard by " + operator_.id;
  EXPECT_EQ(s["campaign_id"], campaign_id);
  EXPECT_EQ(s["rig_id"], rig);
  EXPECT_EQ(s["reason"], reason);
  EXPECT_EQ(s["ended"], true);

  ASSERT_TRUE(bus.wait_for([&] { return bus.finished.has_value(); }, 10s)) << "campaign_finished not heard";
  EXPECT_EQ(bus.finished->value("status", ""), "stopped") << bus.finished->dump();
  EXPECT_EQ(bus.finished->value("error", ""), reason) << bus.finished->dump();
  const std::int64_t statuses_then = bus.statuses;
  bus.wait_for([&] { return bus.statuses >= statuses_then + 3; }, 1s);  // three more reports stay off
  ASSERT_TRUE(bus.first_off_step) << "the plant never reported the inverter off";
  EXPECT_FALSE(bus.status.inverter_enabled);
  EXPECT_TRUE(bus.lease_lapse.empty()) << "the lease, not the stop, disarmed it: " << bus.lease_lapse;

  const json runs = json::parse(request("GET", "/api/runs", viewer).body);
  ASSERT_EQ(runs["runs"].size(), 1u);
  EXPECT_EQ(runs["runs"][0]["status"], "stopped");
  const json run = json::parse(request("GET", "/api/runs/" + runs["runs"][0]["id"].dump(), viewer).body);
  EXPECT_EQ(run["summary"]["error"], reason);
  EXPECT_EQ(run["summary"]["de_energised"]["acknowledged"], true) << run["summary"].dump();
  EXPECT_EQ(run["summary"]["de_energised"]["inverter_off"], true) << run["summary"].dump();

  // Stopped, not held: the next campaign is accepted at once; stopping one that has ended is a 404.
  EXPECT_EQ(request("POST", "/api/campaigns/" + campaign_id + "/stop", operator_).status, 404);
  const auto next = request("POST", "/api/campaigns", operator_, endless_relay_test().dump());
  ASSERT_EQ(next.status, 202) << next.body;
  const std::string next_id = json::parse(next.body)["campaign_id"];
  const auto ended = request("POST", "/api/campaigns/" + next_id + "/stop", operator_);
  EXPECT_TRUE(ended.status == 200 || ended.status == 202) << ended.body;
  serve.terminate();
  EXPECT_EQ(serve.wait(10s), 0);
}

// A `rig tune` in another process: the back end does not run it, so only the controller can stop it.
// It keeps renewing its relay test's lease after the stop; the controller refuses a renewal of the
// command the stop replaced (docs/lcm-contract.md, "Commands"), so the test is never re-armed and
// `rig tune` ends at once with that reason. (Before, the next renewal re-armed the inverter.)
TEST_F(EmergencyStop, ARigTuneInAnotherProcessIsStoppedAndNeverReArmed) {
  child_process tune({RELAYRIG_RIG, "tune", "--rig-id", rig, "--lcm-url", url, "--loop", "current_d", "--delays", "5",
                      "--relay-amplitude", "20", "--record-samples", "1000000", "--no-validate", "--log-level", "off"});
  ASSERT_TRUE(bus.wait_for([&] { return bus.record_blocks > 0 && bus.status.inverter_enabled && bus.last_enabled > 0; }, 20s))
      << "no relay test under way within 20 s";
  const auto stopped = request("POST", "/api/rigs/" + rig + "/disarm", viewer);
  ASSERT_EQ(stopped.status, 200) << stopped.body;
  const std::int64_t effective = json::parse(stopped.body)["effective_step"].get<std::int64_t>();

  // rig tune renews at 10 Hz: its next renewal is refused and ends the campaign (bounded: 10 s).
  EXPECT_EQ(tune.wait(10s), 1) << tune.output();
  const json out = json::parse(tune.output(), nullptr, false);
  ASSERT_TRUE(out.is_object()) << tune.output();
  EXPECT_EQ(out.value("status", ""), "failed") << out.dump();
  EXPECT_NE(out.value("error", "").find("was replaced by request"), std::string::npos) << out.dump();

  // Half a second more on the bus (several renewal periods): no actuation enabled after the stop acted.
  bus.wait_for([] { return false; }, 500ms);
  EXPECT_LE(bus.last_enabled, effective + 1);
  EXPECT_FALSE(bus.status.inverter_enabled);
  EXPECT_TRUE(bus.lease_lapse.empty()) << "the lease, not the stop, disarmed it: " << bus.lease_lapse;
}

}  // namespace
}  // namespace relayrig::dashboard
