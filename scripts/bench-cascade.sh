#!/usr/bin/env bash
# The cascade over LCM as a user runs it: rig tune --spawn-local on the shipped
# requests (rig/campaigns/pmsm-cascade.json: 5 x 5 per loop; pmfsm-load.json:
# seed 1 Fig. 17, load out and in); prints one JSON object with each request's
# wall time (the command's, starting and stopping the local rig included, and
# the cascade's own wall_time_s) and what it found: designs validated, the
# largest |achieved - requested| margin and the mean measured - predicted
# overshoot per stage; then the same requests with --in-process (no bus: the
# plant and the firmware in rig tune's own process), the median of 5 runs.
# Must run inside a private network namespace (scripts/bench.sh arranges it).
set -euo pipefail
BUILD=$1
cd "$(dirname "$(readlink -f "$0")")/.."
out=$(mktemp)
trap 'rm -f "$out"' EXIT
printf '{'
sep=""
summarise() {
  python3 - "$@" <<'PY'
import json, statistics, sys
start, end, paths = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3:]
runs = [json.load(open(p)) for p in paths]
d = runs[0]
stages = []
for s in d["stages"]:
    margins = [abs(x["achieved_phase_margin_deg"] - x["phase_margin_deg"])
               for p in s["points"] for x in p.get("designs", []) if "achieved_phase_margin_deg" in x]
    over = [x["validation"]["overshoot_pct"] - x["predicted"]["overshoot_pct"]
            for p in s["points"] for x in p.get("designs", [])
            if "validation" in x and x["validation"].get("overshoot_pct") is not None
            and x.get("predicted", {}).get("overshoot_pct") is not None]
    stages.append({"loop": s["loop"], "load_connected": s.get("load_connected"), "status": s["status"],
                   "designs_validated": len(over),
                   "max_margin_error_deg": max(margins) if margins else None,
                   "mean_overshoot_error_points": statistics.mean(over) if over else None})
walls = [r["wall_time_s"] for r in runs]
print(json.dumps({"status": d["status"], "error": d["error"], "wall_time_s": statistics.median(walls),
                  "runs_wall_time_s": walls, "command_wall_s": (end - start) / len(runs), "stages": stages}))
PY
}
for request in pmsm-cascade pmfsm-load; do
  start=$(date +%s.%N)
  "$BUILD/bin/rig" tune --request "rig/campaigns/$request.json" --spawn-local > "$out" 2>/dev/null || true
  end=$(date +%s.%N)
  printf '%s"%s":' "$sep" "$request"
  summarise "$start" "$end" "$out"
  sep=","
done
for request in pmsm-cascade pmfsm-load; do
  files=()
  start=$(date +%s.%N)
  for n in 1 2 3 4 5; do
    "$BUILD/bin/rig" tune --request "rig/campaigns/$request.json" --in-process > "$out.$n" 2>/dev/null || true
    files+=("$out.$n")
  done
  end=$(date +%s.%N)
  printf '%s"%s-in-process":' "$sep" "$request"
  summarise "$start" "$end" "${files[@]}"
  rm -f "${files[@]}"
done
printf '}\n'
