#!/bin/bash
# hpc-sphdem campaign "demo", submission sub-0001: 6 job(s) as one Slurm array.
# Rendered by `hpc-sphdem campaign submit` from slurm/cpu.sbatch.tmpl with profile "local".
# Array task i runs the job named on line i+1 of the manifest. SIGUSR1 reaches this shell
# 60 s before the time limit (Slurm may send it up to 60 s earlier); it is forwarded to
# the run, which writes a checkpoint and exits 75 ("timeout, resumable"); `campaign resubmit`
# continues it from that checkpoint.
#SBATCH --job-name=sphdem-demo
#SBATCH --array=0-5%2
#SBATCH --output=/scratch/jobs/demo/logs/%A_%a.out
#SBATCH --time=00:10:00
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --signal=B:USR1@60
#SBATCH --partition=debug

set -u
# a time-limit warning can come before the run starts (Slurm may send it up to a minute early,
# and a loaded node may still be starting Python): until then it is only remembered
SIGNALLED=
trap 'SIGNALLED=USR1' USR1
trap 'SIGNALLED=TERM' TERM
cd /opt/hpc_sphdem
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1
export PYTHONPATH=/opt/hpc_sphdem
export OMPI_ALLOW_RUN_AS_ROOT=1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_mpi_yield_when_idle=1
PY=/opt/venv/bin/python
MANIFEST=/scratch/jobs/demo/submissions/sub-0001/manifest.txt
JOB_ID=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" "$MANIFEST")
JOBDIR=/scratch/jobs/demo/$JOB_ID
if [ -z "$JOB_ID" ] || [ ! -f "$JOBDIR/scene.yaml" ]; then
  echo "array task $SLURM_ARRAY_TASK_ID: no job on line $((SLURM_ARRAY_TASK_ID + 1)) of $MANIFEST" >&2
  exit 2
fi
echo "$(date '+%F %T') task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}: job $JOB_ID on $(hostname)"

# record host and Slurm ids in the job folder (state running); 99 = already done, nothing to run
"$PY" -m hpc_sphdem.campaign.task begin "$JOBDIR" --submission sub-0001
rc=$?
if [ $rc -eq 99 ]; then echo "job $JOB_ID is already done"; exit 0; fi
[ $rc -eq 0 ] || exit $rc

if [ -n "$SIGNALLED" ]; then
  # nothing ran, nothing is lost: the job stays resumable (75: timeout)
  echo "$(date '+%F %T') got SIG$SIGNALLED before the run started: not starting it"
  rc=75
else
  srun --ntasks=1 --cpus-per-task=1 --kill-on-bad-exit=1 /opt/venv/bin/python -m hpc_sphdem run "$JOBDIR/scene.yaml" --out "$JOBDIR" --resume &
  child=$!
  # the run always gets USR1: mpirun forwards it to the ranks and waits for them (exit 75), while
  # on TERM it kills the ranks a second later and exits 1 (OpenMPI 4.1; see hpc_sphdem/launch.py)
  forward() {
    SIGNALLED=$1
    echo "$(date '+%F %T') got SIG$1: forwarding to the run (pid $child) as SIGUSR1"
    kill -s USR1 "$child" 2>/dev/null
  }
  trap 'forward USR1' USR1
  trap 'forward TERM' TERM
  [ -z "$SIGNALLED" ] || forward "$SIGNALLED"   # it came while the run was being started
  while :; do
    wait "$child"; rc=$?
    kill -0 "$child" 2>/dev/null || break   # a trapped signal interrupted wait: keep waiting
  done
fi
"$PY" -m hpc_sphdem.campaign.task end "$JOBDIR" "$rc" ${SIGNALLED:+--signalled "$SIGNALLED"}
echo "$(date '+%F %T') job $JOB_ID: run exited $rc"
exit $rc
