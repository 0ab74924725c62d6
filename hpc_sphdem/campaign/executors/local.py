"""Local executor (``campaign submit --local``): run a campaign's jobs on this machine with
mpirun, ``-j`` at a time, with a progress bar. Each job is ``mpirun -n RANKS --bind-to none <run>
scene.yaml --out DIR --resume`` (``--launcher none`` runs single-rank jobs without mpirun).

Ctrl-C / SIGTERM: every running job gets SIGUSR1 (mpirun forwards it), writes a checkpoint and
exits 75, so it is recorded as "timeout, resumable" and ``campaign resubmit --local`` continues it.
"""
from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import jobs as J
from .. import states as S
from ..environment import clean_env, mpirun_prefix, project_root
from ..progress import Progress
from ..spec import Campaign
from .base import Executor, say


@dataclass
class Running:
    rec: dict
    jdir: Path
    proc: subprocess.Popen
    log: Path
    started: float
    retried: bool = False


LAUNCH_GRACE_S = 10.0


def _launch_failed(r: Running, rc: int) -> bool:
    """mpirun gave up before the run started (no status.json of this attempt): transient
    launcher failures (ports, session directories) are retried once."""
    if rc in (0, S.RC_CONFIG, S.RC_FAILED, S.RC_TIMEOUT) or time.time() - r.started > LAUNCH_GRACE_S:
        return False
    try:
        return (r.jdir / J.STATUS).stat().st_mtime < r.started - 0.5
    except FileNotFoundError:
        return True


@dataclass
class LocalResult:
    done: list = field(default_factory=list)
    failed: list = field(default_factory=list)      # (id, state, reason)
    skipped: list = field(default_factory=list)     # already done
    interrupted: bool = False


def default_slots(records: list[dict]) -> int:
    cores = os.cpu_count() or 1
    need = max([int(r["resources"]["ranks"]) * int(r["resources"]["threads"]) for r in records] or [1])
    return max(1, cores // max(1, need))


def run_command(python: str | None = None) -> list[str]:
    env = os.environ.get("HPC_SPHDEM_RUN_COMMAND")
    if env:
        return shlex.split(env)
    return [python or sys.executable, "-m", "hpc_sphdem", "run"]


def job_command(rec: dict, jdir: Path, launcher: str, run: list[str]) -> list[str]:
    ranks = int(rec["resources"]["ranks"])
    tail = [*run, str(jdir / J.SCENE), "--out", str(jdir), "--resume"]
    if launcher == "none" and ranks == 1:
        return tail
    return mpirun_prefix(ranks) + tail


def job_env(rec: dict) -> dict:
    env = clean_env()
    threads = str(rec["resources"]["threads"])
    env["OMP_NUM_THREADS"] = threads
    env["NUMBA_NUM_THREADS"] = threads
    # ranks waiting in MPI yield their core: local jobs share the machine with each other
    env.setdefault("OMPI_MCA_mpi_yield_when_idle", "1")
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    root = str(project_root())
    pp = env.get("PYTHONPATH")
    if root not in (pp or "").split(os.pathsep):
        env["PYTHONPATH"] = root + (os.pathsep + pp if pp else "")
    return env


def job_cores(rec: dict) -> int:
    return int(rec["resources"]["ranks"]) * int(rec["resources"]["threads"])


def run_local(cdir: Path, records: list[dict], *, slots: int | None = None,
              cores: int | None = None, launcher: str = "mpirun", run: list[str] | None = None,
              progress: Progress | None = None, poll_s: float = 0.25) -> LocalResult:
    """Run ``records`` (index entries) to completion, at most ``slots`` jobs at a time and, when
    more than one runs, within ``cores`` cores (default: this machine's); returns what happened."""
    run = run or run_command()
    slots = slots or default_slots(records)
    cores = cores or os.cpu_count() or 1
    queue = list(records)
    active: dict[str, Running] = {}
    res = LocalResult()
    stop = {"sig": None}
    prog = progress or Progress(len(records), label="local: ")

    def on_signal(signum, frame):
        if stop["sig"] is None:
            prog.message(f"got {signal.Signals(signum).name}: asking {len(active)} running job(s) "
                         f"to checkpoint and stop (they stay resumable)")
            for r in active.values():
                _signal_job(r.proc, signal.SIGUSR1)
        stop["sig"] = signum

    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            old[sig] = signal.signal(sig, on_signal)
        except ValueError:      # not the main thread
            pass
    try:
        while queue or active:
            while queue and len(active) < slots and stop["sig"] is None:
                busy = sum(job_cores(r.rec) for r in active.values())
                if active and busy + job_cores(queue[0]) > cores:
                    break       # wait for cores; a job larger than the machine runs alone
                rec = queue.pop(0)
                jdir = cdir / rec["id"]
                if (J.read_status(jdir) or {}).get("state") == S.DONE:
                    J.update_state(jdir, lambda cur: {**cur, "state": S.DONE, "reason": None})
                    res.skipped.append(rec["id"])
                    continue
                active[rec["id"]] = _start(rec, jdir, launcher, run)
            for jid, r in list(active.items()):
                rc = r.proc.poll()
                if rc is None:
                    continue
                del active[jid]
                killed = S.end_session(r.proc.pid)  # orphaned ranks must not outlive the record
                if killed:
                    prog.message(f"job {jid}: killed {len(killed)} process(es) left behind by its "
                                 f"launcher ({S.describe_rc(rc)})")
                if not r.retried and stop["sig"] is None and _launch_failed(r, rc):
                    S.end_attempt(r.jdir, rc)
                    prog.message(f"job {jid}: launch failed ({S.describe_rc(rc)}, see {r.log}); retrying once")
                    active[jid] = _start(r.rec, r.jdir, launcher, run)
                    active[jid].retried = True
                    continue
                st = S.end_attempt(r.jdir, rc)
                if st["state"] == S.DONE:
                    res.done.append(jid)
                else:
                    res.failed.append((jid, st["state"], st.get("reason")))
                    prog.message(f"job {jid} ({r.rec.get('label')}): {st['state']}"
                                 + (f" - {st['reason']}" if st.get("reason") else "")
                                 + f"; log {r.log}")
            if stop["sig"] is not None:
                queue.clear()
            frac = len(res.done) + len(res.skipped)
            for r in active.values():
                rs = J.read_status(r.jdir) or {}
                t, t_end = rs.get("t"), r.rec.get("t_end")
                if isinstance(t, (int, float)) and t_end:
                    frac += max(0.0, min(1.0, t / t_end))
            prog.update(len(res.done) + len(res.skipped), len(active), len(res.failed),
                        frac / max(1, len(records)))
            if active:
                time.sleep(poll_s)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        for r in active.values():       # only on an exception: do not leave runs behind
            _signal_job(r.proc, signal.SIGUSR1)
    prog.update(len(res.done) + len(res.skipped), 0, len(res.failed), force=True)
    prog.close()
    res.interrupted = stop["sig"] is not None
    return res


def _start(rec: dict, jdir: Path, launcher: str, run: list[str]) -> Running:
    attempt = int(J.read_state(jdir).get("attempts") or 0) + 1
    log = jdir / f"local-{attempt}.log"
    cmd = job_command(rec, jdir, launcher, run)
    with open(log, "w") as f:
        f.write("$ " + shlex.join(cmd) + "\n")
        f.flush()
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=job_env(rec), cwd=str(project_root()), start_new_session=True)
    S.begin_attempt(jdir, "local", pid=proc.pid, session=True, tag=str(jdir), log=str(log))
    return Running(rec=rec, jdir=jdir, proc=proc, log=log, started=time.time())


def _signal_job(proc: subprocess.Popen, sig: int) -> None:
    try:
        proc.send_signal(sig)
    except ProcessLookupError:
        pass


class LocalExecutor(Executor):
    """``--local``: the chosen jobs run here and now; the command returns when they are done."""

    name = "local"

    def dry_run(self, camp: Campaign, cdir: Path, chosen: list[dict], args) -> None:
        run = run_command()
        for rec in chosen:
            print(" ".join(job_command(rec, cdir / rec["id"], args.launcher, run)))
        print(f"# dry run: would run {len(chosen)} job(s) locally; nothing written")

    def submit(self, camp: Campaign, cdir: Path, chosen: list[dict], args) -> int:
        slots = args.jobs or camp.local.get("jobs")
        say(args, f"running {len(chosen)} job(s) locally, {slots or 'auto'} at a time")
        prog = Progress(len(chosen), label="local: ",
                        stream=open(os.devnull, "w") if args.quiet else None)
        res = run_local(cdir, chosen, slots=slots, cores=args.cores, launcher=args.launcher,
                        progress=prog)
        say(args, f"local: {len(res.done)} done, {len(res.failed)} failed or timed out"
                  + (f", {len(res.skipped)} already done" if res.skipped else ""))
        if res.interrupted:
            return 130
        return 0 if not res.failed else 1

    def live(self, ids: list[str]) -> tuple[None, None]:
        """Nothing to ask: a local job's liveness is its process (:func:`..states.effective`), and
        a job another command gave to Slurm keeps its last recorded state meanwhile."""
        return None, None
