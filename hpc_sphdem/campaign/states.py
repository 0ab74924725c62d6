"""Job states: the campaign's view (state.json) reconciled with what the run wrote (status.json),
with the scheduler's word on submitted jobs (an executor's ``live``: Slurm's squeue/scontrol) and
with the liveness of locally launched processes.

    pending --submit--> submitted --task begins--> running --exit 0--> done
                                                           --exit 75 / SIGUSR1, SIGTERM--> timeout
                                                           --exit 2, 3, other--> failed(reason)
    running, but the process or Slurm job is gone without an outcome --> failed("killed ...")

failed and timeout are resumable (``campaign resubmit`` continues from checkpoint.h5) unless the
run reported a configuration error; done is final.

This module sits below the executors (they record attempts through it), so it imports none of
them: the scheduler's answer comes in through :func:`collect`'s ``live``.
"""
from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

from . import jobs as J

PENDING, SUBMITTED, RUNNING, DONE, FAILED, TIMEOUT = \
    "pending", "submitted", "running", "done", "failed", "timeout"
STATES = (PENDING, SUBMITTED, RUNNING, DONE, FAILED, TIMEOUT)
ACTIVE = (SUBMITTED, RUNNING)
RC_DONE, RC_CONFIG, RC_FAILED, RC_TIMEOUT = 0, 2, 3, 75


def outcome(rc: int, status: dict | None) -> tuple[str, str | None, bool]:
    """(state, reason, resumable) of a finished attempt from the run's exit code and status.json."""
    rs = (status or {}).get("state")
    rreason = (status or {}).get("reason")
    if rc == RC_DONE:
        return DONE, None, False
    if rc == RC_TIMEOUT:
        return TIMEOUT, rreason or "stopped before the time limit; checkpoint written", True
    if rc == RC_CONFIG:
        return FAILED, f"config error: {rreason}" if rreason else "config error (exit 2)", False
    if rs == TIMEOUT:
        return TIMEOUT, rreason or f"stopped by a signal (exit {rc}); checkpoint written", True
    if rc == RC_FAILED:
        return FAILED, rreason or "run failed (exit 3)", True
    if rs == FAILED and rreason:
        return FAILED, rreason, True
    if _signal_of(rc) in (signal.SIGUSR1, signal.SIGTERM):
        # the stop signal came before the run could handle it (e.g. during start-up): nothing
        # was lost that the last checkpoint does not have
        return TIMEOUT, f"stopped by {describe_rc(rc)} before writing a checkpoint", True
    return FAILED, f"killed: {describe_rc(rc)}", True


def _signal_of(rc: int) -> int | None:
    if rc < 0:
        return -rc
    if rc > 128:
        return rc - 128
    return None


def describe_rc(rc: int) -> str:
    sig = -rc if rc < 0 else rc - 128 if rc > 128 else None
    if sig:
        try:
            return f"{signal.Signals(sig).name} (exit {rc})"
        except ValueError:
            pass
    return f"exit {rc}"


class SchedulerInfo(Protocol):
    """A scheduler's word on one job (:class:`.executors.slurm.SlurmInfo`)."""
    state: str                  # the scheduler's own name, shown in reasons (Slurm: TIMEOUT, ...)
    reason: str | None
    exit_code: str | None

    @property
    def pending(self) -> bool: ...

    @property
    def running(self) -> bool: ...


# an executor's ``live``: active Slurm ids -> ({id: info} or None when not asked, note or None)
Live = Callable[[list[str]], tuple[dict[str, SchedulerInfo] | None, str | None]]


@dataclass
class View:
    """One row of ``campaign status``."""
    id: str
    label: str
    state: str
    reason: str | None
    attempts: int
    where: str | None          # Slurm id or host:pid
    step: int | None
    t: float | None
    t_end: float | None
    wall_s: float | None
    resumable: bool

    @property
    def progress(self) -> float | None:
        if self.state == DONE:
            return 1.0
        if self.t is None or not self.t_end:
            return None
        return max(0.0, min(1.0, self.t / self.t_end))


def session_pids(sid: int) -> list[int]:
    """Live processes of session ``sid``: a local job is started in a session of its own, so this
    is mpirun and its ranks (which OpenMPI puts in process groups of their own)."""
    out = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return out
    for d in entries:
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(int(d))
        except (OSError, IndexError, ValueError):
            continue
    return out


def end_session(sid: int, grace_s: float = 30.0) -> list[int]:
    """Make sure nothing of session ``sid`` runs any more: a launcher that died (mpirun after a
    SIGKILL) leaves its ranks behind, still computing and writing the job's files. They are
    killed (the last complete checkpoint stays: resuming from it is exact) and waited for, so a
    job is recorded failed, and the next one starts, only once all its processes are gone.
    Returns the pids that had to be killed."""
    left = session_pids(sid)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    t0 = time.monotonic()
    while session_pids(sid) and time.monotonic() - t0 < grace_s:
        time.sleep(0.05)
    return left


def pid_alive(pid: int | None, tag: str | None = None) -> bool:
    """Is ``pid`` a live process on this host (and, if ``tag`` is given, does its command line
    mention it, which guards against a reused pid)?"""
    if not pid:
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except (OverflowError, ValueError):
        return False
    try:
        with open(f"/proc/{int(pid)}/stat") as f:
            if f.read().rsplit(")", 1)[-1].split()[0] == "Z":   # zombie: exited, not yet reaped
                return False
        if tag:
            with open(f"/proc/{int(pid)}/cmdline", "rb") as f:
                return tag.encode() in f.read()
    except OSError:
        pass
    return True


def effective(jdir: Path, st: dict, rs: dict | None, slurm: dict | None) -> tuple[str, str | None, bool]:
    """(state, reason, resumable) from state.json ``st``, status.json ``rs`` and Slurm's answer
    ``slurm`` ({id: SchedulerInfo}; None when Slurm could not be asked)."""
    cs = st.get("state", PENDING)
    rstate = (rs or {}).get("state")
    if rstate == DONE or cs == DONE:
        return DONE, None, False
    if cs in (PENDING, FAILED, TIMEOUT):
        return cs, st.get("reason"), bool(st.get("resumable", True))
    if cs not in ACTIVE:
        return FAILED, f"unknown state {cs!r} in state.json", True
    launch = st.get("launch") or {}
    executor = launch.get("executor") if cs == RUNNING and launch else (
        "slurm" if st.get("submission") else "local")
    if executor == "slurm":
        sid = st.get("slurm_job_id") or launch.get("slurm_job_id")
        if not sid:
            return cs, "awaiting the Slurm job id", True
        if slurm is None:
            return cs, "Slurm not reachable; state as last recorded", True
        info: SchedulerInfo | None = slurm.get(sid)
        if info is not None and info.pending:
            return SUBMITTED, info.reason if info.reason not in (None, "None") else None, True
        if info is not None and info.running:
            return RUNNING, None, True
        gone = f"Slurm {info.state}" + (f", exit {info.exit_code}" if info.exit_code else "") \
            if info is not None else "Slurm no longer knows the job"
        if rstate == TIMEOUT or (info is not None and info.state == "TIMEOUT"):
            return TIMEOUT, (rs or {}).get("reason") or f"time limit ({gone})", True
        if rstate == FAILED:
            return FAILED, (rs or {}).get("reason") or gone, True
        if cs == RUNNING:
            return FAILED, f"killed: the run stopped without recording an outcome ({gone})", True
        return FAILED, f"never started ({gone})", True
    # local executor
    host = launch.get("host")
    if cs == SUBMITTED and not launch:
        return cs, "queued for the local executor", True
    if host and host != J.hostname():
        return cs, f"on host {host}; not checked from here", True
    pid = launch.get("pid")
    if pid_alive(pid, launch.get("tag")) or (launch.get("session") and session_pids(int(pid))):
        return RUNNING, None, True
    if rstate == TIMEOUT:
        return TIMEOUT, (rs or {}).get("reason") or "stopped by a signal; checkpoint written", True
    if rstate == FAILED:
        return FAILED, (rs or {}).get("reason") or "run failed", True
    return FAILED, f"killed: local run (pid {launch.get('pid')}) died without recording an outcome", True


def reconcile(jdir: Path, record: dict, slurm: dict | None) -> View:
    """Compute the job's effective state, record it in state.json when it changed, return a View."""
    st = J.read_state(jdir)
    rs = J.read_status(jdir)
    state, reason, resumable = effective(jdir, st, rs, slurm)
    if ((state not in ACTIVE and (state, reason) != (st.get("state"), st.get("reason")))
            or (state in ACTIVE and state != st.get("state"))):
        snapshot = (st.get("state"), st.get("attempts"), st.get("updated"))

        def upd(cur: dict) -> dict | None:
            if (cur.get("state"), cur.get("attempts"), cur.get("updated")) != snapshot:
                return None      # somebody else moved it meanwhile: leave their word
            cur.update(state=state, reason=reason, resumable=resumable)
            return cur
        st = J.update_state(jdir, upd)
    launch = st.get("launch") or {}
    where = st.get("slurm_job_id") or (f"{launch.get('host')}:{launch.get('pid')}"
                                       if launch.get("pid") else None)
    rs = rs or {}
    return View(id=record["id"], label=record.get("label", ""), state=state, reason=reason,
                attempts=int(st.get("attempts") or 0), where=where, step=rs.get("step"),
                t=rs.get("t"), t_end=record.get("t_end"), wall_s=rs.get("wall_s"),
                resumable=resumable)


def collect(cdir: Path, records: list[dict], live: Live) -> tuple[list[View], str | None]:
    """Views of all jobs. ``live(slurm_ids) -> (info, note)`` is the executor's view of the active
    Slurm jobs (info None: not asked or not reachable; note: why, to show the user); it is asked
    only when some job awaits Slurm. The second item is that note."""
    ids = []
    for rec in records:
        st = J.read_state(cdir / rec["id"])
        if st.get("state") in ACTIVE and st.get("slurm_job_id"):
            ids.append(st["slurm_job_id"])
    info, note = live(ids) if ids else (None, None)
    return [reconcile(cdir / rec["id"], rec, info) for rec in records], note


def begin_attempt(jdir: Path, executor: str, **launch) -> dict:
    """Mark a job running (attempts + 1) with where it runs."""
    def upd(cur: dict) -> dict:
        cur["state"] = RUNNING
        cur["reason"] = None
        cur["resumable"] = True
        cur["attempts"] = int(cur.get("attempts") or 0) + 1
        cur["launch"] = {"executor": executor, "host": J.hostname(), "started": time.time(),
                         "attempt": cur["attempts"], **launch}
        if launch.get("slurm_job_id"):
            cur["slurm_job_id"] = launch["slurm_job_id"]
        return cur
    return J.update_state(jdir, upd)


def end_attempt(jdir: Path, rc: int, signalled: str | None = None) -> dict:
    """Record a finished attempt from the run's exit code and its status.json; ``signalled``:
    the batch script forwarded this time-limit warning (USR1/TERM) to the run."""
    state, reason, resumable = outcome(rc, J.read_status(jdir))
    if signalled and state == FAILED and resumable:
        state, reason = TIMEOUT, f"stopped after SIG{signalled} before the time limit ({reason})"

    def upd(cur: dict) -> dict:
        launch = cur.get("launch") or {}
        hist = list(cur.get("history") or [])
        now = time.time()
        hist.append({"attempt": cur.get("attempts"), "executor": launch.get("executor"),
                     "where": launch.get("slurm_job_id") or f"{launch.get('host')}:{launch.get('pid')}",
                     "rc": rc, "state": state, "reason": reason,
                     "started": launch.get("started"), "ended": now})
        cur["history"] = hist[-50:]
        cur.update(state=state, reason=reason, resumable=resumable)
        return cur
    return J.update_state(jdir, upd)
