// The controller step allocates nothing (it runs once per 80 us period).
#include <gtest/gtest.h>

#include "firmware/controller.hpp"
#include "support/alloc_counter.hpp"

namespace relayrig::firmware {
namespace {

// Latches `c` on `loop` in `mode` (outside the step: a command carries a
// string), then counts the allocations of 2000 steps from `step` on, the first
// of which applies it.
void expect_no_allocation(controller& ctrl, ctrl_command_t c, std::int8_t loop, std::int8_t mode, std::int64_t& step) {
  c.mode = mode;
  c.loop = loop;
  c.request_id = 1 + 10 * loop + mode + 100 * (c.smith_model_k != 0.0);  // a new request (a repeat is not applied again)
  ctrl_ack_t ack{};
  ctrl.command(c, ack);
  ASSERT_TRUE(ack.accepted) << ack.reason;
  scalar_sensors_t ss{};
  scalar_actuation_t sa{};
  phase_sensors_t ps{};
  ps.dc_link_v = 270.0;
  phase_actuation_t pa{};
  testing::allocation_scope scope;
  for (int n = 0; n < 2000; ++n, ++step) {
    ss.step = ps.step = step;
    ss.y = 0.001 * (n % 50);
    ps.phase_current_a[0] = 0.01 * (n % 7);
    ps.phase_current_a[1] = -0.005 * (n % 7);
    ps.phase_current_a[2] = -0.005 * (n % 7);
    ps.rotor_angle_rad = std::fmod(0.01 * n, 6.283);
    if (loop == ctrl_command_t::LOOP_SCALAR)
      ctrl.step_scalar(ss, sa);
    else
      ctrl.step_phase(ps, pa);
    if (ctrl.record_ready()) ctrl.record_taken();
  }
  EXPECT_EQ(scope.count(), 0) << "loop " << int(loop) << " mode " << int(mode);
}

TEST(ControllerStep, ScalarAndPhaseStepsAllocateNothingInAnyMode) {
  controller ctrl({});
  ctrl_command_t c{};
  c.current_kp = 1.0;
  c.current_ki = 100.0;
  c.speed_kp = 0.1;
  c.speed_ki = 1.0;
  c.current_limit_a = 10.0;
  c.voltage_limit_v = 100.0;
  c.relay_amplitude = 2.0;
  c.relay_delay_samples = 4;
  c.relay_filter_tc_s = 2e-4;
  c.record_samples = 100000;
  std::int64_t step = 0;
  for (std::int8_t loop : {ctrl_command_t::LOOP_SCALAR, ctrl_command_t::LOOP_CURRENT_D, ctrl_command_t::LOOP_SPEED})
    for (std::int8_t mode : {ctrl_command_t::MODE_CLOSED_LOOP, ctrl_command_t::MODE_RELAY, ctrl_command_t::MODE_STEP,
                             ctrl_command_t::MODE_CALIBRATE_CURRENTS, ctrl_command_t::MODE_ALIGN_ANGLE}) {
      // The preparation modes (contract 5) take their calibration over the
      // record: 1000 of the 2000 steps, then they hold.
      const bool preparation =
          mode == ctrl_command_t::MODE_CALIBRATE_CURRENTS || mode == ctrl_command_t::MODE_ALIGN_ANGLE;
      c.record_samples = preparation ? 1000 : 100000;
      c.reference = mode == ctrl_command_t::MODE_ALIGN_ANGLE ? 5.0 : 0.0;
      expect_no_allocation(ctrl, c, loop, mode, step);
    }
}

// With the Smith predictor on (ctrl_command_t.smith_model_*): its models' delay
// lines are fixed arrays, configured at the step boundary without allocating.
TEST(ControllerStep, TheSmithPredictorAllocatesNothingInTheStepNorWhenConfigured) {
  controller ctrl({});
  ctrl_command_t c{};
  c.current_kp = 1.0;
  c.current_ki = 100.0;
  c.current_limit_a = 10.0;
  c.voltage_limit_v = 100.0;
  c.record_samples = 100000;
  c.smith_model_k = 500.0;
  c.smith_model_p_rad_s = 250.0;
  c.smith_model_dead_time_s = 3.7 * 80e-6;  // 3.2 samples after the hold's half: both input taps
  std::int64_t step = 0;
  for (std::int8_t loop : {ctrl_command_t::LOOP_SCALAR, ctrl_command_t::LOOP_CURRENT_D, ctrl_command_t::LOOP_CURRENT_Q})
    for (std::int8_t mode : {ctrl_command_t::MODE_CLOSED_LOOP, ctrl_command_t::MODE_STEP})
      expect_no_allocation(ctrl, c, loop, mode, step);  // the first step configures the predictor
}

}  // namespace
}  // namespace relayrig::firmware
