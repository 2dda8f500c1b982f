// The true speed-loop model (tuner/speed_loop_model.hpp) against plantsim
// itself: plantsim's plant core (plant_executive: the nonlinear machine and
// shaft integrated by RK4, the inverter with its converter delay, the sensors
// with their ADC and resolver quantisation) stepped with the emulated firmware
// (firmware::controller: Park transforms, the current PIs, the angle advance,
// the voltage limit, the resolver-difference speed estimate), exactly as
// `plantsim run` and `rig ctrl` step each other in lockstep, without the bus.
// A small sine on the current reference, held over each 4 ms speed period,
// runs about the operating speed; its response in the firmware's speed
// estimate is fitted on whole periods and compared with the model's P_v(e^{j w T_v}).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <numbers>

#include "firmware/controller.hpp"
#include "plantsim/executive.hpp"
#include "plantsim/presets.hpp"
#include "plantsim/plantsim_test_configs.hpp"
#include "tuner/relay_analysis.hpp"
#include "tuner/speed_loop_model.hpp"

namespace relayrig::tuner {
namespace {

namespace sx = plantsim::sx;
constexpr double kTs = 80e-6;
constexpr int kDivider = 50;
constexpr double kTv = kTs * kDivider;
// The current loop's 60 degree design from a relay test with 5 samples of
// inserted delay on the EMA machine (rig tune --loop current_q on ema-pmsm-10pp).
constexpr double kCurrentKp = 4.081249035267324;
constexpr double kCurrentKi = 3516.5840931136904;

// The model's parameters from the plant's configuration, as the rig builds them
// from ground_truth_t and the preset's JSON.
speed_loop_truth truth_of(const plantsim::plant_config& c, double speed_rad_s) {
  speed_loop_truth t;
  t.rs_ohm = c.motor.rs_ohm;
  t.ld_h = c.motor.ld_h;
  t.lq_h = c.motor.lq_h;
  t.flux_wb = c.motor.flux_wb;
  t.pole_pairs = c.motor.pole_pairs;
  t.load_connected = c.load.present && c.load.connected_at_start;
  t.inertia_kgm2 = c.motor.inertia_kgm2 + (t.load_connected ? c.load.inertia_kgm2 : 0.0);
  t.friction_nms = c.motor.friction_nms + (t.load_connected ? c.load.friction_nms : 0.0);
  t.coulomb_friction_nm = c.motor.coulomb_friction_nm;
  t.converter_delay_steps = c.inverter.converter_delay_steps;
  t.load_ke_vs_rad = c.load.ke_vs_rad;
  t.load_ra_ohm = c.load.ra_ohm;
  t.load_la_h = c.load.la_h;
  t.load_resistance_ohm = c.load.resistance_ohm;
  t.current_sample_time_s = c.sample_time_s;
  t.speed_loop_divider = kDivider;
  t.current_kp = kCurrentKp;
  t.current_ki = kCurrentKi;
  t.speed_rad_s = speed_rad_s;
  // The firmware below is not calibrated: its frame leads the rotor's by the resolver's offset.
  t.frame_error_rad = c.sensors.resolver_offset_rad;
  return t;
}

// Least-squares phasor of x[n] = a + b n + c n^2 + Re(X e^{j w n T_v}) over the
// samples given (the offset and the slow return of the operating point removed).
std::complex<double> phasor(const std::vector<double>& x, std::size_t first, double omega) {
  const auto n = static_cast<Eigen::Index>(x.size() - first);
  Eigen::MatrixXd a(n, 5);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double k = static_cast<double>(first) + static_cast<double>(i);
    a(i, 0) = 1.0;
    a(i, 1) = k;
    a(i, 2) = k * k;
    a(i, 3) = std::cos(omega * k * kTv);
    a(i, 4) = std::sin(omega * k * kTv);
    y(i) = x[first + static_cast<std::size_t>(i)];
  }
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(y);
  return {c(3), -c(4)};
}

struct sine_result {
  std::complex<double> measured;  // speed estimate over current reference, first harmonic
  double speed_min = 0, speed_max = 0;
};

// A sine of `amplitude_a` about i_q0 on the q-axis current reference, changed
// at each speed period's first plant step (where the speed loop's i_q* changes),
// `periods_per_cycle` speed periods per cycle; the shaft starts at w_0 and the
// response is fitted after `settle_cycles`. Before the sine the current loop
// holds i_q0 for `preroll_s`: its integrator starts from zero and has to build
// the operating voltage (20 V at 50 rad/s), a dip of i_q that leaves the shaft
// a few rad/s slow, to return with the mechanical time constant J_eff/B_eq.
sine_result sine_test(const plantsim::plant_config& config, const speed_loop_truth& truth, int periods_per_cycle,
                      double amplitude_a, int settle_cycles, int cycles, double preroll_s) {
  plantsim::plant_executive plant(config, 1);
  plantsim::drive_state x = plant.drive()->state();
  x[sx::omega_m_rad_s] = truth.speed_rad_s;
  x[sx::omega_l_rad_s] = truth.speed_rad_s;
  if (truth.load_connected)
    x[sx::ia_a] = truth.load_ke_vs_rad * truth.speed_rad_s / (truth.load_ra_ohm + truth.load_resistance_ohm);
  // The operating current in the rotor's frame (the firmware's is turned by frame_error_rad).
  x[sx::iq_a] = std::cos(truth.frame_error_rad) * truth.operating_current_a();
  x[sx::id_a] = -std::sin(truth.frame_error_rad) * truth.operating_current_a();
  plant.drive()->set_state(x);

  firmware::controller ctrl({});
  ctrl_command_t cmd = firmware::initial_command();
  cmd.mode = ctrl_command_t::MODE_CLOSED_LOOP;
  cmd.loop = ctrl_command_t::LOOP_CURRENT_Q;
  cmd.current_kp = kCurrentKp;
  cmd.current_ki = kCurrentKi;
  cmd.current_limit_a = 30.0;
  cmd.voltage_limit_v = 200.0;
  const double omega = 2.0 * std::numbers::pi / (periods_per_cycle * kTv);
  const int periods = (settle_cycles + cycles) * periods_per_cycle + 1;
  std::vector<double> u, y;
  phase_sensors_t s{};
  phase_actuation_t a{};
  ctrl_ack_t ack{};
  const std::int64_t first_period = plant.step() / kDivider + 1 + std::lround(preroll_s / kTv);
  // Up to the first speed period boundary: the current loop at i_q0.
  cmd.reference = truth.operating_current_a();
  cmd.request_id = 1;
  ctrl.command(cmd, ack);
  EXPECT_TRUE(ack.accepted) << ack.reason;
  sine_result r;
  r.speed_min = 1e300, r.speed_max = -1e300;
  while (static_cast<long>(y.size()) < periods) {
    plant.fill(s);
    if (s.step % kDivider == 0 && s.step / kDivider >= first_period) {
      // A cosine: the speed's response, its integral, then starts without an offset.
      const double n = static_cast<double>(u.size());
      cmd.reference = truth.operating_current_a() + amplitude_a * std::cos(omega * n * kTv);
      ++cmd.request_id;
      ctrl.command(cmd, ack);  // a new reference for a running loop: bumpless
      u.push_back(cmd.reference);
    }
    ctrl.step_phase(s, a);
    if (s.step % kDivider == 0 && s.step / kDivider > first_period) {
      // w[n] belongs to the period that began at this step; it is the
      // response to the references of the periods before.
      y.push_back(ctrl.speed_estimate_rad_s());
      if (static_cast<int>(y.size()) > settle_cycles * periods_per_cycle) {
        r.speed_min = std::min(r.speed_min, y.back());
        r.speed_max = std::max(r.speed_max, y.back());
      }
    }
    EXPECT_EQ(plant.accept(a), plantsim::actuation_verdict::accepted);
    plant.advance();
    if (plant.faults() != 0) {
      ADD_FAILURE() << "plant fault " << plant.drive()->trip_cause();
      return r;
    }
  }
  // y[n] was taken at the start of period n + 1 of u: shift by one period.
  y.insert(y.begin(), truth.speed_rad_s);
  y.resize(u.size());
  const std::size_t first = static_cast<std::size_t>(settle_cycles * periods_per_cycle);
  r.measured = phasor(y, first, omega) / phasor(u, first, omega);
  return r;
}

// The preset's sensors without noise, offsets and gain errors (those are the
// estimators' business, checked in the campaign); the ADC and resolver
// quantisation stay.
plantsim::plant_config quiet(nlohmann::json j) {
  j["current_noise_a"] = 0.0;
  j["resolver_noise_rad"] = 0.0;
  j["dc_link_noise_v"] = 0.0;
  j["current_offset_a"] = {0.0, 0.0, 0.0};
  j["current_gain_error"] = {0.0, 0.0, 0.0};
  return plantsim::parse_preset(j, "quiet");
}

// The current loop rejects the back-EMF p psi w only through its integrator:
// at low frequency i_q - i_q* = -(s/K_i) p psi w, a torque -k_t p psi/K_i s w,
// i.e. k_t p psi/K_i of inertia added to the shaft's (14 % on the EMA machine).
double apparent_inertia_kgm2(const speed_loop_truth& t) {
  return t.inertia_kgm2 + t.torque_constant_nm_a() * t.pole_pairs * t.flux_wb / t.current_ki;
}

constexpr double kMinSineCurrentA = 0.25;

// 1 % of |P_v| in the complex plane bounds the magnitude to 1 % and the phase
// to 0.01 rad (0.57 deg): the error a design's achieved margin inherits.
constexpr double kRelTol = 0.01;

void expect_agreement(const plantsim::plant_config& config, double speed_rad_s, std::initializer_list<int> cycles,
                      double speed_ripple_rad_s) {
  const speed_loop_truth truth = truth_of(config, speed_rad_s);
  const speed_loop_model model(truth);
  const double preroll_s = 2.0 * apparent_inertia_kgm2(truth) / truth.equivalent_damping_nms();
  for (const int p : cycles) {
    const double omega = 2.0 * std::numbers::pi / (p * kTv);
    const std::complex<double> g = model.response(omega);
    // A sine of the current that moves the speed by about speed_ripple_rad_s,
    // and at least ten steps of the current ADC (24 mA for 12 bits over +-50 A),
    // whose quantisation, like the dry friction's 33 mA, a smaller one would meet.
    const double amplitude_a = std::max(speed_ripple_rad_s / std::abs(g), kMinSineCurrentA);
    const sine_result r = sine_test(config, truth, p, amplitude_a, 2, 4, preroll_s);
    const double rel = std::abs(r.measured - g) / std::abs(g);
    EXPECT_LT(rel, kRelTol) << "omega " << omega << " rad/s: model " << std::abs(g) << " at " << std::arg(g)
                            << " rad, plantsim " << std::abs(r.measured) << " at " << std::arg(r.measured) << " rad";
    EXPECT_LT(std::abs(std::abs(r.measured) / std::abs(g) - 1.0), kRelTol);
    // The shaft stayed well away from standstill, where the dry friction's sign
    // changes (within 0.05 rad/s), and near w_0 (on the EMA machine the
    // pre-roll's dip is not quite recovered and the slowest sine swings 22 rad/s).
    EXPECT_GT(r.speed_min, 0.2 * speed_rad_s);
    EXPECT_LT(r.speed_max, 1.5 * speed_rad_s);
    std::printf("  omega %7.2f rad/s  |P| model %.5g  plantsim %.5g  (%.3f %%)  phase model %.5f  plantsim %.5f rad\n",
                omega, std::abs(g), std::abs(r.measured), 100.0 * (std::abs(r.measured) / std::abs(g) - 1.0),
                std::arg(g), std::arg(r.measured));
  }
}

TEST(SpeedLoopModel, AgreesWithPlantsimAndTheFirmwareOnTheEmaPmsmToOnePercent) {
  // 16..128 speed periods per cycle: 98 to 12 rad/s, around the relay's
  // oscillation (87 rad/s with one sample of inserted delay) and below it.
  expect_agreement(quiet(plantsim::preset_json("ema-pmsm-10pp")), 50.0, {16, 32, 64, 128}, 3.0);
}

TEST(SpeedLoopModel, AgreesWithPlantsimWhenTheFirmwareRunsOnAnUncalibratedResolver) {
  // ema-pmsm-10pp's resolver is mounted 0.3 rad off, and the firmware above
  // runs uncalibrated: its frame leads the rotor's by that. Here 0.8 rad
  // (cos 0.8 = 0.70: 30 % of the torque per ampere gone, and a d current of
  // sin 0.8 = 72 % of the q current's): the model must follow the turned frame,
  // not scale the torque only.
  auto j = plantsim::preset_json("ema-pmsm-10pp");
  j["resolver_offset_rad"] = 0.8;
  expect_agreement(quiet(j), 50.0, {16, 64}, 3.0);
}

TEST(SpeedLoopModel, AgreesWithPlantsimWithTheDcLoadMachineClutched) {
  // J 81 times the rotor's, the armature's braking k_e^2/(R_a + R_load) = 0.18 N m s/rad.
  auto j = plantsim::test::with_dc_load(plantsim::test::pmsm_json());
  j["coulomb_friction_nm"] = 0.02;
  j["resolver_bits"] = 12;
  j["adc_bits"] = 12;
  j["substeps"] = 2;
  expect_agreement(quiet(j), 30.0, {16, 64, 256}, 1.0);
}

TEST(SpeedLoopModel, TendsToTheShaftAtLowFrequency) {
  // Below the current loop's and the speed period's time scales the loop is the
  // shaft k_t/(J_eff s + B_eq), J_eff with the back-EMF's apparent inertia
  // (above); the estimate's delay T_v is negligible (omega T_v = 4e-4 rad).
  for (const bool loaded : {false, true}) {
    auto j = plantsim::test::pmsm_json();
    if (loaded) j = plantsim::test::with_dc_load(j);
    const speed_loop_truth t = truth_of(plantsim::test::config(j), 30.0);
    const speed_loop_model model(t);
    const double w = 0.1;
    const std::complex<double> shaft =
        t.torque_constant_nm_a() / (std::complex<double>(0.0, w * apparent_inertia_kgm2(t)) + t.equivalent_damping_nms());
    const std::complex<double> g = model.response(w);
    EXPECT_LT(std::abs(g - shaft) / std::abs(shaft), 2e-3) << (loaded ? "loaded" : "unloaded");
  }
}

TEST(SpeedLoopModel, RefusesParametersThatDescribeNoDriveNamingTheField) {
  speed_loop_truth t = truth_of(plantsim::test::config(plantsim::test::pmsm_json()), 30.0);
  t.speed_rad_s = 0.0;
  EXPECT_NE(t.why_invalid().find("speed_rad_s"), std::string::npos);
  EXPECT_THROW(speed_loop_model{t}, std::invalid_argument);
  t.speed_rad_s = 30.0;
  t.inertia_kgm2 = std::nan("");
  EXPECT_NE(t.why_invalid().find("inertia_kgm2"), std::string::npos);
}

TEST(SpeedLoopModel, APiDesignedOnTheModelsPointAchievesItsMarginOnTheModel) {
  // Seed 1 eqs. 14-17 on an exact point of the model must give back the
  // requested margin on the same model: the design and the margin search agree.
  const speed_loop_truth t = truth_of(plantsim::test::config(plantsim::test::pmsm_json()), 50.0);
  const speed_loop_model model(t);
  const double w = 60.0;
  const std::complex<double> g = model.response(w);
  const double phi = std::arg(g) - (std::arg(g) > 0 ? 2 * std::numbers::pi : 0.0);
  const double pm = 50.0 * std::numbers::pi / 180.0;
  const double ti = std::tan(pm - phi - std::numbers::pi / 2) / w;
  const double kp = ti * w / (std::abs(g) * std::sqrt(1 + ti * w * ti * w));
  const auto ev = model.evaluate_pi(kp, kp / ti, 2.0);
  ASSERT_TRUE(ev.loop.stable);
  ASSERT_TRUE(ev.loop.margins.phase_margin_deg);
  // The firmware's Tustin PI differs from the continuous PI of eqs. 16-17 only
  // in its integral term, by (w T_v/2) cot(w T_v/2) = 1 - (w T_v)^2/12 = 0.995
  // at w T_v = 0.24 rad: a few tenths of a degree.
  EXPECT_NEAR(*ev.loop.margins.phase_margin_deg, 50.0, 0.5);
  EXPECT_GT(ev.peak_current_per_unit_step, kp * 0.99);  // at least the proportional kick
}

}  // namespace
}  // namespace relayrig::tuner

// The firmware's speed relay about w_0 on plantsim's plant core: it brings the
// shaft to w_0 itself, relays i_q0 +- U, and the Fourier estimate of its
// record is the model's response at the oscillation's frequency.
namespace relayrig::tuner {
namespace {

struct speed_relay_run {
  relay_record record;
  std::vector<std::int64_t> first_steps;
  double bias_a = 0.0;
};

speed_relay_run run_speed_relay(const plantsim::plant_config& config, double speed_rad_s, double amplitude_a,
                                int delay_samples, int record_samples) {
  plantsim::plant_executive plant(config, 1);
  firmware::controller ctrl({});
  ctrl_command_t cmd = firmware::initial_command();
  cmd.mode = ctrl_command_t::MODE_RELAY;
  cmd.loop = ctrl_command_t::LOOP_SPEED;
  cmd.current_kp = kCurrentKp;
  cmd.current_ki = kCurrentKi;
  cmd.current_limit_a = 20.0;
  cmd.voltage_limit_v = 200.0;
  cmd.reference = speed_rad_s;
  cmd.relay_amplitude = amplitude_a;
  cmd.relay_delay_samples = delay_samples;
  cmd.relay_filter_tc_s = kTv / 0.3;
  cmd.record_samples = record_samples;
  cmd.request_id = 1;
  ctrl_ack_t ack{};
  ctrl.command(cmd, ack);
  EXPECT_TRUE(ack.accepted) << ack.reason;
  speed_relay_run out;
  phase_sensors_t s{};
  phase_actuation_t a{};
  const long max_steps = static_cast<long>(record_samples + firmware::kSpeedRelayMaxApproachPeriods + 10) * kDivider;
  for (long k = 0; k < max_steps && static_cast<int>(out.record.plant_output.size()) < record_samples; ++k) {
    plant.fill(s);
    ctrl.step_phase(s, a);
    if (ctrl.record_ready()) {
      const test_record_t& b = ctrl.record_block();
      out.first_steps.push_back(b.first_step);
      EXPECT_DOUBLE_EQ(b.sample_time_s, kTv);
      for (int i = 0; i < b.count; ++i) {
        out.record.relay_output.push_back(b.relay_output[i]);
        out.record.relay_input.push_back(b.relay_input[i]);
        out.record.plant_input.push_back(b.loop_input[i]);
        out.record.plant_output.push_back(b.loop_output[i]);
      }
      ctrl.record_taken();
    }
    EXPECT_EQ(plant.accept(a), plantsim::actuation_verdict::accepted);
    plant.advance();
    if (plant.faults() != 0) {
      ADD_FAILURE() << "plant fault " << plant.drive()->trip_cause();
      break;
    }
  }
  out.bias_a = ctrl.speed_relay_bias_a();
  return out;
}

TEST(SpeedRelay, RunsAboutTheOperatingSpeedAndIdentifiesTheModelsPoint) {
  const plantsim::plant_config config = quiet(plantsim::preset_json("ema-pmsm-10pp"));
  const double w0 = 50.0;
  for (const int delay : {1, 3}) {
    const speed_relay_run run = run_speed_relay(config, w0, 1.0, delay, 1500);
    ASSERT_EQ(run.record.plant_output.size(), 1500u);
    // The record counts speed periods: consecutive blocks 64 samples apart.
    for (std::size_t i = 1; i < run.first_steps.size(); ++i) EXPECT_EQ(run.first_steps[i] - run.first_steps[i - 1], 64);
    relay_analysis_options opt;
    opt.sample_time_s = kTv;
    opt.loop_delay_s = delay * kTv;
    opt.filter_tc_s = kTv / 0.3;
    const relay_analysis an = analyze_relay_record(run.record, opt);
    ASSERT_TRUE(an.ok()) << "delay " << delay << ": " << an.failure_reason;
    speed_loop_truth t = truth_of(config, w0);
    const speed_loop_model model(t);
    const std::complex<double> g = model.response(an.fourier->omega_rad_s);
    std::printf("  delay %d: period %.2f samples, %d clean cycles, i_q0 %.4f A (true %.4f), |G| %.5g vs %.5g, phase %.5f vs %.5f\n",
                delay, an.period_samples, an.quality.clean_cycles, run.bias_a, t.operating_current_a(),
                an.fourier->magnitude, std::abs(g), an.fourier->phase_rad, lagging_phase_rad(g));
    EXPECT_NEAR(an.fourier->magnitude / std::abs(g), 1.0, kRelTol);
    EXPECT_NEAR(an.fourier->phase_rad, lagging_phase_rad(g), kRelTol);
    EXPECT_NEAR(run.bias_a, t.operating_current_a(), 0.01);
  }
}

}  // namespace
}  // namespace relayrig::tuner
