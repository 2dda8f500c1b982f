// The Tustin PI with anti-windup (control/pi_controller.hpp) as the firmware runs it.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>

#include "control/pi_controller.hpp"

namespace relayrig::control {
namespace {

constexpr double kTs = 80e-6;  // [s]

// The first harmonic sum_n x[n] e^{-j w n T} over [0, count).
template <class F>
std::complex<double> harmonic(F x, int count, double omega, double ts) {
  std::complex<double> sum{0.0, 0.0};
  for (int n = 0; n < count; ++n) sum += x(n) * std::polar(1.0, -omega * n * ts);
  return sum;
}

TEST(TustinPi, SteppedFrequencyResponseEqualsTheBilinearMapOfKpPlusKiOverS) {
  // Seed 1 Table 1's tau = 400 us design, K_p = 3.157, K_i = K_p * 1388 [1/s].
  const auto gains = pi_gains::from_kp_ki(3.157, 3.157 * 1388.0);
  for (const int period : {8, 40, 400}) {  // samples per period of the test sinusoid
    const double omega = 2.0 * std::numbers::pi / (period * kTs);
    pi_controller pi;
    pi.configure(gains, kTs);
    std::vector<double> u(static_cast<std::size_t>(period)), e(u.size());
    for (int n = 0; n < period; ++n) {
      e[n] = std::cos(omega * n * kTs);
      u[n] = pi.step(e[n]);
    }
    // From rest, u[n] = Re(C(z) z^n) + a constant (the integrator's), and a
    // constant has no first harmonic over whole periods: U1/E1 = C(e^{jwT}).
    const auto measured = harmonic([&](int n) { return u[n]; }, period, omega, kTs) /
                          harmonic([&](int n) { return e[n]; }, period, omega, kTs);
    const std::complex<double> z = std::polar(1.0, omega * kTs);
    const std::complex<double> s = 2.0 / kTs * (z - 1.0) / (z + 1.0);  // Tustin's s
    const std::complex<double> bilinear = gains.kp + gains.ki / s;
    EXPECT_LT(std::abs(measured / bilinear - 1.0), 1e-12) << period;
    EXPECT_LT(std::abs(tustin_pi::of(gains, kTs).response(z) / bilinear - 1.0), 1e-13) << period;
  }
}

TEST(TustinPi, OutputHoldsAtTheLimitWhileSaturatedAndRecoversAtOnce) {
  const double limit = 5.0;
  const auto gains = pi_gains::from_kp_ki(0.2, 400.0);
  pi_controller pi;
  pi.configure(gains, 1e-3, limit);
  // An error the output cannot answer: without anti-windup the integral would
  // grow by K_i T_s e = 4 per sample, to 4000 after 1000 samples. The first
  // sample is still linear, K_p e + K_i T_s e/2 = 2 + 2; from the second on the
  // output reaches the limit and holds there (an integrator frozen at 2 would
  // leave it stuck at 4).
  EXPECT_DOUBLE_EQ(pi.step(10.0), 4.0);
  for (int n = 1; n < 1000; ++n) ASSERT_EQ(pi.step(10.0), limit) << n;
  EXPECT_LE(pi.integral(), limit);
  // The error reverses: the output leaves the limit on the first sample (no
  // wound-up integral to unwind) ...
  double u_prev = pi.step(-1.0);
  EXPECT_LT(u_prev, limit);
  // ... and from then on, unsaturated, follows the linear Tustin recurrence
  // u[n] = u[n-1] + c0 e[n] + c1 e[n-1].
  const auto c = tustin_pi::of(gains, 1e-3);
  double e_prev = -1.0;
  for (int n = 0; n < 5; ++n) {
    const double e = -0.001 * n;
    const double u = pi.step(e);
    ASSERT_LT(std::abs(u), limit);
    EXPECT_NEAR(u, u_prev + c.c0 * e + c.c1 * e_prev, 1e-12) << n;
    u_prev = u;
    e_prev = e;
  }
}

TEST(PiGains, BothFormsAgree) {
  const auto a = pi_gains::from_kp_ti(2.0, 0.5);
  EXPECT_DOUBLE_EQ(a.ki, 4.0);
  const auto b = pi_gains::from_kp_ki(2.0, 4.0);
  EXPECT_DOUBLE_EQ(b.ti_s, 0.5);
  EXPECT_TRUE(std::isinf(pi_gains::from_kp_ki(2.0, 0.0).ti_s));  // no integral action
}

}  // namespace
}  // namespace relayrig::control
