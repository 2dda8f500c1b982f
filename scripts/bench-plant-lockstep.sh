#!/usr/bin/env bash
# Two-process lockstep of plantsim and the emulated controller for 100,000 steps,
# once per preset on liblcm and once on sockets of their own (--lockstep-transport
# udp, what rig tune --spawn-local uses); prints one JSON object
# {preset[-udp]: plantsim's run summary}.
# Must run inside a private network namespace (scripts/bench.sh arranges it).
set -euo pipefail
BUILD=$1
STEPS=${STEPS:-100000}
printf '{'
sep=""
for transport in lcm udp; do
  for preset in ema-pmsm-10pp seed1-first-order; do
    rig=bench-$preset-$transport-$$
    rig=${rig:0:32}
    "$BUILD/bin/rig" ctrl --rig-id "$rig" --idle-exit 2 --lockstep-transport "$transport" >/dev/null 2>&1 &
    ctrl=$!
    sleep 0.3
    summary=$("$BUILD/bin/plantsim" run --preset "$preset" --rig-id "$rig" --mode lockstep --steps "$STEPS" \
      --lockstep-transport "$transport")
    kill "$ctrl" 2>/dev/null || true
    wait "$ctrl" 2>/dev/null || true
    key=$preset
    [ "$transport" = udp ] && key=$preset-udp
    printf '%s"%s":%s' "$sep" "$key" "$summary"
    sep=","
  done
done
printf '}\n'
