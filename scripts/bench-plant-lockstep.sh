#!/usr/bin/env bash
# Two-process lockstep of plantsim and the emulated controller for 100,000 steps,
# once per preset; prints one JSON object {preset: plantsim's run summary}.
# Must run inside a private network namespace (scripts/bench.sh arranges it).
set -euo pipefail
BUILD=$1
STEPS=${STEPS:-100000}
printf '{'
sep=""
for preset in ema-pmsm-10pp seed1-first-order; do
  rig=bench-$preset-$$
  rig=${rig:0:32}
  "$BUILD/bin/rig" ctrl --rig-id "$rig" --idle-exit 2 >/dev/null 2>&1 &
  ctrl=$!
  sleep 0.3
  summary=$("$BUILD/bin/plantsim" run --preset "$preset" --rig-id "$rig" --mode lockstep --steps "$STEPS")
  kill "$ctrl" 2>/dev/null || true
  wait "$ctrl" 2>/dev/null || true
  printf '%s"%s":%s' "$sep" "$preset" "$summary"
  sep=","
done
printf '}\n'
