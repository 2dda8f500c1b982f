// Google Benchmark view of one control period (plantsim bench prints the same
// configurations as JSON for the README).
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "plantsim/first_order.hpp"
#include "plantsim/plant.hpp"
#include "plantsim/presets.hpp"
#include "plantsim/sensors.hpp"

using namespace relayrig::plantsim;

namespace {

void run_drive(benchmark::State& state, plant_config c) {
  drive_plant plant(c);
  drive_sensors sensors(c.sensors, 1);
  drive_command cmds[64];
  for (int i = 0; i < 64; ++i) {
    cmds[i].command = inverter_command::pole_voltages;
    for (int k = 0; k < 3; ++k)
      cmds[i].pole_v[k] = 40.0 * std::cos(2 * std::numbers::pi * (i / 64.0 - k / 3.0));
  }
  int k = 0;
  for (auto _ : state) {
    if (plant.tripped()) plant.reset();
    plant.step(cmds[k++ & 63]);
    benchmark::DoNotOptimize(sensors.sample(plant));
  }
}

void BM_PmsmInverterSensors(benchmark::State& state) { run_drive(state, load_preset("ema-pmsm-10pp")); }

void BM_PmsmDcLoadInverterSensors(benchmark::State& state) {
  plant_config c = load_preset("ema-pmsm-10pp");
  c.load = load_preset("dc-load").load;
  c.load.connected_at_start = true;
  run_drive(state, c);
}

void BM_FirstOrder(benchmark::State& state) {
  first_order_plant fo(load_preset("seed1-first-order"));
  int k = 0;
  for (auto _ : state) {
    fo.step((k++ & 64) ? 1.0 : -1.0);
    benchmark::DoNotOptimize(fo.output());
  }
}

}  // namespace

BENCHMARK(BM_PmsmInverterSensors);
BENCHMARK(BM_PmsmDcLoadInverterSensors);
BENCHMARK(BM_FirstOrder);
BENCHMARK_MAIN();
