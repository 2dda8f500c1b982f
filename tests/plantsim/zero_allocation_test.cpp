// The real-time path allocates nothing: this test binary links the shared
// counting allocator (tests/support/alloc_counter.cpp replaces the global
// operator new/delete), and thousands of control
// periods (plant step with every model feature, sensors, executive pipeline,
// encode/decode of the real-time messages) must leave the count unchanged.
#include <gtest/gtest.h>

#include <cmath>

#include "bus/codec.hpp"
#include "plantsim/executive.hpp"
#include "plantsim/first_order.hpp"
#include "plantsim/plant.hpp"
#include "plantsim/sensors.hpp"
#include "plantsim_test_configs.hpp"
#include "support/alloc_counter.hpp"

using allocation_guard = relayrig::testing::allocation_scope;

namespace relayrig::plantsim {
namespace {

plant_config everything_on() {
  auto j = test::with_dc_load(test::pmsm_json());
  j["machine"] = "pmfsm";
  j["flux_h5_wb"] = 0.001;
  j["flux_h7_wb"] = 0.0005;
  j["cogging_torque_nm"] = 0.05;
  j["cogging_order_per_rev"] = 84;
  j["coulomb_friction_nm"] = 0.02;
  j["load_coupling"] = "compliant";
  j["load_stiffness_nm_rad"] = 800;
  j["load_damping_nms_rad"] = 0.1;
  j["dead_time_s"] = 1e-6;
  j = test::with_capacitor_link(j, 1e-3, 330, 310, 30);
  j["current_noise_a"] = 0.02;
  j["current_gain_error"] = {0.01, -0.01, 0.005};
  j["current_offset_a"] = {0.01, 0.02, -0.01};
  j["resolver_noise_rad"] = 0.002;
  j["dc_link_noise_v"] = 0.3;
  return test::config(j);
}

TEST(ZeroAllocation, DrivePlantStepAndSensorsAllocateNothingOverTenThousandPeriods) {
  const plant_config c = everything_on();
  drive_plant plant(c);
  drive_sensors sensors(c.sensors, 42);
  drive_command cmd;
  cmd.command = inverter_command::pole_voltages;
  double sink = 0;
  {
    allocation_guard guard;
    for (int k = 0; k < 10000; ++k) {
      const double th = 2e-3 * k;
      for (int i = 0; i < 3; ++i) cmd.pole_v[i] = 60.0 * std::cos(th - i * 2.0943951023931953);
      if (k == 3000) plant.set_load_connected(false);
      if (k == 5000) plant.set_load_connected(true);
      if (k == 7000) cmd.command = inverter_command::disabled;
      plant.step(cmd);
      sink += sensors.sample(plant).phase_current_a[0] + plant.energy().machine_residual_j;
    }
    EXPECT_EQ(guard.count(), 0);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(ZeroAllocation, ExecutivePipelineWithMessageEncodeDecodeAllocatesNothing) {
  plant_executive ex(everything_on(), 3);
  phase_sensors_t s{};
  phase_actuation_t a{};
  phase_actuation_t decoded{};
  phase_sensors_t sensors_back{};
  scenario_t scenario{};
  // Injected faults from step 6000 on: sensors, the link's draws, latency, the physics, a condition.
  using F = scenario_fault_t;
  const std::int8_t kinds[] = {F::KIND_SENSOR_GAIN, F::KIND_SENSOR_NOISE, F::KIND_MESSAGE_DUPLICATE,
                               F::KIND_MESSAGE_LATENCY, F::KIND_OPEN_PHASE, F::KIND_DC_LINK_STEP,
                               F::KIND_LOAD_TORQUE_STEP, F::KIND_SENSOR_STUCK};
  const std::int8_t signals[] = {F::SIGNAL_CURRENTS, F::SIGNAL_ANGLE, F::SIGNAL_NONE, F::SIGNAL_NONE,
                                 F::SIGNAL_IB,       F::SIGNAL_NONE,  F::SIGNAL_NONE, F::SIGNAL_VDC};
  const double values[] = {0.9, 0.001, 0.2, 3, 0, -10, 0.1, 200};
  for (int i = 0; i < 8; ++i) {
    scenario.faults[i].kind = kinds[i];
    scenario.faults[i].signal = signals[i];
    scenario.faults[i].value = values[i];
  }
  scenario.faults[7].when = F::WHEN_CURRENT_ABOVE;
  scenario.faults[7].threshold = 5.0;
  scenario.num_faults = 8;
  ASSERT_EQ(scenario_refusal(scenario, ex.config()), "");
  int copies = 0;
  std::array<std::uint8_t, 512> sensors_buf{}, actuation_buf{};
  long bad = 0;
  {
    allocation_guard guard;
    for (int k = 0; k < 10000; ++k) {
      ex.fill(s);
      const int n = bus::encode(s, sensors_buf);
      if (bus::decode(sensors_buf.data(), static_cast<std::size_t>(n), sensors_back) != bus::decode_status::ok) ++bad;
      // the controller's answer, through the wire format
      a.answers_step = sensors_back.step;
      a.command_kind = 1;
      a.inverter_enable = 1;
      for (int i = 0; i < 3; ++i) a.phase_voltage_v[i] = 30.0 * std::cos(1e-3 * k - i * 2.0943951023931953);
      const int m = bus::encode(a, actuation_buf);
      if (bus::decode(actuation_buf.data(), static_cast<std::size_t>(m), decoded) != bus::decode_status::ok) ++bad;
      if (ex.accept(decoded) != actuation_verdict::accepted) ++bad;
      copies += ex.sensor_copies() + ex.answer_copies();
      ex.advance();
      if (k == 6000) {
        scenario.load_connected = 0;
        scenario.load_resistance_ohm = 10;
        ex.apply_scenario(scenario);
      }
    }
    EXPECT_EQ(guard.count(), 0);
  }
  EXPECT_EQ(bad, 0);
  EXPECT_GT(copies, 20000);  // duplicates were drawn
  for (int i = 0; i < 7; ++i) EXPECT_GE(ex.faults_injected().slots()[static_cast<std::size_t>(i)].active_step, 6001);
}

TEST(ZeroAllocation, FirstOrderPlantAndScalarMessagesAllocateNothing) {
  plant_executive ex(test::config({{"machine", "first-order"}, {"k", 500}, {"p", 250}, {"dead_time_s", 4e-4}}), 1);
  scalar_sensors_t s{};
  scalar_actuation_t a{};
  std::array<std::uint8_t, 128> buf{};
  {
    allocation_guard guard;
    for (int k = 0; k < 10000; ++k) {
      ex.fill(s);
      (void)bus::encode(s, buf);
      a.answers_step = s.step;
      a.u = (k / 50) % 2 ? 1.0 : -1.0;
      a.enable = 1;
      const int n = bus::encode(a, buf);
      scalar_actuation_t back{};
      (void)bus::decode(buf.data(), static_cast<std::size_t>(n), back);
      (void)ex.accept(back);
      ex.advance();
    }
    EXPECT_EQ(guard.count(), 0);
  }
}

// The guard itself must see allocations, or the tests above prove nothing.
TEST(ZeroAllocation, CountingAllocatorDetectsAnAllocation) {
  static int* volatile kept = nullptr;  // volatile: the allocation cannot be elided
  allocation_guard guard;
  kept = new int(3);
  EXPECT_GE(guard.count(), 1);
  delete kept;
}

}  // namespace
}  // namespace relayrig::plantsim
