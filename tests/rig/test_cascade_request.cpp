// A cascade request names the field (as the request spells it) and the value it
// refuses; the stages inherit the common fields; the selection rules choose by
// what the rig measured or the identified model predicts, and say why none.
#include <gtest/gtest.h>

#include <string>

#include "rig/cascade.hpp"

namespace relayrig::rig {
namespace {

using json = nlohmann::json;

json valid_cascade() {
  return json::parse(R"({"loop": "cascade", "rig_id": "bench1", "preset": "ema-pmsm-10pp", "relay_amplitude": 10,
    "current": {"delays_samples": [1, 3], "phase_margins_deg": [60, 45]},
    "speed": {"delays_samples": [3], "relay_amplitude": 2, "speed_rad_s": 50}})");
}

std::string refusal(const json& j) {
  try {
    cascade_request::from_json(j);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(CascadeRequest, StagesTakeTheCommonFieldsAndTheirOwn) {
  const cascade_request c = cascade_request::from_json(valid_cascade());
  EXPECT_EQ(c.rig_id, "bench1");
  EXPECT_EQ(c.preset, "ema-pmsm-10pp");
  EXPECT_EQ(c.current.loop, "current_d");
  EXPECT_EQ(c.current.delays_samples, (std::vector<int>{1, 3}));
  EXPECT_DOUBLE_EQ(c.current.relay_amplitude, 10.0);  // the common field
  ASSERT_EQ(c.speed.size(), 1u);
  EXPECT_EQ(c.speed[0].request.loop, "speed");
  EXPECT_DOUBLE_EQ(c.speed[0].request.relay_amplitude, 2.0);  // the stage's own wins
  EXPECT_DOUBLE_EQ(c.speed[0].request.speed_rad_s, 50.0);
  EXPECT_FALSE(c.speed[0].request.load_connected);
  EXPECT_EQ(c.current_select.rule, selection_rule::kind::fastest_within_overshoot);
  // The request round-trips through its JSON.
  const cascade_request again = cascade_request::from_json(c.to_json());
  EXPECT_EQ(again.to_json(), c.to_json());
}

TEST(CascadeRequest, BadFieldsAreRefusedNamingTheFieldAsSpelled) {
  struct bad_case {
    const char* pointer;  // JSON pointer to change
    json value;
    const char* starts_with;
  };
  const bad_case cases[] = {
      {"/current/relay_amplitude", -1, "current.relay_amplitude: expected a value in (0"},
      {"/speed/speed_rad_s", 0, "speed.speed_rad_s: expected an operating speed"},
      {"/speed/inner_kp", 3.0, "speed.inner_kp: set by the cascade"},
      {"/current/loop", "speed", "current.loop: set by the cascade"},
      {"/relay_amplitude", "ten", "relay_amplitude: expected a number, got \"ten\""},
      {"/select", json{{"rule", "best"}},
       "select.rule: expected \"fastest_within_overshoot\", \"target_bandwidth\" or \"delay_search\""},
      {"/select", json{{"rule", "target_bandwidth"}}, "select.bandwidth_hz: the target_bandwidth rule needs a target"},
      {"/speed/select", json{{"rule", "fastest_within_overshoot"}, {"max_overshoot_pct", 120}},
       "speed.select.max_overshoot_pct: expected a percentage in [0, 100], got 120"},
      {"/current/validate", false, "current.validate: the fastest_within_overshoot rule chooses by the measured step"},
      {"/current/load_connected", true, "current.load_connected: the load machine matters to the speed loop only"},
      {"/speed", json::array(), "speed: expected 1 or 2 speed stages"},
      {"/current/bogus", 1, "current.bogus: unknown field"},
      // The preparation (rig/preparation.hpp): its fields, before anything moves.
      {"/prepare", json{{"offsets", true}}, "prepare.offsets: unknown field"},
      {"/prepare", json{{"current_offsets", json{{"samples", 10}}}},
       "prepare.current_offsets.samples: expected an integer in [64, 1000000]"},
      {"/prepare", json{{"resolver_alignment", json::object()}},
       "prepare.resolver_alignment.current_a: the alignment current: expected a value > 0 [A], got nothing"},
      {"/prepare", json{{"resolver_alignment", json{{"current_a", 500}}}},
       "prepare.resolver_alignment.current_a: expected at most the current limit"},
      {"/prepare", json{{"resolver_alignment", json{{"current_a", 5}, {"duration_s", -1}}}},
       "prepare.resolver_alignment.duration_s: expected a number in (0, 60]"},
  };
  for (const auto& c : cases) {
    json j = valid_cascade();
    j[json::json_pointer(c.pointer)] = c.value;
    EXPECT_EQ(refusal(j).rfind(c.starts_with, 0), 0u) << c.pointer << " gave: " << refusal(j);
  }
  // A valid preparation round-trips.
  json prepared = valid_cascade();
  prepared["prepare"] = {{"current_offsets", true}, {"resolver_alignment", {{"current_a", 5}}}};
  const auto c = rig::cascade_request::from_json(prepared);
  EXPECT_EQ(c.prepare.current_offset_samples, 4096);
  ASSERT_TRUE(c.prepare.resolver_alignment);
  EXPECT_EQ(c.prepare.resolver_alignment->duration_s, 0.6);
  EXPECT_EQ(rig::cascade_request::from_json(c.to_json()).to_json(), c.to_json());
  json no_speed = valid_cascade();
  no_speed.erase("speed");
  EXPECT_EQ(refusal(no_speed).rfind("speed: expected an object", 0), 0u) << refusal(no_speed);
  json no_omega = valid_cascade();
  no_omega["speed"].erase("speed_rad_s");
  EXPECT_EQ(refusal(no_omega).rfind("speed.speed_rad_s: the speed stage's relay runs about an operating speed", 0), 0u)
      << refusal(no_omega);
}

TEST(CascadeRequest, TwoSpeedStagesAreLoadOutAndLoadIn) {
  json j = valid_cascade();
  j["speed"] = json::array({j["speed"], j["speed"]});
  j["speed"][1]["load_connected"] = true;
  const cascade_request c = cascade_request::from_json(j);
  ASSERT_EQ(c.speed.size(), 2u);
  EXPECT_FALSE(c.speed[0].request.load_connected);
  EXPECT_TRUE(c.speed[1].request.load_connected);
  j["speed"][1]["load_connected"] = false;
  EXPECT_EQ(refusal(j).rfind("speed[1].load_connected: two speed stages are load out and load in: expected true", 0), 0u)
      << refusal(j);
  j["speed"][1]["relay_amplitude"] = 0;
  EXPECT_EQ(refusal(j).rfind("speed[1].relay_amplitude:", 0), 0u) << refusal(j);
}

campaign_design_summary design(double pm, std::optional<double> overshoot, std::optional<double> rise,
                               std::optional<double> bandwidth_rad_s) {
  campaign_design_summary d;
  d.phase_margin_deg = pm;
  d.gains = tuner::pi_gains::from_kp_ki(pm / 10.0, pm);
  d.measured_overshoot_pct = overshoot;
  d.measured_rise_time_s = rise;
  d.model_bandwidth_rad_s = bandwidth_rad_s;
  return d;
}

TEST(SelectionRule, FastestWithinOvershootTakesTheShortestMeasuredRiseInsideTheBound) {
  const std::vector<campaign_design_summary> designs{design(30, 45.0, 1e-4, 900.0), design(45, 24.0, 2e-4, 700.0),
                                                     design(60, 8.0, 3e-4, 500.0), design(70, 2.0, 4e-4, 400.0)};
  selection_rule r;
  r.max_overshoot_pct = 10.0;
  std::string why;
  auto c = choose_design(designs, r, why);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->design.phase_margin_deg, 60.0);
  r.max_overshoot_pct = 25.0;
  c = choose_design(designs, r, why);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->design.phase_margin_deg, 45.0);
  r.max_overshoot_pct = 1.0;
  EXPECT_FALSE(choose_design(designs, r, why));
  EXPECT_EQ(why, "none of the 4 measured designs kept its overshoot within 1.00 %");
  const std::vector<campaign_design_summary> unmeasured{design(60, std::nullopt, std::nullopt, 500.0)};
  EXPECT_FALSE(choose_design(unmeasured, r, why));
  EXPECT_NE(why.find("\"validate\": true"), std::string::npos) << why;
}

TEST(SelectionRule, TargetBandwidthTakesTheNearestOnTheIdentifiedModel) {
  const std::vector<campaign_design_summary> designs{design(30, std::nullopt, std::nullopt, 900.0),
                                                     design(45, std::nullopt, std::nullopt, 700.0),
                                                     design(60, std::nullopt, std::nullopt, 500.0)};
  selection_rule r = selection_rule::from_json(json{{"rule", "target_bandwidth"}, {"bandwidth_hz", 650.0 / (2 * M_PI)}},
                                               "select");
  std::string why;
  const auto c = choose_design(designs, r, why);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->design.phase_margin_deg, 45.0);
  EXPECT_FALSE(choose_design({design(45, 1.0, 1.0, std::nullopt)}, r, why));
  EXPECT_NE(why.find("no design has a bandwidth on the identified model"), std::string::npos) << why;
}

// Seed 1 step 5 as a rule: the stage runs the search, at its one phase margin
// over [min, max] of its delays; a request it cannot search is refused naming
// the field, before anything starts.
TEST(CascadeRequest, TheDelaySearchRuleMakesTheStageSearchAndRefusesWhatItCannotSearch) {
  json j = valid_cascade();
  j["current"]["phase_margins_deg"] = {60};
  j["current"]["delays_samples"] = {1, 9};
  j["current"]["select"] = {{"rule", "delay_search"}, {"bandwidth_hz", 400}};
  j["current"]["validate"] = false;  // the rule needs no step (the found design is stepped when asked)
  const cascade_request c = cascade_request::from_json(j);
  EXPECT_EQ(c.current_select.rule, selection_rule::kind::delay_search);
  EXPECT_EQ(c.current.delay_search_bandwidth_hz, 400.0);
  EXPECT_FALSE(c.speed[0].request.delay_search_bandwidth_hz);  // the speed stage keeps its grid
  EXPECT_EQ(c.current_select.to_json(), (json{{"rule", "delay_search"}, {"bandwidth_hz", 400.0}}));
  const cascade_request again = cascade_request::from_json(c.to_json());
  EXPECT_EQ(again.to_json(), c.to_json());
  EXPECT_EQ(again.current.delay_search_bandwidth_hz, 400.0);
  // The campaign request carries it (the store's record, a single loop's request).
  EXPECT_EQ(c.current.to_json()["delay_search"], (json{{"bandwidth_hz", 400.0}}));
  EXPECT_EQ(campaign_request::from_json(c.current.to_json()).delay_search_bandwidth_hz, 400.0);

  struct bad_case {
    const char* pointer;
    json value;
    const char* starts_with;
  };
  const bad_case cases[] = {
      {"/current/phase_margins_deg", json{60, 45},
       "current.phase_margins_deg: the delay search (seed 1 step 5) designs at one phase margin: expected exactly one, "
       "got [60.0,45.0]"},
      {"/current/delays_samples", json{3, 3},
       "current.delays_samples: the delay search bisects over the whole samples in [min, max]: expected two different "
       "delays, got [3,3]"},
      {"/current/select/bandwidth_hz", -1, "current.select.bandwidth_hz: the delay_search rule needs a target in (0"},
      {"/current/delay_search", json{{"bandwidth_hz", 400}}, "current.delay_search: a cascade stage asks for the search"},
      {"/delay_search", json{{"bandwidth_hz", 400}}, "delay_search: a cascade stage asks for the search"},
  };
  for (const auto& bad : cases) {
    json k = j;
    k[json::json_pointer(bad.pointer)] = bad.value;
    EXPECT_EQ(refusal(k).rfind(bad.starts_with, 0), 0u) << bad.pointer << " gave: " << refusal(k);
  }
  // The common select applies to every stage: the speed stage's two margins are refused by name.
  json common = valid_cascade();
  common["select"] = {{"rule", "delay_search"}, {"bandwidth_hz", 400}};
  common["current"]["phase_margins_deg"] = {60};
  common["speed"]["delays_samples"] = {3, 5};
  common["speed"]["phase_margins_deg"] = {60, 45};
  EXPECT_EQ(refusal(common).rfind("speed.phase_margins_deg: the delay search", 0), 0u) << refusal(common);
  // A single loop's request asks for it by its own field.
  const json single{{"rig_id", "bench1"}, {"loop", "current_d"}, {"phase_margins_deg", {60, 45}},
                    {"delay_search", {{"bandwidth_hz", 400}}}};
  try {
    campaign_request::from_json(single);
    ADD_FAILURE() << "two margins accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("phase_margins_deg: the delay search", 0), 0u) << e.what();
  }
  json unknown = single;
  unknown["phase_margins_deg"] = {60};
  unknown["delay_search"]["bandwith_hz"] = 1;
  EXPECT_THROW(campaign_request::from_json(unknown), std::invalid_argument);
  unknown["delay_search"].erase("bandwith_hz");
  const selection_rule searched = single_loop_rule(campaign_request::from_json(unknown));
  EXPECT_EQ(searched.rule, selection_rule::kind::delay_search);
  EXPECT_EQ(searched.target_bandwidth_hz, 400.0);
  unknown.erase("delay_search");
  EXPECT_EQ(single_loop_rule(campaign_request::from_json(unknown)).rule, selection_rule::kind::fastest_within_overshoot);
}

TEST(SelectionRule, DelaySearchTakesTheDesignTheSearchFoundAndSaysWhyNone) {
  std::vector<campaign_design_summary> designs{design(60, std::nullopt, std::nullopt, 2600.0),
                                               design(60, std::nullopt, std::nullopt, 2300.0),
                                               design(60, std::nullopt, std::nullopt, 1900.0)};
  for (int i = 0; i < 3; ++i) designs[i].delay_samples = 1 + 2 * i;  // the probes 1, 3, 5
  const selection_rule r = selection_rule::from_json(json{{"rule", "delay_search"}, {"bandwidth_hz", 350.0}}, "select");
  delay_search_report search;
  search.target_bandwidth_rad_s = 2 * M_PI * 350.0;
  search.min_delay_samples = 1;
  search.max_delay_samples = 5;
  search.probes.resize(3);
  search.delay_samples = 3;
  std::string why;
  const auto c = choose_design(designs, r, why, &search);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->design.delay_samples, 3);
  EXPECT_EQ(c->reason, "the longest delay whose design at 60 deg has a bandwidth on the identified model >= the target "
                       "350 Hz: delay 3 samples, 366.1 Hz (3 relay tests for the 5 delays in [1, 5] samples)");
  search.delay_samples.reset();
  search.failure_reason = "bandwidth: the shortest delay (1 samples) already gives ...";
  EXPECT_FALSE(choose_design(designs, r, why, &search));
  EXPECT_EQ(why.rfind("no delay meets the target 350 Hz: bandwidth: the shortest delay", 0), 0u) << why;
  // A stored grid, or a campaign that ran no search: nothing to choose from.
  EXPECT_FALSE(choose_design(designs, r, why));
  EXPECT_NE(why.find("ran a grid"), std::string::npos) << why;
}

}  // namespace
}  // namespace relayrig::rig
