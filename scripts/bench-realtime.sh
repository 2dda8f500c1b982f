#!/usr/bin/env bash
# Realtime mode, PMSM preset at 80 us, against `rig ctrl --realtime`, default
# flags: RUNS runs of STEPS periods each (default 3 x 250,000), with HOG=1 a CPU
# hog pinned to CPU HOG_CPU (default 0: the core the real-time threads leave to
# everything else; 1 puts it beside them) for the whole of each run (bounded by
# `timeout`). Prints one JSON object: the machine, the load before the runs,
# every run's plantsim summary (its "realtime" verdict) and rig ctrl summary,
# and the median of the runs' figures (docs/realtime.md).
# Must run inside a private network namespace (scripts/bench.sh arranges it):
#   scripts/bench-realtime.sh BUILD
# RT_FLAGS go to both ends (e.g. RT_FLAGS="--rt-priority 0": SCHED_OTHER).
set -euo pipefail
BUILD=$1
STEPS=${STEPS:-250000}
RUNS=${RUNS:-3}
HOG=${HOG:-0}
HOG_CPU=${HOG_CPU:-0}
read -r -a rt_flags <<<"${RT_FLAGS:-}"
PRESET=${PRESET:-ema-pmsm-10pp}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# The run's length at 80 us, and a margin: the hog and the controller never outlive it.
bound_s=$(( STEPS * 80 / 1000000 + 15 ))
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
for i in $(seq 1 "$RUNS"); do
  rig=rt-bench-$$-$i
  hog=""
  if [ "$HOG" = 1 ]; then
    timeout "$bound_s" taskset -c "$HOG_CPU" sh -c 'while :; do :; done' &
    hog=$!
  fi
  timeout "$bound_s" "$BUILD/bin/rig" ctrl --rig-id "$rig" --realtime --idle-exit 1 ${rt_flags[@]+"${rt_flags[@]}"} >"$tmp/ctrl-$i.json" 2>"$tmp/ctrl-$i.err" &
  ctrl=$!
  sleep 0.5
  "$BUILD/bin/plantsim" run --preset "$PRESET" --rig-id "$rig" --mode realtime --steps "$STEPS" ${rt_flags[@]+"${rt_flags[@]}"} \
    >"$tmp/plant-$i.json" 2>"$tmp/plant-$i.err"
  wait "$ctrl" || true
  if [ -n "$hog" ]; then kill "$hog" 2>/dev/null || true; wait "$hog" 2>/dev/null || true; fi
  [ -s "$tmp/ctrl-$i.json" ] || echo '{}' >"$tmp/ctrl-$i.json"
done
/usr/bin/python3 - "$tmp" "$RUNS" "$STEPS" "$HOG" "$HOG_CPU" "$PRESET" "$load_before" <<'EOF'
import json, statistics, sys, os, platform
tmp, runs, steps, hog, hog_cpu, preset, load = sys.argv[1:]
runs = int(runs)
plant = [json.load(open(os.path.join(tmp, f"plant-{i}.json"))) for i in range(1, runs + 1)]
ctrl = [json.load(open(os.path.join(tmp, f"ctrl-{i}.json"))) for i in range(1, runs + 1)]
v = [p["realtime"] for p in plant]
med = lambda xs: statistics.median(xs)
print(json.dumps({
    "command": f"plantsim run --preset {preset} --mode realtime --steps {steps} against rig ctrl --realtime",
    "cores": os.cpu_count(), "kernel": platform.release(),
    "load_before": load, "hog": hog == "1", "hog_cpu": int(hog_cpu) if hog == "1" else None,
    "runs": runs, "steps": int(steps),
    "met": [x["met"] for x in v],
    "violations": [x["violations"] for x in v],
    "median": {
        "lateness_p50_us": med([x["lateness_us"]["p50"] for x in v]),
        "lateness_p99_us": med([x["lateness_us"]["p99"] for x in v]),
        "lateness_max_us": med([x["lateness_us"]["max"] for x in v]),
        "execution_p99_us": med([x["execution_us"]["p99"] for x in v]),
        "missed_deadlines_pct": med([x["missed_deadlines_pct"] for x in v]),
        "late_commands_pct": med([x["late_commands_pct"] for x in v]),
        "max_consecutive_overruns": med([x["max_consecutive_overruns"] for x in v]),
    },
    "plant": plant, "ctrl": ctrl,
}, indent=1))
EOF
