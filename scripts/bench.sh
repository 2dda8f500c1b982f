#!/usr/bin/env bash
# Runs every benchmark of the project and writes JSON to build/bench/ (called by
# `./rig.sh bench`, which builds first). Bus benchmarks run in a private network
# namespace with only loopback. The README's performance figures come from here.
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
BUILD=${RELAYRIG_BUILD_DIR:-$PWD/build}
OUT=$BUILD/bench
mkdir -p "$OUT"
machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), $(uname -r)"
echo "machine: $machine" | tee "$OUT/machine.txt"

run() {  # name, command...
  local name=$1; shift
  echo "== $name" >&2
  "$@" > "$OUT/$name.json"
  echo "   -> $OUT/$name.json" >&2
}

run lockstep ./rig.sh _in-private-net "$BUILD/tests/bench_lockstep" 100000
run bus_floor ./rig.sh _in-private-net "$BUILD/tests/bench_bus_floor" 20000
run plantsim "$BUILD/bin/plantsim" bench
for b in bench_tuner_relay bench_tuner_design bench_plantsim bench_link; do
  for dir in "$BUILD/tests" "$BUILD/bin"; do
    if [ -x "$dir/$b" ]; then
      run "$b" "$dir/$b" --benchmark_format=json --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
      break
    fi
  done
done
if [ -x "$BUILD/bin/plantsim" ] && "$BUILD/bin/plantsim" run --help >/dev/null 2>&1; then
  run plant_lockstep ./rig.sh _in-private-net scripts/bench-plant-lockstep.sh "$BUILD"
  run accept ./rig.sh _in-private-net scripts/bench-accept.sh "$BUILD"
  run cascade ./rig.sh _in-private-net scripts/bench-cascade.sh "$BUILD"
  run ws_load ./rig.sh _in-private-net scripts/bench-ws-load.sh "$BUILD"
  # Realtime at 80 us against rig ctrl --realtime, 3 x 250,000 periods, default flags: on the machine
  # as it is, with a CPU hog on the other core, and with one beside the real-time threads (each run's
  # verdict says whether it met its contract: docs/realtime.md).
  echo "   load before the realtime runs: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  run realtime ./rig.sh _in-private-net scripts/bench-realtime.sh "$BUILD"
  run realtime_hog env HOG=1 ./rig.sh _in-private-net scripts/bench-realtime.sh "$BUILD"
  run realtime_hog_beside env HOG=1 HOG_CPU=1 ./rig.sh _in-private-net scripts/bench-realtime.sh "$BUILD"
fi
echo "done: $OUT" >&2
