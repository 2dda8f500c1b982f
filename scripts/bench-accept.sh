#!/usr/bin/env bash
# Acceptance cases per second over LCM: rig accept --spawn-local on a suite of
# CASES copies of a 5 A, 20 ms d-axis step (scenario reset, step, record, judged,
# de-energised: what every case costs), on one local rig and on two, and on one
# in-process rig (rig accept --in-process: no bus); prints one JSON object. Must run inside a private network namespace (scripts/bench.sh
# arranges it). The figure excludes starting the rig's processes (the report's
# duration_s); wall_s includes it.
set -euo pipefail
BUILD=$1
CASES=${CASES:-40}
suite=$(mktemp --suffix=.json)
trap 'rm -f "$suite"' EXIT
python3 - "$CASES" > "$suite" <<'PY'
import json, sys
n = int(sys.argv[1])
case = lambda i: {"name": f"d-step-{i}", "loop": "current_d", "gains": {"kp": 4.0, "ki": 1000.0},
                  "step": {"amplitude": 5.0, "duration_s": 0.02},
                  "expect": {"overshoot_pct_max": 10, "settling_time_s_max": 0.004, "steady_error_max": 0.05}}
print(json.dumps({"suite": "bench-accept", "preset": "ema-pmsm-10pp", "cases": [case(i) for i in range(n)]}))
PY
printf '{"cases":%s' "$CASES"
for run in 1 2 in_process; do
  start=$(date +%s.%N)
  if [ "$run" = in_process ]; then
    report=$("$BUILD/bin/rig" accept "$suite" --in-process --json 2>/dev/null || true)
  else
    report=$("$BUILD/bin/rig" accept "$suite" --spawn-local --local-rigs "$run" --json 2>/dev/null || true)
  fi
  end=$(date +%s.%N)
  python3 - "$run" "$start" "$end" "$report" <<'PY'
import json, sys
run, start, end, report = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), json.loads(sys.argv[4])
c = report["counts"]
key = "in_process" if run == "in_process" else f"rigs_{run}"
print(f',"{key}":' + json.dumps({
    "passed": c["passed"], "failed": c["failed"], "errors": c["errors"],
    "duration_s": round(report["duration_s"], 3),
    "cases_per_s": round(c["tests"] / report["duration_s"], 2),
    "median_case_s": round(sorted(x["duration_s"] for x in report["cases"])[len(report["cases"]) // 2], 3),
    "wall_s": round(end - start, 3)}), end="")
PY
done
printf '}\n'
