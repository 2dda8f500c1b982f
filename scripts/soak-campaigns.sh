#!/usr/bin/env bash
# Soak: N tuning campaigns one after the other on one simulated rig (plantsim +
# rig ctrl), with a CPU hog busy on the other core the whole time (a bounded
# busy loop), and prints one JSON object: how many failed, why, what the bus
# lost and how long it took. Run it in the private network namespace:
#   ./rig.sh _in-private-net scripts/soak-campaigns.sh [N] [build dir]
# Environment: PRESET (seed1-first-order), LOOP (scalar), DELAYS (1,3,5,7,9),
# VALIDATE=0 to skip the step tests, HOG=0 to run without the hog.
set -euo pipefail
N=${1:-50}
BUILD=${2:-build}
PRESET=${PRESET:-seed1-first-order}
LOOP=${LOOP:-scalar}
DELAYS=${DELAYS:-1,3,5,7,9}
rig=soak-$$
out=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$out"
}
trap cleanup EXIT
if [[ ${HOG:-1} != 0 ]]; then
  timeout 3600 sh -c 'while :; do :; done' &  # bounded: at most an hour
  pids+=($!)
fi
"$BUILD/bin/plantsim" run --preset "$PRESET" --rig-id "$rig" --mode lockstep >"$out/plant.json" 2>"$out/plant.err" &
pids+=($!)
"$BUILD/bin/rig" ctrl --rig-id "$rig" >"$out/ctrl.json" 2>"$out/ctrl.err" &
pids+=($!)
validate=()
[[ ${VALIDATE:-1} == 0 ]] && validate=(--no-validate)
failed=0 repeated=0 gaps=0 samples_lost=0
: >"$out/failures.jsonl"
start=$(date +%s.%N)
for ((i = 1; i <= N; i++)); do
  set +e
  timeout 300 "$BUILD/bin/rig" tune --rig-id "$rig" --loop "$LOOP" --delays "$DELAYS" --phase-margins 60,45 \
    "${validate[@]}" >"$out/c.json" 2>/dev/null
  rc=$?
  set -e
  # One line: status, tests repeated, record gaps, samples lost; a failure is
  # appended to failures.jsonl with its reason.
  read -r status r g s < <(python3 - "$out/c.json" "$i" "$rc" "$out/failures.jsonl" <<'PY'
import json, sys
path, index, rc, failures = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
try:
    j = json.load(open(path))
except Exception:
    j = {"status": "no output", "error": "rig tune printed no JSON"}
l = j.get("losses", {})
if rc != 0 or j.get("status") != "finished":
    with open(failures, "a") as f:
        f.write(json.dumps({"campaign": index, "exit": rc, "status": j.get("status"), "error": j.get("error")}) + "\n")
print(j.get("status", "?").replace(" ", "_"), l.get("tests_repeated", 0), l.get("record_gaps", 0), l.get("samples_lost", 0))
PY
)
  repeated=$((repeated + r)) gaps=$((gaps + g)) samples_lost=$((samples_lost + s))
  [[ $rc != 0 || $status != finished ]] && failed=$((failed + 1))
  echo "soak: campaign $i/$N $status (exit $rc), repeated $r" >&2
done
elapsed=$(python3 -c "import sys; print(round($(date +%s.%N) - $start, 1))")
python3 - "$out/failures.jsonl" <<PY
import json, sys
failures = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
print(json.dumps({"campaigns": $N, "failed": $failed, "tests_repeated": $repeated, "record_gaps": $gaps,
                  "samples_lost": $samples_lost, "elapsed_s": $elapsed, "hog": "${HOG:-1}" != "0",
                  "preset": "$PRESET", "loop": "$LOOP", "failures": failures}))
PY
