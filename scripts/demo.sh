#!/usr/bin/env bash
# End-to-end demo: set up the stack, run the demo campaign locally (no Slurm needed with --local),
# aggregate its results, and print where the HTML report is.
#   bash scripts/demo.sh [campaign.yaml]          (default campaigns/demo.yaml)
set -euo pipefail
ROOT=$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
CAMPAIGN=${1:-campaigns/demo.yaml}
T0=$(date +%s)
ts() { echo "[demo $(date +%H:%M:%S) +$(( $(date +%s) - T0 ))s] $*"; }

ts "bash scripts/setup.sh"
bash scripts/setup.sh
# shellcheck disable=SC1091
. .stack/env.sh
[ -f "$CAMPAIGN" ] || { echo "demo.sh: ERROR: $CAMPAIGN not found" >&2; exit 1; }

MARK=$(mktemp); LOG=$(mktemp); trap 'rm -f "$MARK" "$LOG"' EXIT   # reports newer than MARK are the demo's
ts "hpc-sphdem campaign submit $CAMPAIGN --local"
hpc-sphdem campaign submit "$CAMPAIGN" --local
ts "hpc-sphdem aggregate-results $CAMPAIGN"
hpc-sphdem aggregate-results "$CAMPAIGN" | tee "$LOG"

# The report: the index.html the command names, else the newest one written during this run.
INDEX=$(grep -oE '[^[:space:]"'"'"']*index\.html' "$LOG" | tail -n1 || true)
if [ -z "$INDEX" ] || [ ! -f "$INDEX" ]; then
  INDEX=$(find "$ROOT" -path "$ROOT/.stack" -prune -o -path "$ROOT/.git" -prune -o \
               -name index.html -newer "$MARK" -printf '%T@ %p\n' 2>/dev/null | sort -n | tail -n1 | cut -d' ' -f2-)
fi
[ -n "$INDEX" ] && [ -f "$INDEX" ] || { echo "demo.sh: ERROR: no index.html was written by aggregate-results" >&2; exit 1; }
INDEX=$(cd "$(dirname "$INDEX")" && pwd -P)/$(basename "$INDEX")
ts "done"
echo "Report: $INDEX"
