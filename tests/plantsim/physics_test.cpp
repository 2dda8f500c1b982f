// Physical invariants of the plantsim models. Each test computes its expected
// value independently of the model code (closed-form solutions, an independent
// equilibrium solver, conservation laws) and justifies its tolerance from the
// numerics.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bus/contract.hpp"
#include "plantsim/executive.hpp"
#include "plantsim/first_order.hpp"
#include "plantsim/plant.hpp"
#include "plantsim_test_configs.hpp"

namespace relayrig::plantsim {
namespace {

using test::config;
using test::pmsm_json;
using test::with_dc_load;

drive_command dq(double vd, double vq) {
  drive_command c;
  c.command = inverter_command::ideal_dq;
  c.vd_v = vd;
  c.vq_v = vq;
  return c;
}

void run(drive_plant& p, const drive_command& c, double seconds) {
  const auto n = static_cast<long>(std::llround(seconds / p.config().sample_time_s));
  for (long k = 0; k < n; ++k) p.step(c);
}

/// Independent steady-state solution of the dq machine under constant v_d, v_q:
/// for a trial speed w the stator equations are linear,
///   [R  -w_e L_q; w_e L_d  R] [i_d; i_q] = [v_d; v_q - w_e psi_f],
/// and the speed is the root of  T_e(w) - B w - T_c - T_load(w)  (bisection).
struct equilibrium {
  double w, id, iq, torque;
};
equilibrium solve_equilibrium(double R, double Ld, double Lq, double psi, int p, double B, double Tc,
                              double load_b, double vd, double vq) {
  auto at = [&](double w) {
    const double we = p * w;
    const double a = R, b = -we * Lq, c = we * Ld, d = R;
    const double r1 = vd, r2 = vq - we * psi;
    const double det = a * d - b * c;
    const double id = (r1 * d - b * r2) / det, iq = (a * r2 - c * r1) / det;
    const double t = 1.5 * p * (psi * iq + (Ld - Lq) * id * iq);
    return equilibrium{w, id, iq, t};
  };
  auto f = [&](double w) { return at(w).torque - B * w - Tc - load_b * w; };
  double lo = 0, hi = 1.0;
  EXPECT_GT(f(lo), 0);
  while (f(hi) > 0) hi *= 2;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) > 0 ? lo : hi) = mid;
  }
  return at(0.5 * (lo + hi));
}

// RK4's fixed points are exactly the ODE's equilibria (k1 = 0 implies k2 = k3 = k4 = 0),
// so once the transient has decayed (>= 25 of the slowest time constants here:
// e^-25 ~ 1e-11) the only error left is rounding: 1e-8 relative is generous.
TEST(PmsmSteadyState, ConstantDqVoltageMatchesAnalyticEquilibriumWithoutLoad) {
  plant_config c = config(pmsm_json());
  c.motor.coulomb_friction_nm = 0.02;
  drive_plant p(c);
  run(p, dq(-2.0, 40.0), 1.0);
  const auto e = solve_equilibrium(0.5, 0.002, 0.002, 0.04, 10, 1e-4, 0.02, 0.0, -2.0, 40.0);
  const auto& x = p.state();
  EXPECT_NEAR(x[sx::omega_m_rad_s], e.w, 1e-8 * e.w);
  EXPECT_NEAR(x[sx::id_a], e.id, 1e-8 * std::abs(e.id) + 1e-10);
  EXPECT_NEAR(x[sx::iq_a], e.iq, 1e-8 * std::abs(e.iq) + 1e-10);
  EXPECT_NEAR(p.outputs().torque_nm, e.torque, 1e-8 * e.torque + 1e-12);
}

TEST(PmsmSteadyState, InteriorMachineReluctanceTorqueMatchesAnalyticEquilibrium) {
  auto j = pmsm_json();
  j["lq_h"] = 0.004;  // interior PM: L_q > L_d, reluctance torque with i_d < 0
  plant_config c = config(j);
  drive_plant p(c);
  run(p, dq(-5.0, 20.0), 1.5);
  const auto e = solve_equilibrium(0.5, 0.002, 0.004, 0.04, 10, 1e-4, 0.0, 0.0, -5.0, 20.0);
  EXPECT_LT(e.id, 0);
  EXPECT_NEAR(p.state()[sx::omega_m_rad_s], e.w, 1e-8 * e.w);
  EXPECT_NEAR(p.state()[sx::id_a], e.id, 1e-8 * std::abs(e.id));
  EXPECT_NEAR(p.state()[sx::iq_a], e.iq, 1e-8 * std::abs(e.iq));
}

// With the DC machine clutched the shaft also carries the generator's braking
// torque k_e i_a = k_e^2 w / (R_a + R_load) (armature current steady) and its friction.
TEST(PmsmSteadyState, DcLoadMachineBrakesWithKeSquaredOverTotalResistance) {
  plant_config c = config(with_dc_load(pmsm_json()));
  drive_plant p(c);
  ASSERT_TRUE(p.load_connected());
  run(p, dq(0.0, 20.0), 2.0);  // slowest time constant J_tot / B_eff ~ 45 ms
  const double load_b = 2.0 * 2.0 / (2.5 + 20.0) + 0.002;
  const auto e = solve_equilibrium(0.5, 0.002, 0.002, 0.04, 10, 1e-4, 0.0, load_b, 0.0, 20.0);
  const auto& x = p.state();
  EXPECT_NEAR(x[sx::omega_m_rad_s], e.w, 1e-8 * e.w);
  EXPECT_NEAR(x[sx::omega_l_rad_s], e.w, 1e-8 * e.w);
  EXPECT_NEAR(x[sx::ia_a], 2.0 * e.w / 22.5, 1e-8 * 2.0 * e.w / 22.5);
  EXPECT_NEAR(p.outputs().torque_nm, (1e-4 + load_b) * e.w, 1e-8 * e.torque);
}

// At standstill with v_q = 0 no torque is produced, so the d axis is R_s + L_d s
// alone: i_d(t) = V/R (1 - e^{-t R/L}). RK4 with h = 20 us against tau = 4 ms has
// a per-step relative error ~ (h/tau)^5/120 ~ 3e-14, ~1e-10 after 1000 steps.
TEST(PmsmStandstill, DAxisStepIsFirstOrderLagWithTimeConstantLdOverRs) {
  drive_plant p(config(pmsm_json()));
  const double V = 10, R = 0.5, L = 0.002, T = 80e-6;
  for (int k = 1; k <= 1000; ++k) {
    p.step(dq(V, 0));
    const double expected = V / R * (1 - std::exp(-k * T * R / L));
    ASSERT_NEAR(p.state()[sx::id_a], expected, 1e-9 * V / R) << "step " << k;
    ASSERT_EQ(p.state()[sx::iq_a], 0.0);
    ASSERT_EQ(p.state()[sx::omega_m_rad_s], 0.0);
  }
}

// The run path: phase voltages through the inverter (d axis at theta = 0:
// v_a = V, v_b = v_c = -V/2) answering sensors of step 0 act during step 1 (the
// converter's one-period delay), so i_d(k) = V/R (1 - e^{-(k-1) T R/L}).
TEST(PmsmStandstill, RunPathDAxisStepAddsOnePeriodConverterDelay) {
  plant_executive ex(config(pmsm_json()), 7);
  const double V = 10, R = 0.5, L = 0.002, T = 80e-6;
  phase_sensors_t s{};
  for (int k = 0; k < 500; ++k) {
    ex.fill(s);
    ASSERT_EQ(s.step, k);
    const double expected = k < 1 ? 0.0 : V / R * (1 - std::exp(-(k - 1) * T * R / L));
    ASSERT_NEAR(ex.drive()->state()[sx::id_a], expected, 1e-9 * V / R) << "step " << k;
    phase_actuation_t a{};
    a.answers_step = k;
    a.command_kind = 1;
    a.inverter_enable = 1;
    a.phase_voltage_v[0] = V;
    a.phase_voltage_v[1] = -V / 2;
    a.phase_voltage_v[2] = -V / 2;
    ASSERT_EQ(ex.accept(a), actuation_verdict::accepted);
    ex.advance();
  }
  EXPECT_EQ(ex.counters().late_commands, 0);
}

// Energy balance: electrical input = copper + friction + load + damping losses
// + clutch losses + change of magnetic, cogging, kinetic and spring energy.
// The energy integrals are states of the same RK4 stepper, so the residual is
// of truncation size: with h = 20 us and the fastest motion w_e h ~ 0.06 rad the
// local relative error is ~ (0.06)^5/120 ~ 1e-8 per step on the oscillating
// terms and it mostly cancels; 1e-6 of the input energy is a tight bound.
TEST(EnergyBalance, PmfsmWithHarmonicsCoggingAndCompliantLoadBalancesToTruncationError) {
  auto j = with_dc_load(pmsm_json());
  j["machine"] = "pmfsm";
  j["pole_pairs"] = 7;
  j["lq_h"] = 0.0023;
  j["flux_wb"] = 0.06;
  j["flux_h5_wb"] = 0.0012;
  j["flux_h7_wb"] = 0.0006;
  j["cogging_torque_nm"] = 0.05;
  j["cogging_order_per_rev"] = 84;
  j["coulomb_friction_nm"] = 0.03;
  j["load_coupling"] = "compliant";
  j["load_stiffness_nm_rad"] = 500;
  j["load_damping_nms_rad"] = 0.2;
  j["load_connected"] = false;
  j["over_current_a"] = 95;  // no trip: this test is about the smooth model
  drive_plant p(config(j));
  run(p, dq(0, 25), 0.3);
  p.set_load_connected(true);  // compliant: connects with an untwisted shaft
  p.set_load_torque(0.5);
  run(p, dq(-3, 40), 0.5);
  p.set_load_torque(0.0);
  run(p, dq(0, 5), 0.3);  // regenerating: the speed falls
  p.set_load_connected(false);  // the twisted shaft's energy becomes a booked loss
  run(p, dq(0, 0), 0.1);
  ASSERT_FALSE(p.tripped()) << p.trip_cause();
  const energy_account e = p.energy();
  EXPECT_GT(e.terminal_in_j, 10.0);
  EXPECT_GT(e.shaft_damping_j, 0.0);
  EXPECT_GT(e.load_resistor_j, 0.0);
  EXPECT_LT(std::abs(e.machine_residual_j), 1e-6 * e.terminal_in_j)
      << "residual " << e.machine_residual_j << " J of " << e.terminal_in_j << " J";
}

TEST(EnergyBalance, RigidClutchImpactLossIsHalfReducedInertiaTimesSlipSquared) {
  drive_plant p(config([] {
    auto j = with_dc_load(pmsm_json());
    j["load_connected"] = false;
    return j;
  }()));
  run(p, dq(0, 30), 0.2);
  const double w0 = p.state()[sx::omega_m_rad_s];
  const double before = p.energy().discrete_loss_j;
  p.set_load_connected(true);
  const double jr = 5e-4, jl = 0.04;
  EXPECT_NEAR(p.state()[sx::omega_m_rad_s], jr * w0 / (jr + jl), 1e-12 * w0);  // momentum conserved
  EXPECT_NEAR(p.energy().discrete_loss_j - before, 0.5 * jr * jl / (jr + jl) * w0 * w0, 1e-9 * w0 * w0);
  run(p, dq(0, 30), 0.2);
  const energy_account e = p.energy();
  EXPECT_LT(std::abs(e.machine_residual_j), 1e-6 * e.terminal_in_j);
}

// Capacitor link fed by a one-way rectifier with a brake chopper; the inverter
// disabled at speed above base: the back-EMF rectifies into the link, the
// chopper dissipates. Both the machine and the link balance.
TEST(EnergyBalance, DisabledInverterAboveBaseSpeedRectifiesIntoCapacitorLinkAndBalances) {
  auto j = pmsm_json();
  j["inertia_kgm2"] = 0.01;
  j = test::with_capacitor_link(j, 1e-3, 330, 310, 30);
  drive_plant p(config(j));
  drive_state x = p.state();
  x[sx::omega_m_rad_s] = 500;  // e = p w psi = 200 V > V_dc/sqrt 3 = 156 V
  p.set_state(x);
  drive_command off;  // disabled
  run(p, off, 0.2);
  const energy_account e = p.energy();
  EXPECT_LT(e.terminal_in_j, -1.0);  // energy flowed out of the machine into the link
  EXPECT_GT(e.brake_j, 0.0);
  EXPECT_LT(std::abs(e.machine_residual_j), 1e-6 * std::abs(e.terminal_in_j));
  EXPECT_LT(std::abs(e.link_residual_j), 1e-6 * std::abs(e.terminal_in_j));
}

// The switching path: V/f phase voltages through the leg clamps with dead
// time, on a capacitor link. The dead-time error is a sign function smoothed
// over 0.05 A: RK4 meets a steep piece at every current zero crossing, so the
// residual is larger than in the smooth tests (measured 2e-7 of the input with
// 4 substeps); 1e-5 bounds it with margin and still catches any missing term
// (the dead-time voltage alone moves ~1 % of the energy).
TEST(EnergyBalance, SwitchingInverterWithDeadTimeOnCapacitorLinkBalances) {
  auto j = pmsm_json();
  j["inertia_kgm2"] = 0.005;
  j["coulomb_friction_nm"] = 0.02;
  j["dead_time_s"] = 1e-6;
  j = test::with_capacitor_link(j, 1e-3, 300, 290, 30);
  drive_plant p(config(j));
  drive_command c;
  c.command = inverter_command::pole_voltages;
  double th = 0;
  for (int k = 0; k < 15000; ++k) {
    const double t = k * 80e-6;
    const double we = t < 1.0 ? 1000 * t : std::max(0.0, 1000 - 10000 * (t - 1.0));  // up, then down
    th += we * 80e-6;
    const double v = 2 + 0.04 * we;
    for (int i = 0; i < 3; ++i) c.pole_v[i] = v * std::cos(th + 0.3 - i * 2 * std::numbers::pi / 3);
    p.step(c);
  }
  ASSERT_FALSE(p.tripped()) << p.trip_cause();
  const energy_account e = p.energy();
  EXPECT_GT(e.terminal_in_j, 100.0);
  EXPECT_LT(std::abs(e.machine_residual_j), 1e-5 * e.terminal_in_j) << e.machine_residual_j;
  EXPECT_LT(std::abs(e.link_residual_j), 1e-5 * e.terminal_in_j) << e.link_residual_j;
}

TEST(DiodeRectifier, DisabledInverterBelowBaseSpeedDrawsNoCurrent) {
  plant_config c = config(pmsm_json());
  c.motor.friction_nms = 0;
  drive_plant p(c);
  drive_state x = p.state();
  x[sx::omega_m_rad_s] = 300;  // e = 120 V < 270/sqrt 3 = 156 V
  p.set_state(x);
  run(p, drive_command{}, 0.05);
  EXPECT_EQ(p.state()[sx::id_a], 0.0);
  EXPECT_EQ(p.state()[sx::iq_a], 0.0);
  EXPECT_DOUBLE_EQ(p.state()[sx::omega_m_rad_s], 300.0);  // no braking torque
}

TEST(DiodeRectifier, DisabledInverterAboveBaseSpeedBrakesTheRotor) {
  plant_config c = config(pmsm_json());
  c.motor.friction_nms = 0;
  drive_plant p(c);
  drive_state x = p.state();
  x[sx::omega_m_rad_s] = 500;
  p.set_state(x);
  run(p, drive_command{}, 0.05);
  EXPECT_LT(p.state()[sx::omega_m_rad_s], 500.0);
  EXPECT_LT(p.energy().terminal_in_j, 0.0);
  // It brakes down to the speed where the back-EMF equals the rectifier limit.
  run(p, drive_command{}, 2.0);
  EXPECT_NEAR(p.state()[sx::omega_m_rad_s], 270 / std::numbers::sqrt3 / (10 * 0.04), 2.0);
}

// RK4 is fourth order: in a smooth configuration (no Coulomb friction, dead
// time or quantisation) the difference between solutions at h and h/2 shrinks
// 2^4 = 16 times when h halves (Richardson). The ratio tends to 16 as h -> 0;
// at these steps (w_e h <= 0.08 rad) the next term shifts it by a few percent.
TEST(Rk4Convergence, ErrorFallsSixteenfoldWhenTheSubstepHalves) {
  auto final_state = [](int substeps) {
    auto j = pmsm_json();
    j["substeps"] = substeps;
    j["lq_h"] = 0.003;
    drive_plant p(config(j));
    drive_state x = p.state();
    x[sx::omega_m_rad_s] = 100;
    x[sx::iq_a] = 3;
    p.set_state(x);
    run(p, dq(-5, 45), 0.02);
    return p.state();
  };
  const drive_state a = final_state(1), b = final_state(2), c = final_state(4), d = final_state(8);
  for (int i : {int(sx::id_a), int(sx::iq_a), int(sx::omega_m_rad_s)}) {
    const double r1 = std::abs(a[i] - b[i]) / std::abs(b[i] - c[i]);
    const double r2 = std::abs(b[i] - c[i]) / std::abs(c[i] - d[i]);
    EXPECT_NEAR(r1, 16.0, 1.5) << "state " << i;
    EXPECT_NEAR(r2, 16.0, 1.0) << "state " << i;
  }
}

// Clutching the DC machine: the same torque accelerates J_r + J_L instead of J_r.
// Measured over the first 80 us after i_q = I0 is set at standstill with v = 0:
// i_q decays as I0 e^{-t/tau}, so the mean torque is k_t I0 (tau/T)(1 - e^{-T/tau});
// the back-EMF's effect on the current in that time is ~1e-3 of it (0.5 % bound).
TEST(Clutch, ConnectingTheDcMachineRaisesTheEffectiveInertiaAsConfigured) {
  auto initial_acceleration = [](bool connected) {
    auto j = with_dc_load(pmsm_json());
    j["load_connected"] = connected;
    drive_plant p(config(j));
    drive_state x = p.state();
    x[sx::iq_a] = 10;
    p.set_state(x);
    const double t0 = p.outputs().torque_nm;
    p.step(dq(0, 0));
    return std::pair{p.state()[sx::omega_m_rad_s] / 80e-6, t0};
  };
  const auto [a_free, t_free] = initial_acceleration(false);
  const auto [a_clutched, t_clutched] = initial_acceleration(true);
  EXPECT_DOUBLE_EQ(t_free, t_clutched);
  EXPECT_NEAR(a_free / a_clutched, (5e-4 + 0.04) / 5e-4, 0.005 * (5e-4 + 0.04) / 5e-4);
  const double tau = 0.002 / 0.5, T = 80e-6;
  const double mean_torque = t_free * tau / T * (1 - std::exp(-T / tau));
  EXPECT_NEAR(mean_torque / a_free, 5e-4, 0.005 * 5e-4);
  EXPECT_NEAR(mean_torque / a_clutched, 5e-4 + 0.04, 0.005 * (5e-4 + 0.04));
}

TEST(Clutch, EqualSpeedClutchWaitsUntilTheSpeedsAgree) {
  auto j = with_dc_load(pmsm_json());
  j["load_connected"] = false;
  j["load_clutch"] = "equal-speed";
  j["load_clutch_speed_tolerance_rad_s"] = 1.0;
  drive_plant p(config(j));
  run(p, dq(0, 20), 0.1);
  p.set_load_connected(true);
  EXPECT_FALSE(p.load_connected());
  EXPECT_TRUE(p.clutch_pending());
  run(p, dq(0, 0), 0.5);  // v = 0: the back-EMF brakes the rotor towards the idle load's speed
  EXPECT_TRUE(p.load_connected());
  EXPECT_LT(p.energy().discrete_loss_j, 0.5 * 5e-4 * 1.0 * 1.0);  // slip at most the tolerance
}

// Protection: each trip fires at the first substep at which its quantity exceeds
// the threshold; the recorded value lies within one substep's change of it.
TEST(Protection, OverCurrentTripsAtThresholdAndDisablesTheInverter) {
  auto j = pmsm_json();
  j["over_current_a"] = 30;
  drive_plant p(config(j));
  p.set_rotor_locked(true);
  double last = 0;
  int k = 0;
  for (; k < 2000 && !p.tripped(); ++k) {
    last = p.state()[sx::id_a];
    p.step(dq(20, 0));  // i_d -> 40 A with tau = 4 ms: crosses 30 A at 5.5 ms
  }
  ASSERT_TRUE(p.tripped());
  EXPECT_EQ(p.faults(), bus::kFaultOverCurrent);
  EXPECT_LE(last, 30.0);
  EXPECT_NEAR(k * 80e-6, -0.004 * std::log(1 - 30.0 / 40.0), 80e-6);
  EXPECT_NE(std::string(p.trip_cause()).find("over-current"), std::string::npos);
  // the trip value is within one substep (20 us at di/dt = (40 - 30)/tau) of 30 A
  double v = 0;
  ASSERT_EQ(std::sscanf(p.trip_cause(), "over-current: phase current %lf", &v), 1);
  EXPECT_GE(v, 30.0);
  EXPECT_LE(v, 30.0 + 10.0 / 0.004 * 20e-6 * 1.01);
  run(p, dq(20, 0), 0.01);
  EXPECT_FALSE(p.inverter_enabled());
  EXPECT_EQ(p.state()[sx::id_a], 0.0);  // the diodes drove the current to zero and block
}

TEST(Protection, OverSpeedTripsAtThreshold) {
  auto j = pmsm_json();
  j["over_speed_rad_s"] = 100;
  drive_plant p(config(j));
  double last = 0;
  for (int k = 0; k < 20000 && !p.tripped(); ++k) {
    last = p.state()[sx::omega_m_rad_s];
    p.step(dq(0, 60));  // no-load speed 150 rad/s
  }
  ASSERT_TRUE(p.tripped());
  EXPECT_EQ(p.faults(), bus::kFaultOverSpeed);
  EXPECT_LE(last, 100.0);
  double v = 0;
  ASSERT_EQ(std::sscanf(p.trip_cause(), "over-speed: |omega_m| %lf", &v), 1);
  EXPECT_GE(v, 100.0);
  // dw/dt <= T/J with T <= 1.5 p psi (v_q - p w psi)/R_s = 24 N m: 0.96 rad/s per 20 us substep
  EXPECT_LE(v, 101.0);
}

TEST(Protection, OverVoltageTripsAtThresholdWhenRegenerationChargesTheLink) {
  auto j = pmsm_json();
  j["inertia_kgm2"] = 0.02;
  j = test::with_capacitor_link(j, 5e-4, 390, 380, 1e4);  // too weak to hold the link
  j["over_current_a"] = 95;
  drive_plant p(config(j));
  drive_state x = p.state();
  x[sx::omega_m_rad_s] = 650;  // e = 260 V: the rectified link heads for ~450 V
  p.set_state(x);
  double last = 0;
  for (int k = 0; k < 20000 && !p.tripped(); ++k) {
    last = p.dc_link_v();
    p.step(drive_command{});
  }
  ASSERT_TRUE(p.tripped());
  EXPECT_EQ(p.faults(), bus::kFaultOverVoltage);
  EXPECT_LE(last, 400.0);
  double v = 0;
  ASSERT_EQ(std::sscanf(p.trip_cause(), "over-voltage: DC link %lf", &v), 1);
  EXPECT_GE(v, 400.0);
  // dv/dt = i_dc / C with i_dc = 1.5 (V_dc/sqrt 3) |i| / V_dc <= 1.5/sqrt(3) 95 A: <= 3.3 V per 20 us substep
  EXPECT_LE(v, 403.3);
}

// A weak source (20 ohm) behind the capacitor cannot feed a locked-rotor d-axis
// current of 30 A: the link sags and the under-voltage trip fires at its level.
TEST(Protection, UnderVoltageTripsAtThresholdWhenTheLinkSags) {
  auto j = test::with_capacitor_link(pmsm_json(), 2e-4, 330, 310, 30);
  j["source_resistance_ohm"] = 20;
  j["under_voltage_v"] = 230;  // at 230 V the source gives 2 A (460 W) < the 675 W drawn
  drive_plant p(config(j));
  p.set_rotor_locked(true);
  double last = 0;
  drive_command c;
  c.command = inverter_command::pole_voltages;
  c.pole_v[0] = 15;  // d axis at theta = 0: v_d = 15 V
  c.pole_v[1] = -7.5;
  c.pole_v[2] = -7.5;
  for (int k = 0; k < 20000 && !p.tripped(); ++k) {
    last = p.dc_link_v();
    p.step(c);
  }
  ASSERT_TRUE(p.tripped());
  EXPECT_EQ(p.faults(), bus::kFaultUnderVoltage) << p.trip_cause();
  EXPECT_GE(last, 230.0);
  double v = 0;
  ASSERT_EQ(std::sscanf(p.trip_cause(), "under-voltage: DC link %lf", &v), 1);
  EXPECT_LE(v, 230.0);
  // |dv/dt| <= P/(C v) = 1.5 * 15 V * 30 A / (2e-4 F * 230 V) ~ 15 kV/s: <= 0.3 V per 20 us substep
  EXPECT_GE(v, 229.7);
}

TEST(Protection, ResetClearsTheLatchedFault) {
  auto j = pmsm_json();
  j["over_speed_rad_s"] = 50;
  drive_plant p(config(j));
  run(p, dq(0, 60), 0.2);
  ASSERT_TRUE(p.tripped());
  const auto steps = p.step_index();
  p.reset();
  EXPECT_FALSE(p.tripped());
  EXPECT_EQ(p.state()[sx::omega_m_rad_s], 0.0);
  EXPECT_EQ(p.step_index(), steps);  // lockstep rule 5: the counter goes on
}

// First-order plant: the exact ZOH discretisation reproduces the continuous
// step response at the samples to rounding; a dead time of 2.5 periods shifts it.
TEST(FirstOrderPlant, StepResponseMatchesContinuousSolutionAtTheSamples) {
  first_order_plant fo(config({{"machine", "first-order"}, {"k", 500}, {"p", 250}, {"sample_time_s", 80e-6}}));
  for (int k = 1; k <= 300; ++k) {
    fo.step(1.0);
    ASSERT_NEAR(fo.output(), 2.0 * (1 - std::exp(-250.0 * k * 80e-6)), 1e-13) << k;
  }
  fo.reset();
  EXPECT_EQ(fo.output(), 0.0);
  EXPECT_EQ(fo.step_index(), 300);  // lockstep rule 5: the counter goes on
}

TEST(FirstOrderPlant, FractionalDeadTimeDelaysTheContinuousResponseExactly) {
  const double T = 80e-6, h = 2.5 * T;
  first_order_plant fo(
      config({{"machine", "first-order"}, {"k", 500}, {"p", 250}, {"sample_time_s", T}, {"dead_time_s", h}}));
  for (int k = 1; k <= 300; ++k) {
    fo.step(1.0);
    const double t = k * T - h;
    ASSERT_NEAR(fo.output(), t <= 0 ? 0.0 : 2.0 * (1 - std::exp(-250.0 * t)), 1e-12) << k;
  }
}

TEST(FirstOrderPlant, RunPathHasNoConverterDelay) {
  plant_executive ex(config({{"machine", "first-order"}, {"k", 500}, {"p", 250}}), 1);
  EXPECT_EQ(ex.converter_delay_steps(), 0);
  scalar_sensors_t s{};
  ex.fill(s);
  scalar_actuation_t a{};
  a.answers_step = 0;
  a.u = 1.0;
  a.enable = 1;
  ASSERT_EQ(ex.accept(a), actuation_verdict::accepted);
  ASSERT_TRUE(ex.command_ready());
  ex.advance();
  EXPECT_NEAR(ex.first_order()->output(), 2.0 * (1 - std::exp(-250.0 * 80e-6)), 1e-15);
}

// Scenario commands act at a step boundary through the executive: a reset
// returns to rest with faults cleared (the step counter goes on) and a new noise experiment
// (the same run seed and experiment index reproduce the same noise).
TEST(Scenario, ResetReturnsToRestAndStartsAReproducibleNoiseExperiment) {
  auto j = pmsm_json();
  j["current_noise_a"] = 0.1;
  j["over_speed_rad_s"] = 20;
  const plant_config c = config(j);
  auto noise_after_reset = [&](std::uint64_t seed) {
    plant_executive ex(c, seed);
    phase_sensors_t s{};
    for (int k = 0; k < 400; ++k) {
      ex.fill(s);
      phase_actuation_t a{};
      a.answers_step = k;
      a.command_kind = 1;
      a.inverter_enable = 1;
      a.phase_voltage_v[0] = 0;
      a.phase_voltage_v[1] = 20;   // a q-axis push at theta = 0
      a.phase_voltage_v[2] = -20;
      (void)ex.accept(a);
      ex.advance();
    }
    EXPECT_TRUE(ex.drive()->tripped());  // over-speed at 20 rad/s
    scenario_t r{};
    r.reset = 1;
    r.load_resistance_ohm = 10;
    ex.apply_scenario(r);
    EXPECT_EQ(ex.step(), 400);
    EXPECT_EQ(ex.faults(), 0);
    EXPECT_EQ(ex.drive()->state()[sx::omega_m_rad_s], 0.0);
    EXPECT_EQ(ex.counters().experiments, 1);
    ex.fill(s);
    return s.phase_current_a[0];
  };
  EXPECT_EQ(noise_after_reset(5), noise_after_reset(5));
  EXPECT_NE(noise_after_reset(5), noise_after_reset(6));
}

// docs/lcm-contract.md, lockstep rule 5: step indices never repeat within a
// plant process. Across resets the published steps go on strictly increasing
// with plant time, and an answer to a step from before a reset stays stale: it
// can never be taken for the answer to a new step of the same index.
TEST(Scenario, StepIndicesNeverRepeatAcrossResets) {
  for (const bool drive : {true, false}) {
    plant_executive ex(drive ? config(pmsm_json()) : config({{"machine", "first-order"}, {"k", 500}, {"p", 250}}), 1);
    std::int64_t last_published = -1;
    for (int experiment = 0; experiment < 3; ++experiment) {
      for (int n = 0; n < 50; ++n) {
        std::int64_t step = 0;
        if (drive) {
          phase_sensors_t s{};
          ex.fill(s);
          step = s.step;
          phase_actuation_t a{};
          a.answers_step = s.step;
          a.command_kind = 1;
          (void)ex.accept(a);
        } else {
          scalar_sensors_t s{};
          ex.fill(s);
          step = s.step;
          scalar_actuation_t a{};
          a.answers_step = s.step;
          (void)ex.accept(a);
        }
        ASSERT_GT(step, last_published) << "experiment " << experiment;
        EXPECT_DOUBLE_EQ(ex.time_s(), static_cast<double>(step) * 80e-6);
        last_published = step;
        ex.advance();
      }
      scenario_t r{};
      r.reset = 1;
      r.load_resistance_ohm = 10;
      ex.apply_scenario(r);
      EXPECT_EQ(ex.step(), last_published + 1);
    }
    EXPECT_EQ(last_published, 149);
    // An answer to a step before the last reset is stale, not a new command.
    if (drive) {
      phase_actuation_t old{};
      old.answers_step = 120;
      old.command_kind = 1;
      EXPECT_EQ(ex.accept(old), actuation_verdict::stale);
    } else {
      scalar_actuation_t old{};
      old.answers_step = 120;
      EXPECT_EQ(ex.accept(old), actuation_verdict::stale);
    }
  }
}

TEST(Scenario, ClutchCommandChangesTheInertiaReportedAsGroundTruth) {
  plant_executive ex(config([] {
    auto j = with_dc_load(pmsm_json());
    j["load_connected"] = false;
    return j;
  }()), 1);
  EXPECT_DOUBLE_EQ(ex.drive()->total_inertia_kgm2(), 5e-4);
  scenario_t s{};
  s.load_connected = 1;
  s.load_resistance_ohm = 20;
  ex.apply_scenario(s);
  EXPECT_DOUBLE_EQ(ex.drive()->total_inertia_kgm2(), 5e-4 + 0.04);
  EXPECT_DOUBLE_EQ(ex.drive()->total_friction_nms(), 1e-4 + 0.002);
  s.load_connected = 0;
  ex.apply_scenario(s);
  EXPECT_DOUBLE_EQ(ex.drive()->total_inertia_kgm2(), 5e-4);
}

}  // namespace
}  // namespace relayrig::plantsim
