// The firmware's Smith predictor (seed 2 section III; ctrl_command_t.smith_model_*):
// the scalar loop and the d-axis current loop stepped through the controller
// against an offline simulation written out here, model error and output limit
// included, and the command's fields validated by name.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "control/pi_controller.hpp"
#include "firmware/controller.hpp"

namespace relayrig::firmware {
namespace {

constexpr double kTs = 80e-6;  // [s] the firmware's default current-loop period

// k/(s + p) e^{-H s} sampled by a ZOH (modified z-transform), H = (d + theta) T:
// y[n+1] = a y[n] + b_c u[n-d] + b_p u[n-d-1], b_c = (k/p)(1 - e^{-p (1-theta) T}),
// b_p = (k/p)(e^{-p (1-theta) T} - e^{-p T}). Written out, with its input history.
struct sampled_first_order {
  double a, b_c, b_p;
  int d;
  std::vector<double> inputs;
  double y = 0.0;
  sampled_first_order(double k, double p, double dead_time_s) {
    const double samples = dead_time_s / kTs;
    d = static_cast<int>(std::floor(samples + 1e-9));
    double theta = samples - d;
    if (theta < 1e-9) theta = 0.0;
    a = std::exp(-p * kTs);
    const double late = std::exp(-p * (1.0 - theta) * kTs);
    b_c = k / p * (1.0 - late);
    b_p = k / p * (late - a);
  }
  double past(int back) const {
    const int i = static_cast<int>(inputs.size()) - 1 - back;
    return i >= 0 ? inputs[i] : 0.0;
  }
  void step(double u) {
    inputs.push_back(u);
    y = a * y + b_c * past(d) + b_p * past(d + 1);
  }
};

// The loop the firmware should run: the Tustin PI (with its limit and
// anti-windup) on r - (y + y_m0 - y_md), both models driven by the limited output.
struct offline_smith_loop {
  control::pi_controller pi;
  sampled_first_order free, delayed, plant;
  offline_smith_loop(const ctrl_command_t& c, double k, double p, double dead_time_s)
      : free(c.smith_model_k, c.smith_model_p_rad_s, 0.0),
        delayed(c.smith_model_k, c.smith_model_p_rad_s, c.smith_model_dead_time_s - 0.5 * kTs),
        plant(k, p, dead_time_s) {
    pi.configure(control::pi_gains::from_kp_ki(c.current_kp, c.current_ki), kTs, c.voltage_limit_v);
  }
  double step(double r) {
    const double u = pi.step(r - (plant.y + free.y - delayed.y));
    free.step(u);
    delayed.step(u);
    plant.step(u);
    return u;
  }
};

ctrl_command_t smith_step(std::int8_t loop, double voltage_limit_v) {
  ctrl_command_t c{};
  c.request_id = 42;
  c.mode = ctrl_command_t::MODE_STEP;
  c.loop = loop;
  // seed 2 eq. 14 on 500/(s + 250), zeta = 0.7, omega_n = 3000 rad/s: K_p = (2 zeta omega_n - p)/k, K_i = omega_n^2/k.
  c.current_kp = (2.0 * 0.7 * 3000.0 - 250.0) / 500.0;
  c.current_ki = 3000.0 * 3000.0 / 500.0;
  c.current_limit_a = 20.0;
  c.voltage_limit_v = voltage_limit_v;
  c.step_amplitude = 1.0;
  c.record_samples = 0;
  // The fit of a loop with 1.9 samples of dead time: h = 1.9 T + T/2.
  c.smith_model_k = 500.0;
  c.smith_model_p_rad_s = 250.0;
  c.smith_model_dead_time_s = 2.4 * kTs;
  return c;
}

// The true plant differs from the model: gain 15 % high, pole 30 % low, 2.3
// samples of dead time where the model has 1.9.
constexpr double kTrueK = 575.0, kTrueP = 175.0, kTrueDeadTime = 2.3 * kTs;

TEST(SmithPredictor, TheScalarLoopFollowsTheOfflineSimulationWithAModelErrorAndAtTheLimit) {
  // 200 V: linear; 4 V: the first samples saturate (K_p = 7.9 V/A on a 1 A step),
  // and the models must see the limited output, as the plant does.
  for (const double limit : {200.0, 4.0}) {
    controller ctrl({});
    const ctrl_command_t c = smith_step(ctrl_command_t::LOOP_SCALAR, limit);
    ctrl_ack_t ack{};
    ctrl.command(c, ack);
    ASSERT_TRUE(ack.accepted) << ack.reason;
    offline_smith_loop offline(c, kTrueK, kTrueP, kTrueDeadTime);
    sampled_first_order plant(kTrueK, kTrueP, kTrueDeadTime);
    bool saturated = false;
    for (int n = 0; n < 1500; ++n) {
      scalar_sensors_t s{};
      s.step = n;
      s.y = plant.y;
      scalar_actuation_t a{};
      ctrl.step_scalar(s, a);
      const double expected = offline.step(1.0);
      ASSERT_NEAR(a.u, expected, 1e-9 * (1.0 + std::abs(expected))) << "limit " << limit << ", sample " << n;
      saturated = saturated || std::abs(a.u) >= limit;
      plant.step(a.u);
    }
    EXPECT_EQ(saturated, limit < 10.0) << limit;
    EXPECT_NEAR(plant.y, 1.0, 1e-6) << limit;  // the integral removes the model's error at rest
  }
}

TEST(SmithPredictor, TheDAxisCurrentLoopFollowsTheOfflineSimulation) {
  controller ctrl({});
  const ctrl_command_t c = smith_step(ctrl_command_t::LOOP_CURRENT_D, 200.0);
  ctrl_ack_t ack{};
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  offline_smith_loop offline(c, kTrueK, kTrueP, kTrueDeadTime);
  sampled_first_order plant(kTrueK, kTrueP, kTrueDeadTime);
  for (int n = 0; n < 1500; ++n) {
    // Rotor at 0 rad (locked): i_d = i_alpha = i_a, i_b = i_c = -i_a/2, i_q = 0.
    phase_sensors_t s{};
    s.step = n;
    s.phase_current_a[0] = plant.y;
    s.phase_current_a[1] = s.phase_current_a[2] = -0.5 * plant.y;
    s.dc_link_v = 270.0;
    phase_actuation_t a{};
    ctrl.step_phase(s, a);
    // v_d = v_alpha at 0 rad (the zero sequence cancels in the Clarke transform).
    const double vd = (2.0 * a.phase_voltage_v[0] - a.phase_voltage_v[1] - a.phase_voltage_v[2]) / 3.0;
    const double vq = (a.phase_voltage_v[1] - a.phase_voltage_v[2]) / std::sqrt(3.0);
    const double expected = offline.step(1.0);
    ASSERT_NEAR(vd, expected, 1e-9 * (1.0 + std::abs(expected))) << "sample " << n;
    ASSERT_NEAR(vq, 0.0, 1e-9) << "sample " << n;  // the q axis runs its PI alone, on i_q = 0
    plant.step(vd);
  }
  EXPECT_NEAR(plant.y, 1.0, 1e-6);
}

TEST(SmithPredictor, APerfectModelRemovesTheDeadTimeFromTheLoop) {
  // Plant = model: the PI's output is the delay-free loop's, sample for sample.
  controller with({}), without({});
  ctrl_command_t c = smith_step(ctrl_command_t::LOOP_SCALAR, 200.0);
  ctrl_command_t plain = c;
  plain.smith_model_k = plain.smith_model_p_rad_s = plain.smith_model_dead_time_s = 0.0;
  ctrl_ack_t ack{};
  with.command(c, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  without.command(plain, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  sampled_first_order delayed(500.0, 250.0, 1.9 * kTs), free(500.0, 250.0, 0.0);
  for (int n = 0; n < 800; ++n) {
    scalar_sensors_t s{}, f{};
    s.step = f.step = n;
    s.y = delayed.y;
    f.y = free.y;
    scalar_actuation_t a{}, b{};
    with.step_scalar(s, a);
    without.step_scalar(f, b);
    ASSERT_NEAR(a.u, b.u, 1e-9 * (1.0 + std::abs(b.u))) << "sample " << n;
    delayed.step(a.u);
    free.step(b.u);
  }
}

TEST(SmithPredictor, CommandFieldsAreValidatedByName) {
  controller_config cfg;
  ctrl_command_t c = smith_step(ctrl_command_t::LOOP_CURRENT_Q, 200.0);
  EXPECT_EQ(validate(c, cfg), "");
  auto reason = [&](auto change) {
    ctrl_command_t x = c;
    change(x);
    return validate(x, cfg);
  };
  auto starts = [](const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; };
  EXPECT_TRUE(starts(reason([](auto& x) { x.smith_model_k = NAN; }), "smith_model_k: expected a finite number"));
  EXPECT_TRUE(starts(reason([](auto& x) { x.smith_model_dead_time_s = INFINITY; }), "smith_model_dead_time_s: expected a finite"));
  EXPECT_TRUE(starts(reason([](auto& x) { x.loop = ctrl_command_t::LOOP_SPEED; }),
                     "smith_model_k: the Smith predictor acts on a current loop or the scalar loop, not on the speed loop"));
  EXPECT_TRUE(starts(reason([](auto& x) { x.mode = ctrl_command_t::MODE_RELAY, x.relay_amplitude = 1.0; }),
                     "smith_model_k: a relay test identifies the plant itself"));
  EXPECT_EQ(reason([](auto& x) { x.smith_model_k = 0.0; }), "smith_model_k: expected the model's gain k != 0, got 0");
  EXPECT_TRUE(starts(reason([](auto& x) { x.smith_model_p_rad_s = 0.0; }), "smith_model_p_rad_s: expected the model's pole p > 0"));
  EXPECT_TRUE(starts(reason([](auto& x) { x.smith_model_dead_time_s = -1e-4; }), "smith_model_dead_time_s: expected the fitted dead time h > 0"));
  // In samples (the firmware's T_s): h - T_s/2 within 0..1024 samples.
  EXPECT_TRUE(starts(reason([](auto& x) { x.smith_model_dead_time_s = 0.2 * kTs; }), "smith_model_dead_time_s: expected T_s/2"));
  EXPECT_TRUE(starts(reason([](auto& x) { x.smith_model_dead_time_s = 1025.0 * kTs; }), "smith_model_dead_time_s: expected T_s/2"));
  EXPECT_EQ(reason([](auto& x) { x.smith_model_dead_time_s = 0.5 * kTs; }), "");
  EXPECT_EQ(reason([](auto& x) { x.smith_model_dead_time_s = 1024.5 * kTs; }), "");
  // All three zero: no predictor, on any loop and in any mode.
  EXPECT_EQ(reason([](auto& x) {
              x.smith_model_k = x.smith_model_p_rad_s = x.smith_model_dead_time_s = 0.0;
              x.loop = ctrl_command_t::LOOP_SPEED;
            }),
            "");
  // The gate refuses it with the reason, and the mode in force stays.
  controller ctrl({});
  ctrl_ack_t ack{};
  ctrl_command_t bad = c;
  bad.smith_model_dead_time_s = 0.1 * kTs;
  ctrl.command(bad, ack);
  EXPECT_FALSE(ack.accepted);
  EXPECT_TRUE(starts(ack.reason, "smith_model_dead_time_s:")) << ack.reason;
  EXPECT_FALSE(ctrl.armed());
}

}  // namespace
}  // namespace relayrig::firmware
