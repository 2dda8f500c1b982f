// Seed 2 design and closed-loop evaluation timings (goal: each under 1 ms, so
// that a 5 x 5 design grid with evaluation takes milliseconds).
#include <benchmark/benchmark.h>

#include "tuner/closed_loop.hpp"
#include "tuner/pole_placement.hpp"

namespace relayrig::tuner {
namespace {

const first_order_plant kSeed2 = first_order_plant::from_gain_and_time_constant(1.0, 4.0, 1.0);

// Lambert W design (eqs. 12-13 and the direct cross-check) with the dominance
// check by collocation of the delay equation (order 24, 50 x 50 eigenproblem).
void BM_LambertWDesignWithDominanceCheck(benchmark::State& state) {
  for (auto _ : state) {
    auto out = design_lambert_w_pi(kSeed2, 0.85, 0.3);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_LambertWDesignWithDominanceCheck)->Unit(benchmark::kMicrosecond);

// Continuous loop with exact dead time on seed 2's plant, 30 s horizon: roots,
// margins, bandwidth, step response (dt = 5 ms) and its metrics.
void BM_EvaluateSeed2Continuous(benchmark::State& state) {
  for (auto _ : state) {
    auto ev = evaluate_pi_loop(kSeed2, 0.86903, 0.27410);
    benchmark::DoNotOptimize(ev);
  }
}
BENCHMARK(BM_EvaluateSeed2Continuous)->Unit(benchmark::kMicrosecond);

// Seed 1's current loop 500/(s + 250) sampled at 80 us (ZOH, Tustin PI), the
// seed 1 Table 1 design for tau = 400 us; 30 s horizon ended at rest.
void BM_EvaluateCurrentLoopSampled80us(benchmark::State& state) {
  const first_order_plant current{500.0, 250.0, 0.0};
  evaluation_options opt;
  opt.sample_time_s = 80e-6;
  for (auto _ : state) {
    auto ev = evaluate_pi_loop(current, 3.157, 3.157 * 1388.0, opt);
    benchmark::DoNotOptimize(ev);
  }
}
BENCHMARK(BM_EvaluateCurrentLoopSampled80us)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace relayrig::tuner
