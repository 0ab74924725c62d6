"""``hpc-sphdem run --ranks N``: start the N ranks under mpirun and stand between them and the
signals that stop a run.

OpenMPI 4.1's mpirun, on SIGTERM or SIGINT, sends the ranks SIGCONT, then SIGTERM only after
``odls_base_sigkill_timeout`` (1 s) and SIGKILL a second later, and exits 1 whatever the ranks
did: a run stopped that way may not finish its checkpoint and is never reported as resumable
(exit 75). SIGUSR1 instead mpirun forwards to the ranks and then waits for them, so it exits
with their code. This launcher turns SIGTERM, SIGINT, SIGHUP and SIGUSR1 into one SIGUSR1 for
mpirun, waits until every process of the job is gone, and exits with the run's code: 75 when
the ranks checkpointed and recorded "timeout".
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGUSR1)
RUN_STOP_SIGNALS = (signal.SIGTERM, signal.SIGUSR1)  # what a rank turns into a checkpoint
early_stop: list[int] = []  # stop signals that reached a rank before its time loop began


def catch_stop_signals_early() -> None:
    """A rank that starts up (MPI, numba, scene build: seconds) must not die of a stop signal
    that arrives meanwhile: keep it for the time loop, which checkpoints and exits 75."""
    for sig in RUN_STOP_SIGNALS:
        try:
            signal.signal(sig, lambda signum, frame: early_stop.append(signum))
        except ValueError:  # not the main thread
            pass


def run_argv(args, out: str) -> list[str]:
    """The ranks' own command line: the same run, minus what the launcher already did."""
    cmd = [sys.executable, "-m", "hpc_sphdem", "run", args.scene, "--out", out]
    for s in args.set:
        cmd += ["--set", s]
    if args.threads is not None:
        cmd += ["--threads", str(args.threads)]
    if args.resume:
        cmd.append("--resume")
    return cmd


def supervise(cmd: list[str], out: str) -> int:
    from hpc_sphdem.campaign.environment import clean_env
    from hpc_sphdem.campaign.states import end_session

    started = time.time()
    proc = subprocess.Popen(cmd, env=clean_env(), start_new_session=True)
    asked = []

    def forward(signum, frame):
        asked.append(signum)
        try:
            os.kill(proc.pid, signal.SIGUSR1)
        except ProcessLookupError:
            pass

    old = {sig: signal.signal(sig, forward) for sig in STOP_SIGNALS}
    try:
        rc = proc.wait()
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        end_session(proc.pid)  # no rank outlives the launcher's verdict
    if rc in (0, 2, 3, 75):
        return rc
    if asked and _timed_out_since(out, started):
        return 75
    return 128 - rc if rc < 0 else rc


def _timed_out_since(out: str, t0: float) -> bool:
    try:
        with open(os.path.join(out, "status.json")) as fh:
            st = json.load(fh)
    except (OSError, ValueError):
        return False
    return isinstance(st, dict) and st.get("state") == "timeout" and float(st.get("updated") or 0) >= t0
