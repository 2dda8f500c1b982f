// The relay test's elements (control/delay_line.hpp, lowpass_filter.hpp, relay.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "control/relay.hpp"

namespace relayrig::control {
namespace {

constexpr double kTs = 80e-6;  // [s]

TEST(DelayLine, DelaysExactlyMSamplesUpToItsCapacity) {
  for (const int m : {0, 1, 7, kMaxDelaySamples}) {
    delay_line line(m);
    // x[n] = n + 1: the output at n is n + 1 - m, and 0 (rest) before the start.
    for (int n = 0; n < 3 * kMaxDelaySamples; ++n) {
      const double expected = n >= m ? static_cast<double>(n + 1 - m) : 0.0;
      ASSERT_EQ(line.step(n + 1.0), expected) << "M = " << m << ", n = " << n;
    }
  }
}

TEST(DelayLine, RefusesADelayBeyondItsCapacityNamingTheValue) {
  EXPECT_TRUE(delay_line::fits(kMaxDelaySamples));
  EXPECT_FALSE(delay_line::fits(kMaxDelaySamples + 1));
  EXPECT_FALSE(delay_line::fits(-1));
  try {
    delay_line line(kMaxDelaySamples + 1);
    FAIL() << "accepted M = capacity + 1";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "delay_samples: expected 0..1024, got 1025");
  }
  EXPECT_THROW(delay_line(-1), std::invalid_argument);
}

TEST(TustinLowpass, UnityDcGainAndThePoleOfTheBilinearMap) {
  for (const double tf : {kTs / 0.3, 1e-3, 0.4 * kTs}) {
    tustin_lowpass f;
    f.configure(tf, kTs);
    // Pole (2 T_f - T_s)/(2 T_f + T_s), from s = -1/T_f mapped by z = (1 + s T/2)/(1 - s T/2).
    const double s = -1.0 / tf;
    const double mapped = (1.0 + s * kTs / 2.0) / (1.0 - s * kTs / 2.0);
    EXPECT_NEAR(f.pole(), mapped, 1e-15) << tf;
    // The impulse response decays by the pole from the second sample on (numerator z + 1).
    const double h0 = f.step(1.0), h1 = f.step(0.0), h2 = f.step(0.0);
    EXPECT_NEAR(h1 / h0, 1.0 + f.pole(), 1e-14);
    EXPECT_NEAR(h2 / h1, f.pole(), 1e-14);
    // Unity gain at DC: a held step settles at exactly 1 (not at 0, as the
    // printed (z - 1) numerator of seed 1 eq. 20 would).
    f.reset();
    double y = 0.0;
    for (int n = 0; n < 20000; ++n) y = f.step(1.0);
    EXPECT_NEAR(y, 1.0, 1e-12) << tf;
  }
}

TEST(TustinLowpass, Seed1Eq20Coefficients) {
  // T_f = T_s/0.3 (eq. 19 with lg 0.5 ~ -0.3): f(z) = 0.1304 (z + 1)/(z - 0.7391).
  tustin_lowpass f;
  f.configure(kTs / 0.3, kTs);
  EXPECT_NEAR(f.gain(), 0.1304, 5e-5);
  EXPECT_NEAR(f.pole(), 0.7391, 5e-5);
}

TEST(TustinLowpass, FrequencyResponseEqualsTheContinuousFilterAtTheWarpedFrequency) {
  // Tustin maps s = j (2/T) tan(w T/2) to z = e^{jwT}: the stepped filter's
  // steady response at w equals 1/(T_f s + 1) there.
  const double tf = kTs / 0.3;
  const int period = 24;  // samples per period
  const double w = 2.0 * std::numbers::pi / (period * kTs);
  tustin_lowpass f;
  f.configure(tf, kTs);
  std::complex<double> y1{0.0, 0.0}, x1{0.0, 0.0};
  for (int n = 0; n < 200 * period; ++n) {  // the transient decays as 0.74^n
    const double x = std::cos(w * n * kTs);
    const double y = f.step(x);
    if (n >= 199 * period) {
      y1 += y * std::polar(1.0, -w * n * kTs);
      x1 += x * std::polar(1.0, -w * n * kTs);
    }
  }
  const std::complex<double> s{0.0, 2.0 / kTs * std::tan(w * kTs / 2.0)};
  EXPECT_LT(std::abs(y1 / x1 * (tf * s + 1.0) - 1.0), 1e-12);
}

TEST(TustinLowpass, ZeroTimeConstantIsNoFilter) {
  tustin_lowpass f;
  f.configure(0.0, kTs);
  for (const double x : {1.0, -2.0, 0.5}) EXPECT_EQ(f.step(x), x);
  EXPECT_THROW(f.configure(-1.0, kTs), std::invalid_argument);
}

TEST(Relay, StartsAtPlusUSwitchesOnSignAndHoldsAtZero) {
  relay r;
  r.start(5.0, 0.5);
  EXPECT_EQ(r.step(0.0), 5.5);    // from rest: +U
  EXPECT_EQ(r.step(-1.0), -4.5);  // bias - U
  EXPECT_EQ(r.step(0.0), -4.5);   // no sign change: keeps -U
  EXPECT_EQ(r.step(1e-300), 5.5);
}

TEST(RelayTest, IsTheDelayLineThenTheFilterThenTheRelay) {
  // The composition of seed 1 Fig. 5 against its parts stepped separately.
  const relay_settings settings{2.0, 0.0, 5, kTs / 0.3};
  relay_test composed;
  composed.start(settings, kTs);
  delay_line line(5);
  tustin_lowpass filter;
  filter.configure(settings.filter_tc_s, kTs);
  relay parts;
  parts.start(2.0, 0.0);
  for (int n = 0; n < 500; ++n) {
    const double e = std::sin(0.05 * n) + 0.3 * std::cos(0.31 * n);
    const relay_sample s = composed.step(e);
    const double ef = filter.step(line.step(e));
    ASSERT_EQ(s.input, ef) << n;
    ASSERT_EQ(s.output, parts.step(ef)) << n;
  }
}

}  // namespace
}  // namespace relayrig::control
