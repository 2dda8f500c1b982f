// Injected faults (scenario_t.faults) on the plant, one kind at a time, through
// the executive that `plantsim run` drives: each test compares what the plant
// does with the fault against what it does, or what physics says it must do,
// without it. Bad faults are refused whole, naming the field and the value.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bus/contract.hpp"
#include "bus/scenario_faults.hpp"
#include "plantsim/executive.hpp"
#include "plantsim/faults.hpp"
#include "plantsim/presets.hpp"
#include "plantsim_test_configs.hpp"

namespace relayrig::plantsim {
namespace {

using F = scenario_fault_t;
constexpr double kTs = 80e-6;

plant_config pmsm() { return test::config(test::pmsm_json()); }

scenario_fault_t fault(std::int8_t kind, std::int8_t signal, double value, double at_s = 0.0) {
  scenario_fault_t f{};
  f.kind = kind;
  f.signal = signal;
  f.value = value;
  f.at_s = at_s;
  return f;
}

scenario_t with_faults(std::initializer_list<scenario_fault_t> faults, bool rotor_locked = true) {
  scenario_t s{};
  s.request_id = 7;
  s.reset = 1;
  s.rotor_locked = rotor_locked ? 1 : 0;
  s.load_resistance_ohm = 10;
  for (const auto& f : faults) s.faults[s.num_faults++] = f;
  return s;
}

// One lockstep period as plantsim runs it: the sensors of step k, the
// controller's answer to them (pole voltages of v_d, v_q at the measured
// angle, inverse Park), the step.
phase_sensors_t step_with(plant_executive& ex, double vd, double vq) {
  phase_sensors_t s{};
  ex.fill(s);
  phase_actuation_t a{};
  a.answers_step = s.step;
  a.inverter_enable = 1;
  a.command_kind = 1;
  const double th = ex.drive()->electrical_angle_rad();
  for (int x = 0; x < 3; ++x) {
    const double t = th - 2 * std::numbers::pi * x / 3;
    a.phase_voltage_v[x] = vd * std::cos(t) - vq * std::sin(t);
  }
  EXPECT_EQ(ex.accept(a), actuation_verdict::accepted);
  ex.advance();
  return s;
}

// The ADC's resolution: 12 bits over +-50 A (the test machine), half an LSB of rounding.
constexpr double kHalfLsbA = 50.0 / 4096;

TEST(InjectedFaults, SensorGainScalesTheCurrentReadingsFromItsTimeOn) {
  plant_executive ex(pmsm(), 1);
  const double at_s = 40 * kTs;
  ex.apply_scenario(with_faults({fault(F::KIND_SENSOR_GAIN, F::SIGNAL_CURRENTS, 0.5, at_s)}));
  const std::int64_t applied = ex.step();
  for (int k = 0; k < 100; ++k) {
    const auto truth = ex.drive()->phase_currents_a();
    const phase_sensors_t s = step_with(ex, 5.0, 0.0);
    const double gain = s.step - applied >= 40 ? 0.5 : 1.0;
    for (int x = 0; x < 3; ++x) EXPECT_NEAR(s.phase_current_a[x], gain * truth[x], kHalfLsbA) << "step " << s.step;
  }
  EXPECT_GT(std::abs(ex.drive()->phase_currents_a()[0]), 2.0);  // the readings were of a real current
  const auto& slot = ex.faults_injected().slots()[0];
  EXPECT_EQ(slot.active_step, applied + 40);
}

TEST(InjectedFaults, SensorOffsetStuckAndNoiseActOnTheirSignalOnly) {
  plant_executive ex(pmsm(), 1);
  ex.apply_scenario(with_faults({fault(F::KIND_SENSOR_OFFSET, F::SIGNAL_IB, 3.0),
                                 fault(F::KIND_SENSOR_STUCK, F::SIGNAL_ANGLE, 1.0),
                                 fault(F::KIND_SENSOR_NOISE, F::SIGNAL_VDC, 2.0)}));
  double sum = 0, sum2 = 0;
  constexpr int n = 4000;
  for (int k = 0; k < n; ++k) {
    const auto truth = ex.drive()->phase_currents_a();
    const phase_sensors_t s = step_with(ex, 5.0, 0.0);
    EXPECT_NEAR(s.phase_current_a[0], truth[0], kHalfLsbA);
    EXPECT_NEAR(s.phase_current_a[1], truth[1] + 3.0, kHalfLsbA);
    EXPECT_NEAR(s.phase_current_a[2], truth[2], kHalfLsbA);
    // A 12-bit resolver truncates the stuck 1 rad to its code: within one LSB below.
    EXPECT_LE(s.rotor_angle_rad, 1.0);
    EXPECT_GT(s.rotor_angle_rad, 1.0 - 2 * std::numbers::pi / 4096);
    sum += s.dc_link_v - 270.0;
    sum2 += (s.dc_link_v - 270.0) * (s.dc_link_v - 270.0);
  }
  // Sample mean and rms of N(0, 2^2) over 4000 draws: the mean within 4 sigma/sqrt(n)
  // (0.13 V), the rms within 4 sigma/sqrt(2n) relative (4.5 %).
  const double mean = sum / n, rms = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 4 * 2.0 / std::sqrt(n));
  EXPECT_NEAR(rms, 2.0, 2.0 * 4 / std::sqrt(2.0 * n));
}

TEST(InjectedFaults, NoiseIsTheSameForTheSameSeedAndLeavesThePresetNoiseAlone) {
  const plant_config c = load_preset("ema-pmsm-10pp");  // with its own sensor noise
  auto readings = [&](std::uint64_t seed, bool fault_on) {
    plant_executive ex(c, seed);
    ex.apply_scenario(fault_on ? with_faults({fault(F::KIND_SENSOR_NOISE, F::SIGNAL_IA, 0.5)}) : with_faults({}));
    std::vector<phase_sensors_t> out;
    for (int k = 0; k < 200; ++k) out.push_back(step_with(ex, 3.0, 0.0));
    return out;
  };
  const auto a = readings(5, true), b = readings(5, true), other = readings(6, true), clean = readings(5, false);
  int differ = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    for (int x = 0; x < 3; ++x) EXPECT_EQ(a[k].phase_current_a[x], b[k].phase_current_a[x]);  // bit for bit
    differ += a[k].phase_current_a[0] != other[k].phase_current_a[0];
    // Phases b and c carry only the preset's noise: the fault's stream is its own.
    EXPECT_EQ(a[k].phase_current_a[1], clean[k].phase_current_a[1]);
    EXPECT_EQ(a[k].phase_current_a[2], clean[k].phase_current_a[2]);
  }
  EXPECT_GT(differ, 150);  // another seed, another stream (0.5 A rms is 40 LSB)
}

TEST(InjectedFaults, MessageDropAndDuplicateDrawTheirProbabilityFromTheSeededStream) {
  auto draws = [](std::uint64_t seed) {
    plant_executive ex(pmsm(), seed);
    ex.apply_scenario(with_faults({fault(F::KIND_MESSAGE_DROP, F::SIGNAL_NONE, 0.3),
                                   fault(F::KIND_MESSAGE_DUPLICATE, F::SIGNAL_NONE, 0.2)}));
    std::vector<int> out;
    for (int k = 0; k < 20000; ++k) out.push_back(k % 2 ? ex.sensor_copies() : ex.answer_copies());
    return out;
  };
  const auto a = draws(3);
  EXPECT_EQ(a, draws(3));
  EXPECT_NE(a, draws(4));
  double dropped = 0, doubled = 0;
  for (int c : a) dropped += c == 0, doubled += c == 2;
  // Binomial over 20000 draws: 4 sigma is 0.013 for p = 0.3 and 0.011 for 0.7 x 0.2 = 0.14.
  EXPECT_NEAR(dropped / a.size(), 0.3, 0.013);
  EXPECT_NEAR(doubled / a.size(), 0.7 * 0.2, 0.011);
}

TEST(InjectedFaults, CertainDropAndASilentControllerStopEveryMessage) {
  plant_executive ex(pmsm(), 1);
  ex.apply_scenario(with_faults({fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0, 10 * kTs)}));
  for (int k = 0; k < 10; ++k) {
    EXPECT_EQ(ex.answer_copies(), 1);
    ex.advance();
  }
  EXPECT_EQ(ex.answer_copies(), 0);  // from its step on
  EXPECT_EQ(ex.sensor_copies(), 1);  // the plant goes on sending
  ex.apply_scenario(with_faults({fault(F::KIND_MESSAGE_DROP, F::SIGNAL_NONE, 1.0)}));
  for (int k = 0; k < 100; ++k) EXPECT_EQ(ex.sensor_copies() + ex.answer_copies(), 0);
  ex.apply_scenario(with_faults({}));  // a scenario without faults clears them
  EXPECT_EQ(ex.sensor_copies() + ex.answer_copies(), 2);
}

TEST(InjectedFaults, MessageLatencyReportsThePlantPeriodsLate) {
  plant_executive late(pmsm(), 1), clean(pmsm(), 1);
  late.apply_scenario(with_faults({fault(F::KIND_MESSAGE_LATENCY, F::SIGNAL_NONE, 5.0)}));
  clean.apply_scenario(with_faults({}));
  std::vector<phase_sensors_t> truth;
  for (int k = 0; k < 60; ++k) {
    // The same commands to both (a current ramp), so that the states agree.
    const double vd = 0.2 * k;
    truth.push_back(step_with(clean, vd, 0.0));
    const phase_sensors_t s = step_with(late, vd, 0.0);
    EXPECT_EQ(s.step, truth.back().step);  // the lockstep index is the current one
    const std::size_t j = k >= 5 ? static_cast<std::size_t>(k - 5) : 0;
    for (int x = 0; x < 3; ++x) EXPECT_EQ(s.phase_current_a[x], truth[j].phase_current_a[x]) << "k " << k;
  }
  EXPECT_GT(truth.back().phase_current_a[0], 1.0);
}

TEST(InjectedFaults, OpenPhaseHoldsItsCurrentAtZeroAndTheOthersCarryTheLoop) {
  // Phase b open, rotor locked at theta = 0, v_d = 5 V: the legs are at
  // v_a = 5, v_b = v_c = -2.5 V (amplitude-invariant inverse Park), so the
  // loop a-c sees 7.5 V across 2 R = 1 ohm: i_a = -i_c = 7.5 A in steady state
  // (loop inductance 2 L, tau = L / R = 4 ms; 0.1 s is 25 tau).
  plant_executive ex(pmsm(), 1);
  ex.apply_scenario(with_faults({fault(F::KIND_OPEN_PHASE, F::SIGNAL_IB, 0.0)}));
  drive_plant& p = *ex.drive();
  drive_command c;
  c.command = inverter_command::ideal_dq;
  c.vd_v = 5.0;
  for (int k = 0; k < 1250; ++k) {
    p.step(c);
    ASSERT_NEAR(p.phase_currents_a()[1], 0.0, 1e-9) << "step " << k;  // rounding of the projection
  }
  const auto i = p.phase_currents_a();
  EXPECT_NEAR(i[0], 7.5, 1e-6);
  EXPECT_NEAR(i[2], -7.5, 1e-6);
  // The floating terminal's voltage does no work: the energy account closes as without the fault
  // (RK4's error over 1250 periods, relative to the energy delivered).
  const energy_account e = p.energy();
  EXPECT_NEAR(e.machine_residual_j, 0.0, 1e-7 * e.terminal_in_j);
}

TEST(InjectedFaults, OpenPhaseWithCurrentFlowingCutsItAndBooksTheFieldEnergy) {
  plant_executive ex(pmsm(), 1);
  ex.apply_scenario(with_faults({fault(F::KIND_OPEN_PHASE, F::SIGNAL_IA, 0.0, 200 * kTs)}));
  for (int k = 0; k < 400; ++k) step_with(ex, 5.0, 0.0);
  // Phase a is the d axis at theta = 0: with it open no d current can flow.
  EXPECT_NEAR(ex.drive()->phase_currents_a()[0], 0.0, 1e-9);
  EXPECT_NEAR(ex.drive()->state()[sx::id_a], 0.0, 1e-9);
  const energy_account e = ex.drive()->energy();
  EXPECT_GT(e.discrete_loss_j, 0.0);  // 0.75 L i^2 of the cut current
  EXPECT_NEAR(e.machine_residual_j, 0.0, 1e-6 * e.terminal_in_j);
}

TEST(InjectedFaults, DcLinkSagLowersTheLinkAndTripsUnderVoltage) {
  nlohmann::json j = test::pmsm_json();
  j["under_voltage_v"] = 200;
  plant_executive ex(test::config(j), 1);
  ex.apply_scenario(with_faults({fault(F::KIND_DC_LINK_STEP, F::SIGNAL_NONE, -30.0, 10 * kTs),
                                 fault(F::KIND_DC_LINK_STEP, F::SIGNAL_NONE, -50.0, 20 * kTs)}));
  for (int k = 0; k < 30; ++k) {
    phase_sensors_t s{};
    ex.fill(s);
    const double expected = k < 10 ? 270.0 : (k < 20 ? 240.0 : 190.0);
    EXPECT_EQ(s.dc_link_v, expected) << "step " << k;  // no link noise in the test machine
    ex.advance();
  }
  EXPECT_TRUE(ex.faults() & bus::kFaultUnderVoltage);
  EXPECT_NE(std::string(ex.drive()->trip_cause()).find("under-voltage: DC link 190 V"), std::string::npos)
      << ex.drive()->trip_cause();
}

TEST(InjectedFaults, LoadTorqueStepDeceleratesTheFreeRotorAsNewtonSays) {
  // Inverter off, currents blocked (the back-EMF stays below the rectifier's
  // limit), no Coulomb friction: J dw/dt = -T - B w, so w(t) = -(T/B)(1 - e^{-B t/J}).
  plant_executive ex(pmsm(), 1);
  const double t_nm = 0.05, at_s = 0.01;
  ex.apply_scenario(with_faults({fault(F::KIND_LOAD_TORQUE_STEP, F::SIGNAL_NONE, t_nm, at_s)}, false));
  for (int k = 0; k < 6250; ++k) ex.advance();  // 0.5 s
  const double t = 0.5 - at_s, j = 5e-4, b = 1e-4;
  const double expected = -(t_nm / b) * (1 - std::exp(-b * t / j));
  // RK4 on a linear first-order ODE at h = 40 us, tau = 5 s: error far below 1e-9 relative.
  EXPECT_NEAR(ex.drive()->state()[sx::omega_m_rad_s], expected, 1e-9 * std::abs(expected));
}

TEST(InjectedFaults, ConditionsFireAtTheFirstStepBoundaryTheyHold) {
  plant_executive ex(pmsm(), 1);
  scenario_fault_t by_current = fault(F::KIND_SENSOR_GAIN, F::SIGNAL_CURRENTS, 0.5);
  by_current.when = F::WHEN_CURRENT_ABOVE;
  by_current.threshold = 4.0;
  scenario_fault_t by_speed = fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0, 0.001);
  by_speed.when = F::WHEN_SPEED_ABOVE;
  by_speed.threshold = 20.0;
  ex.apply_scenario(with_faults({by_current, by_speed}, false));
  std::int64_t current_step = -1, speed_step = -1;
  for (int k = 0; k < 5000 && speed_step < 0; ++k) {
    // The plant's state at the boundary the executive judges: after the step.
    step_with(ex, 0.0, 8.0);
    double peak = 0;
    for (double i : ex.drive()->phase_currents_a()) peak = std::max(peak, std::abs(i));
    if (current_step < 0 && peak > 4.0) current_step = ex.step();
    if (speed_step < 0 && std::abs(ex.drive()->state()[sx::omega_m_rad_s]) > 20.0) speed_step = ex.step();
  }
  ASSERT_GE(current_step, 0);
  ASSERT_GE(speed_step, 0);
  EXPECT_EQ(ex.faults_injected().slots()[0].active_step, current_step);
  EXPECT_EQ(ex.faults_injected().slots()[1].active_step, speed_step);
  EXPECT_GT(speed_step, current_step);
  EXPECT_EQ(ex.faults_injected().activations(), 2);
}

TEST(InjectedFaults, ReplacingTheFaultsUndoesTheirPhysics) {
  plant_executive ex(pmsm(), 1);
  ex.apply_scenario(with_faults({fault(F::KIND_OPEN_PHASE, F::SIGNAL_IA, 0.0),
                                 fault(F::KIND_DC_LINK_STEP, F::SIGNAL_NONE, -20.0),
                                 fault(F::KIND_LOAD_TORQUE_STEP, F::SIGNAL_NONE, 1.0)}));
  EXPECT_EQ(ex.drive()->open_phase(), 0);
  EXPECT_EQ(ex.drive()->dc_link_v(), 250.0);
  scenario_t none = with_faults({});
  none.reset = 0;
  ex.apply_scenario(none);
  EXPECT_EQ(ex.drive()->open_phase(), -1);
  EXPECT_EQ(ex.drive()->dc_link_v(), 270.0);
  EXPECT_EQ(ex.faults_injected().count(), 0);
}

// ---- refusals -------------------------------------------------------------

std::string refusal(const scenario_fault_t& f, const plant_config& c = pmsm()) {
  return scenario_refusal(with_faults({fault(F::KIND_SENSOR_GAIN, F::SIGNAL_IA, 1.0), f}), c);
}

TEST(InjectedFaultRefusals, EachNamesTheFieldAndTheValue) {
  struct bad_case {
    scenario_fault_t f;
    const char* field;
    const char* value;
  };
  scenario_fault_t when_bad = fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0);
  when_bad.when = 3;
  scenario_fault_t threshold_armed = fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0);
  threshold_armed.threshold = 5;
  scenario_fault_t speed_nan = fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0);
  speed_nan.when = F::WHEN_SPEED_ABOVE;
  speed_nan.threshold = std::nan("");
  scenario_fault_t current_negative = fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0);
  current_negative.when = F::WHEN_CURRENT_ABOVE;
  current_negative.threshold = -1;
  const bad_case cases[] = {
      {fault(12, F::SIGNAL_NONE, 0.0), "faults[1].kind", "got 12"},
      {fault(0, F::SIGNAL_NONE, 0.0), "faults[1].kind", "got 0"},
      {fault(F::KIND_SENSOR_GAIN, F::SIGNAL_NONE, 0.5), "faults[1].signal", "'none'"},
      {fault(F::KIND_SENSOR_OFFSET, 9, 0.5), "faults[1].signal", "got 9"},
      {fault(F::KIND_OPEN_PHASE, F::SIGNAL_CURRENTS, 0.0), "faults[1].signal", "'currents'"},
      {fault(F::KIND_MESSAGE_DROP, F::SIGNAL_IA, 0.5), "faults[1].signal", "'ia'"},
      {fault(F::KIND_SENSOR_GAIN, F::SIGNAL_IA, std::nan("")), "faults[1].value", "nan"},
      {fault(F::KIND_SENSOR_NOISE, F::SIGNAL_VDC, -1.0), "faults[1].value", "got -1"},
      {fault(F::KIND_SENSOR_STUCK, F::SIGNAL_ANGLE, 7.0), "faults[1].value", "got 7"},
      {fault(F::KIND_SENSOR_GAIN, F::SIGNAL_CURRENTS, 11.0), "faults[1].value", "got 11"},
      {fault(F::KIND_MESSAGE_DROP, F::SIGNAL_NONE, 1.5), "faults[1].value", "got 1.5"},
      {fault(F::KIND_MESSAGE_LATENCY, F::SIGNAL_NONE, 2.5), "faults[1].value", "got 2.5"},
      {fault(F::KIND_MESSAGE_LATENCY, F::SIGNAL_NONE, 65.0), "faults[1].value", "got 65"},
      {fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 1.0), "faults[1].value", "got 1"},
      {fault(F::KIND_DC_LINK_STEP, F::SIGNAL_NONE, -270.0), "faults[1].value", "got -270"},
      {fault(F::KIND_LOAD_TORQUE_STEP, F::SIGNAL_NONE, INFINITY), "faults[1].value", "inf"},
      {fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0, -0.1), "faults[1].at_s", "got -0.1"},
      {fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0, INFINITY), "faults[1].at_s", "inf"},
      {when_bad, "faults[1].when", "got 3"},
      {threshold_armed, "faults[1].threshold", "got 5"},
      {speed_nan, "faults[1].threshold", "nan"},
      {current_negative, "faults[1].threshold", "got -1"},
  };
  for (const auto& c : cases) {
    const std::string r = refusal(c.f);
    EXPECT_EQ(r.rfind(std::string(c.field) + ": expected", 0), 0u) << r;
    EXPECT_NE(r.find(c.value), std::string::npos) << r;
  }
}

TEST(InjectedFaultRefusals, TheCountIsBoundedAndTheFaultsBeyondItAreNotLookedAt) {
  scenario_t s = with_faults({});
  s.num_faults = 17;
  EXPECT_EQ(scenario_refusal(s, pmsm()), "num_faults: expected 0..16, got 17");
  s.num_faults = -1;
  EXPECT_EQ(scenario_refusal(s, pmsm()), "num_faults: expected 0..16, got -1");
  s.num_faults = 0;
  s.faults[3].kind = 99;  // not in force
  EXPECT_EQ(scenario_refusal(s, pmsm()), "");
}

TEST(InjectedFaultRefusals, TheSingleChannelPlantTakesOnlyMessageFaults) {
  const plant_config fo = load_preset("seed1-first-order");
  EXPECT_NE(refusal(fault(F::KIND_MESSAGE_LATENCY, F::SIGNAL_NONE, 3.0), fo).find("faults[0].kind"),
            std::string::npos);  // fault 0 of refusal() is a sensor gain
  scenario_t s = with_faults({fault(F::KIND_MESSAGE_DUPLICATE, F::SIGNAL_NONE, 0.5),
                              fault(F::KIND_CONTROLLER_SILENT, F::SIGNAL_NONE, 0.0, 0.01)});
  EXPECT_EQ(scenario_refusal(s, fo), "");
  s.faults[1].when = F::WHEN_SPEED_ABOVE;
  s.faults[1].threshold = 1;
  EXPECT_EQ(scenario_refusal(s, fo).rfind("faults[1].when: expected armed", 0), 0u) << scenario_refusal(s, fo);
}

TEST(InjectedFaultRefusals, EveryKindHasANameAndEveryNameItsKind) {
  for (std::int8_t k = F::KIND_SENSOR_OFFSET; k <= F::KIND_LOAD_TORQUE_STEP; ++k) {
    ASSERT_NE(bus::fault_kind_name(k), nullptr) << int(k);
    EXPECT_EQ(bus::fault_kind_of(bus::fault_kind_name(k)), k);
  }
  EXPECT_EQ(bus::fault_kind_name(12), nullptr);
  EXPECT_EQ(bus::fault_kind_of("sensor_drift"), -1);
}

}  // namespace
}  // namespace relayrig::plantsim
