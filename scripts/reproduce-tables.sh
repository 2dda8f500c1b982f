#!/usr/bin/env bash
# Writes docs/reproduced-tables.md: every table of both seed papers, printed
# value beside the value RelayRig computes, with the errata (tuner reproduce).
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
TUNER=${TUNER:-build/bin/tuner}
[ -x "$TUNER" ] || { echo "error: $TUNER not found: run ./rig.sh build first" >&2; exit 1; }
out=docs/reproduced-tables.md
{
  echo "# The seed papers' tables, reproduced"
  echo
  echo "Written by \`scripts/reproduce-tables.sh\` from \`tuner reproduce <table> --text\`; do not edit by hand."
  echo "Each cell: printed value / computed value (computed − printed)."
  for t in seed1-table1 seed1-table2 seed2-table1 seed2-table2 seed2-table3 seed2-table4; do
    echo
    echo '```'
    "$TUNER" reproduce "$t" --text
    echo '```'
  done
} > "$out"
echo "wrote $out"
