// Every control element steps without a heap allocation (they run once per 80 us period).
#include <gtest/gtest.h>

#include <cmath>

#include "control/pi_controller.hpp"
#include "control/relay.hpp"
#include "control/zoh_plant.hpp"
#include "support/alloc_counter.hpp"

namespace relayrig::control {
namespace {

TEST(ControlElements, SteppingAllocatesNothing) {
  const double ts = 80e-6;
  // Configuration may allocate (exception messages are built only on failure); stepping may not.
  zoh_first_order plant(discretize_zoh({500.0, 250.0, 2.5 * ts}, ts));
  pi_controller pi;
  pi.configure(pi_gains::from_kp_ki(3.157, 3.157 * 1388.0), ts, 10.0);
  relay_test relay;
  relay.start({5.0, 0.0, 5, ts / 0.3}, ts);
  tustin_lowpass filter;
  filter.configure(ts / 0.3, ts);
  delay_line line(kMaxDelaySamples);
  testing::allocation_scope scope;
  double sum = 0.0;
  for (int n = 0; n < 20000; ++n) {
    const double y = plant.output();
    const double u = n < 10000 ? pi.step(1.0 - y) : relay.step(-y).output;
    plant.step(u);
    sum += filter.step(line.step(u));
  }
  EXPECT_EQ(scope.count(), 0);
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
}  // namespace relayrig::control
