#!/usr/bin/env bash
# Stop what scripts/slurm_start.sh started, by the PIDs it recorded in $SLURM_LOCAL_RUN
# (default /run/slurm-local), never by name.  Idempotent: with nothing recorded it does nothing.
# Order: cancel our jobs and wait for them (else their slurmstepd outlive slurmd), then
# slurmd + slurmctld, then munged (only if slurm_start.sh started it); each TERM, up to 10 s, KILL.
set -u
RUN=${SLURM_LOCAL_RUN:-/run/slurm-local}
T0=$(date +%s.%N)
log() { echo "[slurm_stop $(date +%H:%M:%S)] $*"; }

alive() {   # name pid: running and really that program (guards against PID reuse and zombies)
  kill -0 "$2" 2>/dev/null && [ "$(cat "/proc/$2/comm" 2>/dev/null)" = "$1" ] &&
    [ "$(awk '{print $3}' "/proc/$2/stat" 2>/dev/null)" != Z ]
}

if [ -s "$RUN/slurmctld.pid" ] && alive slurmctld "$(cat "$RUN/slurmctld.pid")"; then
  if [ -n "$(squeue -h -o %i 2>/dev/null | head -n1)" ]; then
    scancel --quiet --user="$(id -un)" 2>/dev/null || true
    for _ in $(seq 100); do [ -z "$(squeue -h -t R,CG -o %i 2>/dev/null | head -n1)" ] && break; sleep 0.1; done
    log "cancelled the queued/running jobs"
  fi
fi

stop_group() {   # names...: TERM all, wait together, KILL the stubborn
  local d pid pids=()
  for d in "$@"; do
    [ -s "$RUN/$d.pid" ] || continue
    pid=$(cat "$RUN/$d.pid"); rm -f "$RUN/$d.pid"
    if alive "$d" "$pid"; then kill -TERM "$pid" && pids+=("$d:$pid")
    else log "$d: recorded pid $pid is not running"; fi
  done
  [ ${#pids[@]} -gt 0 ] || return 0
  local e any
  for _ in $(seq 100); do
    any=0; for e in "${pids[@]}"; do kill -0 "${e#*:}" 2>/dev/null && any=1; done
    [ $any = 0 ] && break; sleep 0.1
  done
  for e in "${pids[@]}"; do
    if kill -0 "${e#*:}" 2>/dev/null; then log "${e%%:*} (${e#*:}) ignored TERM: KILL"; kill -KILL "${e#*:}" 2>/dev/null; fi
    log "stopped ${e%%:*} (pid ${e#*:})"
  done
}
had=$(ls "$RUN"/*.pid 2>/dev/null | wc -l)
stop_group slurmd slurmctld
if [ -s "$RUN/munged.pid" ]; then
  stop_group munged
  rm -f /run/munge/munged.pid
fi
if [ "$had" = 0 ]; then log "nothing recorded in $RUN: nothing to stop"
else log "done in $(awk -v a="$T0" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f", b-a}')s"; fi
exit 0
