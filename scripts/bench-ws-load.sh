#!/usr/bin/env bash
# The dashboard server under load (issue 11, "Load"; docs/web.md, "Load"):
# plantsim, rig ctrl and rig serve --tokens on loopback, a baseline campaign with no
# WebSocket client, then RUNS campaigns of the same request with CLIENTS viewers on
# /ws and one client that never reads; frame lag p50/p99 from the frames' own
# t_wall_us, the campaign's points against the baseline's, the reset of the client
# that never reads, and GET /api/runs per second. Prints one JSON object.
# Must run inside a private network namespace (scripts/bench.sh arranges it, which
# writes build/bench/ws_load.json); on a terminal it writes that file itself:
#   ./rig.sh _in-private-net scripts/bench-ws-load.sh build
set -euo pipefail
BUILD=${1:-build}
BIN=$BUILD/tests/bench_ws_load
[ -x "$BIN" ] || { echo "error: $BIN: expected a build with RELAYRIG_BUILD_BENCHMARKS=ON" >&2; exit 2; }
args=(--clients "${CLIENTS:-100}" --runs "${RUNS:-3}" --client-threads "${CLIENT_THREADS:-1}"
      --api-connections "${API_CONNECTIONS:-4}" --api-seconds "${API_SECONDS:-3}")
echo "   load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
if [ -t 1 ]; then
  mkdir -p "$BUILD/bench"
  "$BIN" "${args[@]}" | tee "$BUILD/bench/ws_load.json"
else
  exec "$BIN" "${args[@]}"
fi
