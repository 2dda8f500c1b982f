// The emulated DSP firmware: PI with anti-windup, the relay test of seed 1
// Fig. 5, field-oriented transforms and command validation.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "firmware/command_gate.hpp"
#include "firmware/controller.hpp"
#include "control/pi_controller.hpp"
#include "control/relay.hpp"

namespace relayrig::firmware {
namespace {

using control::pi_controller;
using control::relay_sample;
using control::relay_test;

constexpr double kTs = 80e-6;  // [s] seed 1 section 4.2

// Exact ZOH discretisation of k/(s + p): y[n+1] = a y[n] + (k/p)(1 - a) u[n], a = e^{-p T_s}.
struct zoh_first_order {
  double k, p, ts, y = 0.0;
  double step(double u) {
    const double a = std::exp(-p * ts);
    y = a * y + k / p * (1.0 - a) * u;
    return y;
  }
};

TEST(PiController, IntegralOfAConstantErrorGrowsAtKi) {
  pi_controller pi;
  pi.configure(control::pi_gains::from_kp_ki(2.0, 100.0), 1e-3, 1e9);
  double u = 0.0;
  for (int n = 0; n < 1000; ++n) u = pi.step(1.0);
  // Tustin integral of e = 1 over 1000 samples from e[-1] = 0: K_i T_s (1000 - 0.5).
  EXPECT_NEAR(u, 2.0 + 100.0 * 1e-3 * 999.5, 1e-9);
}

TEST(PiController, SaturatedOutputDoesNotWindUp) {
  pi_controller pi;
  pi.configure(control::pi_gains::from_kp_ki(1.0, 1000.0), 1e-3, 5.0);
  for (int n = 0; n < 10000; ++n) EXPECT_LE(pi.step(10.0), 5.0);
  EXPECT_LE(pi.integral(), 5.0);
  // After the error reverses, the output leaves the limit at once (no wound-up integral to unwind).
  EXPECT_LT(pi.step(-10.0), 0.0);
}

TEST(RelayTest, TustinFilterHasThePoleAndGainOfSeed1Eq20) {
  // T_f = T_s / 0.3 (seed 1 eq. 19 with lg 0.5 ~ -0.3): pole 0.7391, gain 0.1304 on (z + 1).
  relay_test relay;
  relay.start({1.0, 0.0, 0, kTs / 0.3}, kTs);
  const relay_sample first = relay.step(1.0);   // ef[0] = b (1 + 0)
  const relay_sample second = relay.step(0.0);  // ef[1] = a ef[0] + b (0 + 1)
  const double b = first.input;
  const double a = (second.input - b) / b;
  EXPECT_NEAR(b, 0.1304, 5e-5);
  EXPECT_NEAR(a, 0.7391, 5e-5);
}

TEST(RelayTest, DelayLineDelaysByWholeSamples) {
  relay_test relay;
  relay.start({1.0, 0.0, 3, 0.0}, kTs);
  std::vector<double> in;
  for (int n = 0; n < 6; ++n) in.push_back(relay.step(n == 0 ? -1.0 : 0.0).input);
  EXPECT_EQ(in, (std::vector<double>{0, 0, 0, -1, 0, 0}));
}

TEST(RelayTest, StartsAtPlusUAndHoldsItsOutputWhileTheInputIsZero) {
  relay_test relay;
  relay.start({5.0, 0.0, 0, 0.0}, kTs);
  EXPECT_EQ(relay.step(0.0).output, 5.0);
  EXPECT_EQ(relay.step(-1.0).output, -5.0);
  EXPECT_EQ(relay.step(0.0).output, -5.0);  // no sign change: keeps -U
  EXPECT_EQ(relay.step(2.0).output, 5.0);
}

TEST(RelayTest, ReproducesTheOscillationPeriodsOfSeed1Table1) {
  // 500/(s + 250) at 80 us, tau = 80..720 us (M = 1, 3, 5, 7, 9), T_f = T_s/0.3:
  // Table 1's frequencies 781.25 ... 271.74 Hz are periods of 16, 24, 32, 40, 46 samples.
  const int delays[] = {1, 3, 5, 7, 9};
  const int periods[] = {16, 24, 32, 40, 46};
  for (int i = 0; i < 5; ++i) {
    relay_test relay;
    relay.start({5.0, 0.0, delays[i], kTs / 0.3}, kTs);
    zoh_first_order plant{500.0, 250.0, kTs};
    std::vector<int> rising;
    double u_prev = 5.0;
    for (int n = 0; n < 20000; ++n) {
      const double u = relay.step(0.0 - plant.y).output;
      if (u > 0 && u_prev < 0) rising.push_back(n);
      u_prev = u;
      plant.step(u);
    }
    ASSERT_GE(rising.size(), 10u);
    EXPECT_EQ(rising[rising.size() - 1] - rising[rising.size() - 2], periods[i]) << "M = " << delays[i];
    EXPECT_EQ(rising[rising.size() - 2] - rising[rising.size() - 3], periods[i]) << "M = " << delays[i];
  }
}

ctrl_command_t valid_command() {
  ctrl_command_t c{};
  c.request_id = 1;
  c.mode = ctrl_command_t::MODE_CLOSED_LOOP;
  c.loop = ctrl_command_t::LOOP_SCALAR;
  c.current_kp = 3.157;
  c.current_ki = 3.157 * 1388.0;
  c.current_limit_a = 20.0;
  c.voltage_limit_v = 100.0;
  c.reference = 1.0;
  return c;
}

TEST(CommandValidation, NonFiniteGainIsRefusedNamingTheField) {
  auto c = valid_command();
  c.current_kp = std::nan("");
  const std::string reason = validate(c);
  EXPECT_EQ(reason.rfind("current_kp:", 0), 0u) << reason;
  EXPECT_NE(reason.find("nan"), std::string::npos) << reason;
}

TEST(CommandValidation, RelayNeedsAPositiveAmplitudeAndABoundedDelay) {
  auto c = valid_command();
  c.mode = ctrl_command_t::MODE_RELAY;
  c.relay_amplitude = 0.0;
  EXPECT_EQ(validate(c).rfind("relay_amplitude:", 0), 0u);
  c.relay_amplitude = 5.0;
  c.relay_delay_samples = control::kMaxDelaySamples + 1;
  EXPECT_EQ(validate(c).rfind("relay_delay_samples:", 0), 0u);
  c.relay_delay_samples = 5;
  EXPECT_EQ(validate(c), "");
  c.mode = 9;
  EXPECT_EQ(validate(c).rfind("mode:", 0), 0u);
}

TEST(Controller, RefusedCommandLeavesTheActiveModeUnchanged) {
  controller ctrl({});
  ctrl_ack_t ack{};
  auto c = valid_command();
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted);
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  ctrl.step_scalar(s, a);
  c.voltage_limit_v = -1.0;
  c.request_id = 2;
  ctrl.command(c, ack);
  EXPECT_FALSE(ack.accepted);
  EXPECT_EQ(ack.request_id, 2);
  s.step = 1;
  ctrl.step_scalar(s, a);
  EXPECT_EQ(ctrl.active().request_id, 1);
  EXPECT_EQ(ctrl.active().voltage_limit_v, 100.0);
}

TEST(Controller, ClosedScalarLoopRemovesTheSteadyStateError) {
  controller ctrl({});
  ctrl_ack_t ack{};
  ctrl.command(valid_command(), ack);
  zoh_first_order plant{500.0, 250.0, kTs};
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  for (int n = 0; n < 5000; ++n) {
    s.step = n;
    s.y = plant.y;
    ctrl.step_scalar(s, a);
    plant.step(a.u);
  }
  EXPECT_NEAR(plant.y, 1.0, 1e-6);  // integral action; the loop settles within ~2 ms
}

TEST(Controller, NonFiniteMeasurementDisarms) {
  controller ctrl({});
  ctrl_ack_t ack{};
  ctrl.command(valid_command(), ack);
  scalar_sensors_t s{};
  s.y = std::numeric_limits<double>::infinity();
  scalar_actuation_t a{};
  a.u = 3.0;
  ctrl.step_scalar(s, a);
  EXPECT_EQ(a.enable, 0);
  EXPECT_EQ(a.u, 0.0);
}

TEST(Controller, TestRecordComesInBlocksOf64AndEnds) {
  controller ctrl({});
  ctrl_ack_t ack{};
  auto c = valid_command();
  c.mode = ctrl_command_t::MODE_RELAY;
  c.relay_amplitude = 5.0;
  c.record_samples = 150;
  ctrl.command(c, ack);
  zoh_first_order plant{500.0, 250.0, kTs};
  std::vector<int> counts;
  std::vector<std::int64_t> first_steps;
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  for (int n = 0; n < 400; ++n) {
    s.step = n;
    s.y = plant.y;
    ctrl.step_scalar(s, a);
    plant.step(a.u);
    if (ctrl.record_ready()) {
      counts.push_back(ctrl.record_block().count);
      first_steps.push_back(ctrl.record_block().first_step);
      EXPECT_EQ(ctrl.record_block().last_block, counts.size() == 3 ? 1 : 0);
      ctrl.record_taken();
    }
  }
  EXPECT_EQ(counts, (std::vector<int>{64, 64, 22}));
  EXPECT_EQ(first_steps, (std::vector<std::int64_t>{0, 64, 128}));
}

TEST(Controller, ParkTransformRecoversDqCurrentsAtAnyAngle) {
  controller ctrl({});
  ctrl_ack_t ack{};
  auto c = valid_command();
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  ctrl.command(c, ack);
  const double id = 1.5, iq = -2.5;
  for (double theta : {0.0, 0.7, 2.0, 4.0, 6.0}) {
    // Inverse Park + inverse Clarke (amplitude invariant) to phase currents.
    const double ia = id * std::cos(theta) - iq * std::sin(theta);
    const double ib = id * std::cos(theta - 2 * std::numbers::pi / 3) - iq * std::sin(theta - 2 * std::numbers::pi / 3);
    const double ic = -ia - ib;
    phase_sensors_t s{};
    s.phase_current_a[0] = ia;
    s.phase_current_a[1] = ib;
    s.phase_current_a[2] = ic;
    s.rotor_angle_rad = theta;
    s.dc_link_v = 270.0;
    phase_actuation_t a{};
    ctrl.step_phase(s, a);
    EXPECT_NEAR(ctrl.id_a(), id, 1e-12) << theta;
    EXPECT_NEAR(ctrl.iq_a(), iq, 1e-12) << theta;
    EXPECT_EQ(a.inverter_enable, 1);
    // Min-max zero sequence: the highest and the lowest leg are symmetric about the midpoint.
    const auto [lo, hi] = std::minmax({a.phase_voltage_v[0], a.phase_voltage_v[1], a.phase_voltage_v[2]});
    EXPECT_NEAR(hi + lo, 0.0, 1e-9);
  }
}

}  // namespace
}  // namespace relayrig::firmware

namespace relayrig::firmware {
namespace {
// A relay test of 1000 samples on the single-channel loop.
ctrl_command_t scalar_relay_command(std::int64_t request_id) {
  auto c = valid_command();
  c.mode = ctrl_command_t::MODE_RELAY;
  c.relay_amplitude = 5.0;
  c.record_samples = 1000;
  c.request_id = request_id;
  return c;
}

TEST(Controller, RepeatedRequestIdIsAcknowledgedAgainWithoutRestartingTheTest) {
  controller ctrl({});
  ctrl_ack_t ack{};
  const auto c = scalar_relay_command(9);
  ctrl.command(c, ack);
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  for (int n = 0; n < 70; ++n) {
    s.step = n;
    ctrl.step_scalar(s, a);
    if (ctrl.record_ready()) ctrl.record_taken();
  }
  ctrl_ack_t again{};
  ctrl.command(c, again);  // the same request, re-sent
  EXPECT_TRUE(again.accepted);
  EXPECT_EQ(again.request_id, 9);
  EXPECT_EQ(again.effective_step, ack.effective_step);
  s.step = 70;
  ctrl.step_scalar(s, a);
  // Not re-latched: the record goes on from sample 70 (second block), not from 0.
  EXPECT_EQ(ctrl.record_block().first_step, 64);
  EXPECT_EQ(ctrl.record_block().count, 7);
}
}  // namespace
}  // namespace relayrig::firmware

// The lease (docs/lcm-contract.md, "Lease"): the controller keeps no clock; the
// service calls lapse() when a renewal is overdue, and the gate makes the lapse
// the cached answer so that a late renewal cannot re-arm.
namespace relayrig::firmware {
namespace {
TEST(Controller, LapsedLeaseDisablesAtTheNextStepBoundaryUnderTheSameRequest) {
  controller ctrl({});
  ctrl_ack_t ack{};
  const auto c = scalar_relay_command(41);
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  s.step = 100;
  ctrl.step_scalar(s, a);
  ASSERT_EQ(a.enable, 1);
  ASSERT_TRUE(ctrl.armed());
  EXPECT_EQ(ctrl.lapse(), 41);
  EXPECT_FALSE(ctrl.armed());
  s.step = 101;
  ctrl.step_scalar(s, a);
  EXPECT_EQ(a.enable, 0);
  EXPECT_EQ(a.u, 0.0);
  EXPECT_EQ(ctrl.active().mode, +ctrl_command_t::MODE_DISABLED);
  EXPECT_EQ(ctrl.active().request_id, 41);
  EXPECT_EQ(ctrl.last_step(), 101);
  EXPECT_FALSE(ctrl.record_ready());  // nothing more recorded
}

TEST(CommandGate, ALapsedLeaseBecomesTheAnswerToEveryLateRenewal) {
  command_gate gate({});
  const auto c = scalar_relay_command(7);
  ctrl_ack_t ack{};
  ASSERT_EQ(gate.take(c, ack), command_gate::verdict::hand_on);
  gate.accepted(c, 10, ack);
  ASSERT_EQ(gate.take(c, ack), command_gate::verdict::repeat);  // a keep-alive: the cached answer
  EXPECT_TRUE(ack.accepted);
  EXPECT_FALSE(gate.lapsed(8, 20, "lease: x", ack));  // not the command in force: nothing changes
  ASSERT_TRUE(gate.lapsed(7, 20, "lease: not renewed", ack));
  EXPECT_FALSE(ack.accepted);
  EXPECT_EQ(ack.applied.mode, +ctrl_command_t::MODE_DISABLED);
  ctrl_ack_t late{};
  ASSERT_EQ(gate.take(c, late), command_gate::verdict::repeat);
  EXPECT_FALSE(late.accepted);
  EXPECT_EQ(late.reason, "lease: not renewed");
  EXPECT_EQ(late.effective_step, 20);
}

// An emergency stop (or the campaign's own MODE_DISABLED) replaces the armed test; a lease renewal
// of that test still on its way, from this orchestrator or another, must not re-arm the controller.
TEST(CommandGate, ARenewalOfAReplacedCommandIsRefusedAndNeverReArms) {
  command_gate gate({});
  const auto relay = scalar_relay_command(7);
  ctrl_ack_t ack{};
  ASSERT_EQ(gate.take(relay, ack), command_gate::verdict::hand_on);
  gate.accepted(relay, 10, ack);
  auto stop = valid_command();
  stop.request_id = 9;
  stop.mode = ctrl_command_t::MODE_DISABLED;
  ASSERT_EQ(gate.take(stop, ack), command_gate::verdict::hand_on);
  gate.accepted(stop, 12, ack);
  ctrl_ack_t late{};
  ASSERT_EQ(gate.take(relay, late), command_gate::verdict::answer);  // before the fix: hand_on, re-armed
  EXPECT_FALSE(late.accepted);
  EXPECT_EQ(late.request_id, 7);
  EXPECT_EQ(late.reason.rfind("request_id: 7 was replaced by request 9", 0), 0u) << late.reason;
  EXPECT_EQ(late.applied.mode, +ctrl_command_t::MODE_DISABLED);
  // The stop's own re-sends still get its cached answer, and a new command is taken.
  ASSERT_EQ(gate.take(stop, ack), command_gate::verdict::repeat);
  EXPECT_TRUE(ack.accepted);
  EXPECT_EQ(ack.request_id, 9);
  ASSERT_EQ(gate.take(scalar_relay_command(11), ack), command_gate::verdict::hand_on);
}

TEST(CommandGate, LeaseOutsideZeroToSixtySecondsIsRefusedNamingTheField) {
  auto c = valid_command();
  for (double bad : {-1.0, 61.0, std::nan("")}) {
    c.lease_s = bad;
    EXPECT_EQ(validate(c).rfind("lease_s:", 0), 0u) << bad;
  }
  c.lease_s = 0.5;
  EXPECT_EQ(validate(c), "");
}

// The modulator's limit V_dc/sqrt 3 is the inverter's linear range: with the
// min-max zero sequence no leg leaves +-V_dc/2 at that vector length, and the
// line voltages still carry exactly the commanded dq vector.
TEST(Controller, VectorAtTheLimitKeepsEveryLegInsideHalfTheLink) {
  controller ctrl({});
  ctrl_ack_t ack{};
  auto c = valid_command();
  c.mode = ctrl_command_t::MODE_RELAY;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  c.relay_amplitude = 200.0;  // above V_dc/sqrt 3 = 155.9 V: the controller's vector limit acts
  c.voltage_limit_v = 300.0;
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  const double vdc = 270.0, v_max = vdc / std::numbers::sqrt3;
  for (double theta : {0.0, 0.3, 1.0, 2.2, 3.5, 5.9}) {
    phase_sensors_t s{};
    s.rotor_angle_rad = theta;
    s.dc_link_v = vdc;
    phase_actuation_t a{};
    ctrl.step_phase(s, a);
    for (double v : a.phase_voltage_v) EXPECT_LE(std::abs(v), 0.5 * vdc + 1e-9) << theta;
    // Park of the leg voltages (the zero sequence drops out) recovers |v_d| = V_dc/sqrt 3, v_q = 0
    // (theta_cmd = theta at standstill: no angle advance without speed).
    const double va = a.phase_voltage_v[0], vb = a.phase_voltage_v[1], vc = a.phase_voltage_v[2];
    const double v_alpha = (2.0 * va - vb - vc) / 3.0, v_beta = (vb - vc) / std::numbers::sqrt3;
    const double vd = std::cos(theta) * v_alpha + std::sin(theta) * v_beta;
    const double vq = -std::sin(theta) * v_alpha + std::cos(theta) * v_beta;
    EXPECT_NEAR(std::abs(vd), v_max, 1e-9) << theta;
    EXPECT_NEAR(vq, 0.0, 1e-9) << theta;
  }
}
}  // namespace
}  // namespace relayrig::firmware

namespace relayrig::firmware {
namespace {

// Contract 4: a plant fault ends the test record with the samples before it.
TEST(Controller, APlantFaultEndsTheTestRecordWithTheSamplesBeforeIt) {
  controller ctrl({});
  ctrl_ack_t ack{};
  auto c = valid_command();
  c.mode = ctrl_command_t::MODE_STEP;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  c.step_amplitude = 1.0;
  c.current_kp = 4.0;
  c.record_samples = 250;
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  std::vector<int> counts;
  std::vector<int> last;
  phase_sensors_t s{};
  s.dc_link_v = 270.0;
  phase_actuation_t a{};
  for (int n = 0; n < 100; ++n) {
    s.step = n;
    s.fault_flags = n >= 70 ? 1 : 0;  // over-current latched from step 70
    ctrl.step_phase(s, a);
    if (n >= 70) {
      EXPECT_EQ(a.inverter_enable, 0);
    }
    if (ctrl.record_ready()) {
      counts.push_back(ctrl.record_block().count);
      last.push_back(ctrl.record_block().last_block);
      ctrl.record_taken();
    }
  }
  // Samples at steps 0..69: one full block, then the 6 before the fault, flagged last.
  EXPECT_EQ(counts, (std::vector<int>{64, 6}));
  EXPECT_EQ(last, (std::vector<int>{0, 1}));
}

TEST(FirmwareDefects, NamesRoundTripAndAnUnknownOneIsRefusedListingTheKnown) {
  for (const auto& name : firmware_defect_names()) EXPECT_EQ(firmware_defect_name(firmware_defect_of(name)), name);
  try {
    firmware_defect_of("bogus");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "expected one of none, current-sensor-sign, no-anti-windup, got 'bogus'");
  }
}

TEST(FirmwareDefects, TheSensorSignDefectSeesAnotherCurrentVectorThanTheMachines) {
  // At theta = 0 a pure d current i_d reads i_a = i_d, i_b = i_c = -i_d/2; with
  // phase b's sign flipped the controller sees (2/3 i_d, i_d/sqrt 3).
  for (const bool broken : {false, true}) {
    controller_config cfg;
    if (broken) cfg.defect = firmware_defect::current_sensor_sign;
    controller ctrl(cfg);
    ctrl_ack_t ack{};
    auto c = valid_command();
    c.loop = ctrl_command_t::LOOP_CURRENT_D;
    ctrl.command(c, ack);
    phase_sensors_t s{};
    s.phase_current_a[0] = 3.0;
    s.phase_current_a[1] = -1.5;
    s.phase_current_a[2] = -1.5;
    s.dc_link_v = 270.0;
    phase_actuation_t a{};
    ctrl.step_phase(s, a);
    EXPECT_NEAR(ctrl.id_a(), broken ? 2.0 : 3.0, 1e-12);
    EXPECT_NEAR(ctrl.iq_a(), broken ? 3.0 / std::numbers::sqrt3 : 0.0, 1e-12);
  }
}

TEST(PiController, WithoutAntiWindupTheIntegratorRunsThroughTheLimit) {
  pi_controller with, without;
  with.configure(control::pi_gains::from_kp_ki(1.0, 1000.0), kTs, 5.0);
  without.configure(control::pi_gains::from_kp_ki(1.0, 1000.0), kTs, 5.0);
  without.set_anti_windup(false);
  for (int n = 0; n < 500; ++n) with.step(10.0), without.step(10.0);
  EXPECT_LE(with.integral(), 5.0);
  // Tustin: K_i T_s e/2 at the first step (e[-1] = 0), K_i T_s e at each one after: unbounded.
  EXPECT_NEAR(without.integral(), 1000.0 * kTs * 10.0 * 499.5, 1e-9);
  // The error reverses: the correct PI leaves the limit at once, the wound-up one stays saturated.
  EXPECT_LT(with.step(-1.0), 5.0);
  EXPECT_DOUBLE_EQ(without.step(-1.0), 5.0);
}

}  // namespace
}  // namespace relayrig::firmware

// ---- Sensor calibration (contract 5): MODE_CALIBRATE_CURRENTS, MODE_ALIGN_ANGLE ----
namespace relayrig::firmware {
namespace {

ctrl_command_t preparation_command(std::int8_t mode, std::int64_t request_id, int samples) {
  ctrl_command_t c{};
  c.request_id = request_id;
  c.mode = mode;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  c.current_kp = 4.0;
  c.current_ki = 1000.0;
  c.current_limit_a = 20.0;
  c.voltage_limit_v = 100.0;
  c.reference = 5.0;
  c.record_samples = samples;
  return c;
}

// Phase currents of the d-q vector (id, iq) at electrical angle theta (inverse Park and Clarke).
std::array<double, 3> phase_currents(double id, double iq, double theta) {
  const double third = 2.0 * std::numbers::pi / 3.0;
  const double ia = id * std::cos(theta) - iq * std::sin(theta);
  const double ib = id * std::cos(theta - third) - iq * std::sin(theta - third);
  return {ia, ib, -ia - ib};
}

// Test independence: a test from rest runs the same whatever ran before it. A
// shaft spun by the previous test leaves the firmware a speed estimate; once
// disabled (the campaign disables before each plant reset) the estimate must
// not survive into the next test, where it would turn the first speed period's
// voltages by the angle advance (1.5 T_s p w: 0.12 rad at 100 rad/s).
TEST(Controller, ATestFromRestDoesNotInheritThePreviousTestsSpeedEstimate) {
  constexpr double kWm = 100.0;  // [rad/s] mechanical speed of the shaft the first history spins
  auto history = [](bool spin_first) {
    controller ctrl({});
    ctrl_ack_t ack{};
    std::int64_t step = 0;
    phase_sensors_t s{};
    s.dc_link_v = 270.0;
    phase_actuation_t a{};
    auto run = [&](int steps, double wm_rad_s, std::vector<double>* volts) {
      for (int n = 0; n < steps; ++n, ++step) {
        const double theta = std::fmod(0.3 + 10.0 * wm_rad_s * kTs * static_cast<double>(step), 2.0 * std::numbers::pi);
        const auto i = phase_currents(0.0, 1.0, theta);
        for (int k = 0; k < 3; ++k) s.phase_current_a[k] = i[static_cast<std::size_t>(k)];
        s.rotor_angle_rad = theta;
        s.step = step;
        ctrl.step_phase(s, a);
        if (volts) volts->insert(volts->end(), a.phase_voltage_v, a.phase_voltage_v + 3);
      }
    };
    auto relay = valid_command();
    relay.loop = ctrl_command_t::LOOP_CURRENT_Q;
    relay.mode = ctrl_command_t::MODE_RELAY;
    relay.relay_amplitude = 10.0;
    relay.record_samples = 0;
    auto off = relay;
    off.mode = ctrl_command_t::MODE_DISABLED;
    // The first 1000 steps: a test on a spinning shaft, or the controller off at rest.
    relay.request_id = 1;
    ctrl.command(spin_first ? relay : off, ack);
    run(1000, spin_first ? kWm : 0.0, nullptr);
    const double estimate_before = ctrl.speed_estimate_rad_s();
    // Disabled while the plant is reset to rest, then the same test from rest.
    off.request_id = 2;
    ctrl.command(off, ack);
    run(50, 0.0, nullptr);
    relay.request_id = 3;
    ctrl.command(relay, ack);
    std::vector<double> volts;
    run(200, 0.0, &volts);
    return std::make_pair(estimate_before, volts);
  };
  const auto [spun_estimate, after_spin] = history(true);
  const auto [rest_estimate, after_rest] = history(false);
  EXPECT_NEAR(spun_estimate, kWm, 1e-6);  // the first history did leave an estimate behind
  EXPECT_EQ(rest_estimate, 0.0);
  ASSERT_EQ(after_spin.size(), after_rest.size());
  for (std::size_t n = 0; n < after_spin.size(); ++n)
    ASSERT_EQ(after_spin[n], after_rest[n]) << "sample " << n / 3 << ", phase " << n % 3;
}

TEST(Calibration, TheInverterStaysOffAndTheMeanReadingsBecomeTheOffsetsSubtractedFromThenOn) {
  controller ctrl({});
  ctrl_ack_t ack{};
  const int n = 256;
  ctrl.command(preparation_command(ctrl_command_t::MODE_CALIBRATE_CURRENTS, 1, n), ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  const std::array<double, 3> offset{0.02, -0.015, 0.01};
  std::array<double, 3> sum{};
  int recorded = 0;
  for (int k = 0; k < n + 10; ++k) {
    phase_sensors_t s{};
    s.step = k;
    s.dc_link_v = 270.0;
    s.rotor_angle_rad = 1.0;
    for (int p = 0; p < 3; ++p) {
      // Offsets plus a deterministic ripple (the noise), different per phase.
      s.phase_current_a[p] = offset[p] + 0.02 * std::sin(0.37 * k + p);
      if (k < n) sum[p] += s.phase_current_a[p];
    }
    phase_actuation_t a{};
    ctrl.step_phase(s, a);
    EXPECT_EQ(a.inverter_enable, 0) << k;
    if (ctrl.record_ready()) {
      const test_record_t& b = ctrl.record_block();
      for (int i = 0; i < b.count; ++i) EXPECT_EQ(b.loop_output[i], 1.0);  // the resolver's reading
      recorded += b.count;
      ctrl.record_taken();
    }
  }
  EXPECT_EQ(recorded, n);
  for (int p = 0; p < 3; ++p) EXPECT_DOUBLE_EQ(ctrl.calibration().current_offset_a[p], sum[p] / n) << p;
  // The acknowledgement of the next command reports the calibration in force.
  auto c = valid_command();
  c.request_id = 2;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted);
  for (int p = 0; p < 3; ++p) EXPECT_EQ(ack.current_offset_a[p], ctrl.calibration().current_offset_a[p]);
  // From then on the offsets are subtracted: a vector read with the offsets on is the vector.
  const auto i = phase_currents(1.5, -2.5, 0.7);
  phase_sensors_t s{};
  s.step = n + 20;
  s.dc_link_v = 270.0;
  s.rotor_angle_rad = 0.7;
  for (int p = 0; p < 3; ++p) s.phase_current_a[p] = i[p] + ctrl.calibration().current_offset_a[p];
  phase_actuation_t a{};
  ctrl.step_phase(s, a);
  EXPECT_NEAR(ctrl.id_a(), 1.5, 1e-12);
  EXPECT_NEAR(ctrl.iq_a(), -2.5, 1e-12);
}

TEST(Calibration, TheAngleOffsetIsSubtractedFromTheResolverAndReportedInEveryAcknowledgement) {
  // An alignment of a rotor whose d axis rests at the held vector's angle 0,
  // read by a resolver mounted 0.4 rad ahead: the offset is 0.4, and the d-q
  // transform then uses reading - 0.4. The record shows the forced angle's
  // schedule: -pi/2, turned to 0 between 30 % and 50 % of the samples.
  controller ctrl({});
  ctrl_ack_t ack{};
  const int n = 400;
  ctrl.command(preparation_command(ctrl_command_t::MODE_ALIGN_ANGLE, 1, n), ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  EXPECT_EQ(ack.angle_offset_rad, 0.0);
  std::vector<double> forced;
  for (int k = 0; k < n; ++k) {
    phase_sensors_t s{};
    s.step = k;
    s.dc_link_v = 270.0;
    s.rotor_angle_rad = 0.4;
    phase_actuation_t a{};
    ctrl.step_phase(s, a);
    EXPECT_EQ(a.inverter_enable, 1);
    if (ctrl.record_ready()) {
      const test_record_t& b = ctrl.record_block();
      forced.insert(forced.end(), b.relay_output, b.relay_output + b.count);
      ctrl.record_taken();
    }
  }
  const int recorded = static_cast<int>(forced.size());
  ASSERT_EQ(recorded, n);
  EXPECT_EQ(forced[0], -0.5 * std::numbers::pi);
  EXPECT_EQ(forced[119], -0.5 * std::numbers::pi);
  EXPECT_NEAR(forced[160], -0.25 * std::numbers::pi, 1e-12);
  EXPECT_EQ(forced[200], 0.0);
  EXPECT_EQ(forced[399], 0.0);
  EXPECT_EQ(recorded, n);
  EXPECT_NEAR(ctrl.calibration().angle_offset_rad, 0.4, 1e-12);
  auto c = valid_command();
  c.request_id = 2;
  c.loop = ctrl_command_t::LOOP_CURRENT_D;
  ctrl.command(c, ack);
  EXPECT_NEAR(ack.angle_offset_rad, 0.4, 1e-12);
  const double theta = 2.0;
  const auto i = phase_currents(1.5, -2.5, theta);
  phase_sensors_t s{};
  s.step = n + 1;
  s.dc_link_v = 270.0;
  s.rotor_angle_rad = theta + 0.4;
  for (int p = 0; p < 3; ++p) s.phase_current_a[p] = i[p];
  phase_actuation_t a{};
  ctrl.step_phase(s, a);
  EXPECT_NEAR(ctrl.id_a(), 1.5, 1e-12);
  EXPECT_NEAR(ctrl.iq_a(), -2.5, 1e-12);
}

TEST(Calibration, BadPreparationCommandsAreRefusedNamingTheField) {
  auto c = preparation_command(ctrl_command_t::MODE_CALIBRATE_CURRENTS, 1, kMinCalibrationSamples - 1);
  EXPECT_EQ(validate(c).rfind("record_samples:", 0), 0u) << validate(c);
  c = preparation_command(ctrl_command_t::MODE_ALIGN_ANGLE, 1, 1000);
  EXPECT_EQ(validate(c), "");
  c.reference = 25.0;  // beyond current_limit_a = 20
  EXPECT_EQ(validate(c).rfind("reference:", 0), 0u) << validate(c);
  c.reference = -1.0;
  EXPECT_EQ(validate(c).rfind("reference:", 0), 0u) << validate(c);
  c.reference = 5.0;
  c.current_kp = 0.0;
  EXPECT_EQ(validate(c).rfind("current_kp:", 0), 0u) << validate(c);
  c.mode = 6;
  EXPECT_EQ(validate(c).rfind("mode:", 0), 0u) << validate(c);
}

TEST(Calibration, OnASingleChannelPlantThePreparationModesKeepTheOutputOff) {
  controller ctrl({});
  ctrl_ack_t ack{};
  ctrl.command(preparation_command(ctrl_command_t::MODE_CALIBRATE_CURRENTS, 1, 100), ack);
  ASSERT_TRUE(ack.accepted);
  scalar_sensors_t s{};
  s.y = 0.5;
  scalar_actuation_t a{};
  ctrl.step_scalar(s, a);
  EXPECT_EQ(a.enable, 0);
  EXPECT_EQ(a.u, 0.0);
}

}  // namespace
}  // namespace relayrig::firmware
