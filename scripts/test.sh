#!/usr/bin/env bash
# Run the test suite: `bash scripts/test.sh [--full] [pytest args...]`.
#   bash scripts/test.sh --full                        # every test (what CI runs)
#   bash scripts/test.sh                               # the fast tier: not slow, slurm or cuda
#   bash scripts/test.sh tests/test_environment.py -x  # given test paths replace the default tests/
#   bash scripts/test.sh -m "not slurm"                # extra options go through to pytest
# The fast tier leaves out the validation runs, the end-to-end campaigns, the Slurm tests and the
# CUDA simulator (markers in pyproject.toml); a -m of your own or explicit test paths replace it.
# Sources .stack/env.sh (written by scripts/setup.sh) when present.  Exit code 5 from pytest
# (no test collected) is reported as a failure, never as success.
set -euo pipefail
ROOT=$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
if [ -f .stack/env.sh ]; then
  # shellcheck disable=SC1091
  . .stack/env.sh
else
  echo "[test] note: .stack/env.sh not found (run 'bash scripts/setup.sh'); using $(command -v python || echo 'no python')" >&2
fi
# Parallel workers (pytest-xdist): one per core by default (PYTEST_WORKERS=1: one process); each
# worker then gets cores/workers numba threads, so the cores are shared out, not oversubscribed.
CORES=$(nproc 2>/dev/null || echo 1)
WORKERS=${PYTEST_WORKERS:-$CORES}
for a in "$@"; do case "$a" in -n|-n[0-9]*|--numprocesses*|-pno:xdist|no:xdist) WORKERS=1 ;; esac; done
xdist=()
if [ "$WORKERS" -gt 1 ] && python -c 'import xdist' 2>/dev/null; then
  xdist=(-n "$WORKERS" --dist loadgroup)
  export NUMBA_NUM_THREADS=${NUMBA_NUM_THREADS:-$(( CORES / WORKERS > 0 ? CORES / WORKERS : 1 ))}
fi
export NUMBA_NUM_THREADS=${NUMBA_NUM_THREADS:-2}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
export PYTEST_TIMEOUT=${PYTEST_TIMEOUT:-1200}   # pytest-timeout's per-test default: no hung CI run

# Test paths given on the command line replace the default `tests` (else pytest would run both).
default=(tests)
tier=(-m "not slow and not slurm and not cuda")
rest=()
for a in "$@"; do
  case "$a" in
    --full) tier=(); continue ;;
    -m|-m*) tier=() ;;
    -*) ;;
    tests|tests/*|*.py|*.py::*) [ -e "${a%%::*}" ] && { default=(); tier=(); } ;;
  esac
  rest+=("$a")
done

args=(-q "${xdist[@]}" "${tier[@]}" "${default[@]}" "${rest[@]}")
echo "[test $(date +%H:%M:%S)] python -m pytest ${args[*]}   (NUMBA_NUM_THREADS=$NUMBA_NUM_THREADS)"
rc=0
python -m pytest "${args[@]}" || rc=$?
case $rc in
  0) ;;
  5) echo "[test] FAILED: pytest collected no tests (exit code 5): check the paths and -k/-m selections" >&2 ;;
  *) echo "[test] FAILED: pytest exit code $rc" >&2 ;;
esac
echo "[test $(date +%H:%M:%S)] exit $rc"
exit $rc
