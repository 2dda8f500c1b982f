// The one campaign engine (tuner::run_relay_campaign) behind its experiment-
// runner seam: what it asks of a runner, in which order it reports, and what
// "achieved" means. A scripted runner (a unit test of the engine alone) and the
// simulated runner on seed 1's plant; the bus runner has its own tests over
// the real bus (tests/rig/test_campaign_over_bus.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "tuner/campaign.hpp"
#include "tuner/closed_loop.hpp"

namespace relayrig::tuner {
namespace {

constexpr double pi = std::numbers::pi;
const first_order_plant seed_plant{500.0, 250.0, 0.0};  // seed 1 eq. 22
constexpr double ts = 80e-6;

struct scripted_point {
  int delay = 0;
  std::optional<nyquist_point> point;  // empty: not identified
  std::optional<nyquist_point> estimate(nyquist_estimator) const { return point; }
};
struct scripted_check {
  double kp = 0.0;
};

// Points on seed 1's plant with the inserted delay's phase, an unusable one at delay 4.
struct scripted_runner {
  using point = scripted_point;
  using validation = scripted_check;
  std::vector<std::string>* log;
  sampled_plant_loop truth_loop{seed_plant, ts};
  point identify(int m) {
    log->push_back("identify " + std::to_string(m));
    if (m == 4) return {m, std::nullopt};
    const double w = 2 * pi / ((4.0 * m + 16.0) * ts);
    std::complex<double> g = truth_loop.response(w);
    return {m, to_nyquist_point(w, g)};
  }
  const true_loop* truth(const point&) const { return &truth_loop; }
  bool predict_step() const { return false; }
  std::optional<scripted_check> validate(const point& p, const campaign_design<scripted_check>& d) {
    log->push_back("validate " + std::to_string(p.delay) + " pm " + std::to_string(static_cast<int>(d.phase_margin_deg)));
    return scripted_check{d.design.gains.kp};
  }
};

struct logging_observer {
  std::vector<std::string>* log;
  void identified(const scripted_point& p) { log->push_back("identified " + std::to_string(p.delay)); }
  void designed(const scripted_point& p, const campaign_design<scripted_check>& d) {
    log->push_back("designed " + std::to_string(p.delay) + " pm " + std::to_string(static_cast<int>(d.phase_margin_deg)) +
                   (d.scored && !d.scored->loop.frequency.empty() ? " curves" : ""));
  }
  void validated(const scripted_point& p, const campaign_design<scripted_check>& d) {
    log->push_back("validated " + std::to_string(p.delay) + " kp " + (d.validation ? "set" : "unset"));
  }
  void finished(const campaign_point_of<scripted_point, scripted_check>& pt) {
    log->push_back("finished " + std::to_string(pt.loop_delay_samples) + " designs " + std::to_string(pt.designs.size()));
  }
};

TEST(CampaignEngine, AsksTheRunnerPointByPointAndReportsEachStepInOrder) {
  std::vector<std::string> log;
  scripted_runner runner{&log};
  const campaign_grid grid{{2, 4, 6}, {60.0, 30.0}, nyquist_estimator::fourier, true, true};
  const auto table = run_relay_campaign(runner, grid, logging_observer{&log});
  const std::vector<std::string> expected{
      "identify 2", "identified 2",
      "designed 2 pm 60 curves", "validate 2 pm 60", "validated 2 kp set",
      "designed 2 pm 30", "validate 2 pm 30", "validated 2 kp set", "finished 2 designs 2",
      "identify 4", "identified 4", "finished 4 designs 0",  // not identified: nothing designed
      "identify 6", "identified 6",
      "designed 6 pm 60 curves", "validate 6 pm 60", "validated 6 kp set",
      "designed 6 pm 30", "validate 6 pm 30", "validated 6 kp set", "finished 6 designs 2"};
  EXPECT_EQ(log, expected);
  ASSERT_EQ(table.points.size(), 3u);
  EXPECT_TRUE(table.points[1].designs.empty());
  ASSERT_TRUE(table.points[0].designs[0].validation.has_value());
  EXPECT_EQ(table.points[0].designs[0].validation->kp, table.points[0].designs[0].design.gains.kp);
  // Two identified points at distinct frequencies of a delay-free first-order
  // plant: the fit recovers it.
  ASSERT_TRUE(table.model.has_value());
  EXPECT_NEAR(table.model->model.k / seed_plant.k, 1.0, 0.02);
}

TEST(CampaignEngine, WithoutValidationTheRunnerIsNeverAskedToTest) {
  std::vector<std::string> log;
  scripted_runner runner{&log};
  run_relay_campaign(runner, {{2}, {45.0}, nyquist_estimator::fourier, false, false});
  for (const auto& line : log) EXPECT_EQ(line.rfind("validate", 0), std::string::npos) << line;
}

// "Achieved" has one meaning: the exact sampled loop of the firmware's Tustin
// PI, the same figure evaluate_pi_loop gives the sampled loop directly.
TEST(CampaignEngine, AchievedIsTheExactSampledLoopOfTheTustinPi) {
  const auto table = run_campaign(seed_plant,
                                  [] {
                                    relay_experiment_config c;
                                    c.sample_time_s = ts;
                                    c.relay_amplitude = 5.0;
                                    c.filter_tc_s = ts / 0.3;
                                    return c;
                                  }(),
                                  {1, 5, 9}, {60.0, 30.0}, nyquist_estimator::fourier);
  int checked = 0;
  for (const auto& pt : table.points)
    for (const auto& d : pt.designs) {
      ASSERT_TRUE(d.design.reachable);
      evaluation_options o;
      o.sample_time_s = ts;
      const auto direct = evaluate_pi_loop(seed_plant, d.design.gains.kp, d.design.gains.ki, o);
      ASSERT_TRUE(d.achieved_phase_margin_deg && direct.margins.phase_margin_deg);
      EXPECT_DOUBLE_EQ(*d.achieved_phase_margin_deg, *direct.margins.phase_margin_deg);
      EXPECT_DOUBLE_EQ(*d.achieved_bandwidth_rad_s, *direct.bandwidth_rad_s);
      // The Fourier point is exact for the sampled plant; the Tustin PI's warping leaves < 0.5 deg.
      EXPECT_NEAR(*d.achieved_phase_margin_deg, d.phase_margin_deg, 0.5);
      ++checked;
    }
  EXPECT_EQ(checked, 6);
}

// Seed 1 step 5's bisection alone, behind its probe callback (the simulated
// search and the rig's share it): a scripted bandwidth per delay.
struct scripted_bandwidths {
  std::map<int, std::optional<double>> by_delay;
  std::vector<int> asked;
  delay_probe operator()(int m) {
    asked.push_back(m);
    delay_probe p;
    p.bandwidth_rad_s = by_delay.count(m) ? by_delay.at(m) : std::nullopt;
    if (!p.bandwidth_rad_s) p.why_none = "not identified";
    return p;
  }
};

TEST(DelayBisection, FindsTheLongestDelayMeetingTheTargetProbingEachDelayOnce) {
  scripted_bandwidths s;
  for (int m = 1; m <= 9; ++m) s.by_delay[m] = 1000.0 / m;  // decreasing in M
  for (int target_m = 1; target_m <= 9; ++target_m) {
    s.asked.clear();
    // Just below the bandwidth at target_m: target_m meets it, target_m + 1 does not.
    const auto r = bisect_delay_for_bandwidth(std::ref(s), 1000.0 / target_m - 1e-9, 1, 9);
    ASSERT_TRUE(r.found) << r.failure_reason;
    EXPECT_EQ(r.loop_delay_samples, target_m);
    EXPECT_TRUE(r.monotone);
    // m_min first, then m_max, each delay once, and at most 2 + ceil(log2(8)) tests for 9 delays.
    EXPECT_EQ(s.asked.front(), 1);
    EXPECT_EQ(s.asked.at(1), 9);
    EXPECT_EQ(std::set<int>(s.asked.begin(), s.asked.end()).size(), s.asked.size());
    EXPECT_LE(s.asked.size(), 5u) << "target at " << target_m;
    EXPECT_EQ(r.probes.size(), s.asked.size());
  }
}

TEST(DelayBisection, SaysWhyNoDelayMeetsTheTargetAndFlagsANonMonotoneBandwidth) {
  scripted_bandwidths s;
  for (int m = 1; m <= 9; ++m) s.by_delay[m] = 1000.0 / m;
  auto r = bisect_delay_for_bandwidth(std::ref(s), 2000.0, 1, 9);
  EXPECT_FALSE(r.found);
  EXPECT_EQ(s.asked, std::vector<int>{1});  // the shortest delay misses it: nothing longer can meet it
  EXPECT_EQ(r.failure_reason.rfind("bandwidth: the shortest delay (1 samples) already gives 1000 rad/s (159.2 Hz) < the "
                                   "target 2000 rad/s (318.3 Hz)", 0), 0u) << r.failure_reason;
  s.by_delay[1] = std::nullopt;
  r = bisect_delay_for_bandwidth(std::ref(s), 100.0, 1, 9);
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.failure_reason, "delay 1 samples: not identified");
  // A bump the bisection steps over: the answer stands, and the probes say it may not be the longest.
  s.by_delay[1] = 1000.0;
  s.by_delay[5] = 1100.0;
  r = bisect_delay_for_bandwidth(std::ref(s), 150.0, 1, 9);
  ASSERT_TRUE(r.found);
  EXPECT_EQ(r.loop_delay_samples, 6);  // 1000/6 >= 150 > 1000/7
  EXPECT_FALSE(r.monotone);
  EXPECT_THROW(bisect_delay_for_bandwidth(std::ref(s), 1.0, 5, 4), std::invalid_argument);
}

}  // namespace
}  // namespace relayrig::tuner
