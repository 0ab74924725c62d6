#!/usr/bin/env bash
# Start a single-node Slurm on localhost (root, no systemd): munged + slurmctld + slurmd, node
# `localhost` with CPUs=$(nproc) in partition `debug`.  Needs the Debian packages that
# scripts/setup.sh installs in its mode A (munge slurmctld slurmd slurm-client).
#
#   bash scripts/slurm_start.sh     # idempotent: exits 0 at once if it is already up and healthy
#   bash scripts/slurm_stop.sh      # stops exactly the PIDs recorded here, never by name
#
# Pid files: $SLURM_LOCAL_RUN (default /run/slurm-local); config /etc/slurm/slurm.conf; logs and the
# job completion log (jobcomp/filetxt, kept after MinJobAge drops a job from `scontrol show job`)
# in /var/log/slurm.  No slurmdbd, hence no `sacct`: job states come from `scontrol -o show job ID`
# (for MinJobAge=600 s after the end) and /var/log/slurm/jobcomp.log.
#
# MPI under Slurm (verified with Debian's Open MPI 4.1.4 + Slurm 22.05.8, mpi4py 4.1.2):
# - MpiDefault=pmix: `srun -n 2 python prog.py` inside an sbatch job starts the Open MPI ranks
#   directly (Slurm's mpi_pmix plugin, PMIx 4.2).  `srun --mpi=none` and `--mpi=pmi2` abort in
#   MPI_Init ("OMPI was not built with SLURM's PMI support"): Debian's Open MPI speaks PMIx only.
# - `mpirun -n 2 python prog.py` inside the allocation works too (Open MPI launches its daemon
#   through srun and takes the slots from SLURM_* variables).
# - Ranks run as root: the job needs OMPI_ALLOW_RUN_AS_ROOT{,_CONFIRM}=1 in its environment
#   (sbatch exports the caller's environment by default: source .stack/env.sh before sbatch).
#
# Other pitfalls handled: SchedulerParameters=batch_sched_delay=0 (a 20-task array: 42 s -> 10 s);
# SlurmdParameters=config_overrides (no drain when the configured node differs from the hardware);
# a node left DOWN/DRAIN in the saved state by an earlier run is resumed; a munged that is already
# working (e.g. started by the system) is reused and not recorded, so slurm_stop.sh leaves it alone;
# a stale munge socket is overridden with --force.
set -euo pipefail
RUN=${SLURM_LOCAL_RUN:-/run/slurm-local}
CONF=/etc/slurm/slurm.conf
HERE=$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)
T0=$(date +%s.%N)
elapsed() { awk -v a="$T0" -v b="$(date +%s.%N)" 'BEGIN{printf "%.2f", b-a}'; }
log() { echo "[slurm_start $(date +%H:%M:%S)] $*"; }
die() { echo "slurm_start.sh: ERROR: $*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || die "a local Slurm needs root; on a cluster use the site's Slurm"
for b in munged munge unmunge slurmctld slurmd scontrol sinfo; do
  command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] || die "$b not found: run 'bash scripts/setup.sh' (as root on Debian) first"
done

is_live() {   # name pid: running (a killed daemon stays a zombie until reaped) and that program
  kill -0 "$2" 2>/dev/null && [ "$(cat "/proc/$2/comm" 2>/dev/null)" = "$1" ] &&
    [ "$(awk '{print $3}' "/proc/$2/stat" 2>/dev/null)" != Z ]
}
ours() { [ -s "$RUN/$1.pid" ] && is_live "$1" "$(cat "$RUN/$1.pid")"; }
# The munge client retries for ~10 s against a dead socket: ask only a live munged.
munge_ok() {
  [ -s /run/munge/munged.pid ] && is_live munged "$(cat /run/munge/munged.pid)" &&
    timeout 10 munge -n 2>/dev/null | timeout 10 unmunge >/dev/null 2>&1
}
node_state() { sinfo -h -N -n localhost -o %t 2>/dev/null | head -n1 || true; }
ctld_up() { scontrol ping 2>/dev/null | grep -q 'is UP'; }
healthy() { munge_ok && ctld_up && case "$(node_state)" in idle|mix|alloc|comp) true;; *) false;; esac; }

# ---------------------------------------------------------------- already running?
if ours slurmctld && ours slurmd; then
  if healthy; then
    log "already running and healthy: slurmctld $(cat "$RUN/slurmctld.pid"), slurmd $(cat "$RUN/slurmd.pid"), node localhost $(node_state)"
    exit 0
  fi
  log "running but not healthy (node state '$(node_state)'): restarting"
  bash "$HERE/slurm_stop.sh"
elif ours slurmctld || ours slurmd; then
  log "only part of it is running: restarting"
  bash "$HERE/slurm_stop.sh"
elif ctld_up; then
  if healthy; then log "a Slurm not started by this script is up and healthy: using it"; exit 0; fi
  die "a slurmctld not started by this script answers but is unhealthy; stop it first"
fi

# ---------------------------------------------------------------- slurm.conf
NCPU=$(nproc)
mem_mb=$(awk '/^MemTotal/{print int($2/1024)}' /proc/meminfo)
cg=$(cat /sys/fs/cgroup/memory.max 2>/dev/null || echo max)
[[ "$cg" =~ ^[0-9]+$ ]] && [ $((cg / 1048576)) -lt "$mem_mb" ] && mem_mb=$((cg / 1048576))
REALMEM=$(( mem_mb * 9 / 10 ))      # 90 %: slurmd drains a node whose RAM is below RealMemory
[ "$REALMEM" -ge 256 ] || REALMEM=256
mkdir -p "$RUN" /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
MARK="# written by hpc_sphdem scripts/slurm_start.sh"
cat > "$CONF.new" <<EOF
$MARK: single node on localhost
ClusterName=local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=pmix
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=/var/log/slurm/jobcomp.log
MailProg=/bin/true
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
ReturnToService=2
MinJobAge=600
MaxArraySize=10001
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$NCPU RealMemory=$REALMEM State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
if [ -f "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
  bak="$CONF.bak-$(date +%Y%m%d%H%M%S)"; cp -p "$CONF" "$bak"; log "kept the previous $CONF as $bak"
fi
mv "$CONF.new" "$CONF"
log "slurm.conf: node localhost CPUs=$NCPU RealMemory=$REALMEM, partition debug, MpiDefault=pmix"

# ---------------------------------------------------------------- munge
if munge_ok; then
  log "munged already working (not started here: slurm_stop.sh will leave it)"
else
  mkdir -p /etc/munge /run/munge /var/log/munge /var/lib/munge
  [ -s /etc/munge/munge.key ] || { mungekey --create --force 2>/dev/null || /usr/sbin/mungekey --create --force; }
  chown munge:munge /etc/munge /etc/munge/munge.key /run/munge /var/log/munge /var/lib/munge
  chmod 0700 /etc/munge; chmod 0400 /etc/munge/munge.key; chmod 0755 /run/munge
  runuser -u munge -- /usr/sbin/munged --force --pid-file=/run/munge/munged.pid
  for _ in $(seq 50); do munge_ok && break; sleep 0.1; done
  munge_ok || die "munged did not come up (see /var/log/munge/munged.log)"
  cp /run/munge/munged.pid "$RUN/munged.pid"
  log "munged started (pid $(cat "$RUN/munged.pid"))"
fi

# ---------------------------------------------------------------- slurmctld + slurmd
/usr/sbin/slurmctld
for _ in $(seq 100); do ctld_up && break; sleep 0.1; done
ctld_up || die "slurmctld did not come up (see /var/log/slurm/slurmctld.log)"
/usr/sbin/slurmd -N localhost         # node name independent of the machine's hostname
st=unknown
for i in $(seq 150); do
  st=$(node_state)
  case "$st" in idle|mix|alloc) break;; esac
  # a node left down/drained in the saved state of an earlier run: resume it (once a second)
  if [ $((i % 10)) = 0 ] && [ -n "$st" ] && ours slurmd; then
    case "$st" in down*|drain*|drng*|fail*) scontrol update nodename=localhost state=resume 2>/dev/null || true;; esac
  fi
  sleep 0.1
done
case "$st" in
  idle|mix|alloc) log "slurm up in $(elapsed)s: node localhost $st; munged=$(cat "$RUN/munged.pid" 2>/dev/null || echo external) slurmctld=$(cat "$RUN/slurmctld.pid") slurmd=$(cat "$RUN/slurmd.pid")";;
  *) sinfo -R >&2 || true; die "node localhost not ready (state '$st'); see /var/log/slurm/slurmd.log";;
esac
