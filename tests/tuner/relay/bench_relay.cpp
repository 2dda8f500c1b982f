// Benchmarks of the seed 1 pipeline: one relay-sim + design on the seed plant
// (goal < 1 ms) and a 5 x 5 grid (delays x phase margins) with verification.
#include <benchmark/benchmark.h>

#include "tuner/campaign.hpp"
#include "tuner/relay_seed1_tables.hpp"

namespace relayrig::tuner {
namespace {

const first_order_plant seed_plant = seed1::plant;
relay_experiment_config seed_config(int m) { return seed1::relay_config(m); }

void BM_RelaySimAndDesign(benchmark::State& state) {
  for (auto _ : state) {
    const auto id = identify_by_relay(seed_plant, seed_config(5));
    const auto row = design_and_verify(id, nyquist_estimator::fourier, 60.0, seed_plant);
    benchmark::DoNotOptimize(row.design.gains.kp);
  }
}
BENCHMARK(BM_RelaySimAndDesign)->Unit(benchmark::kMicrosecond);

void BM_RelaySimOnly(benchmark::State& state) {
  for (auto _ : state) {
    const auto id = identify_by_relay(seed_plant, seed_config(5));
    benchmark::DoNotOptimize(id.fourier.magnitude);
  }
}
BENCHMARK(BM_RelaySimOnly)->Unit(benchmark::kMicrosecond);

void BM_Grid5x5(benchmark::State& state) {
  for (auto _ : state) {
    const auto t = run_campaign(seed_plant, seed_config(0), {1, 3, 5, 7, 9}, {60.0, 52.5, 45.0, 37.5, 30.0},
                                nyquist_estimator::fourier);
    benchmark::DoNotOptimize(t.points.size());
  }
}
BENCHMARK(BM_Grid5x5)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace relayrig::tuner
