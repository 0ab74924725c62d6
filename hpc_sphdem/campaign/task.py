"""Array-task side of a Slurm submission (called by the rendered sbatch script):

    python -m hpc_sphdem.campaign.task begin JOBDIR [--submission SUB]   # 0: run it; 99: already done
    python -m hpc_sphdem.campaign.task end JOBDIR RC [--signalled SIG]   # record the outcome

``begin`` stores host and Slurm ids in state.json (state running) so that a run that dies
without an outcome (SIGKILL, node failure) is detected by ``campaign status``.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import jobs as J
from . import states as S

ALREADY_DONE = 99


def slurm_id() -> str | None:
    a, t = os.environ.get("SLURM_ARRAY_JOB_ID"), os.environ.get("SLURM_ARRAY_TASK_ID")
    if a and t:
        return f"{a}_{t}"
    return os.environ.get("SLURM_JOB_ID")


def begin(jdir: Path, submission: str | None = None) -> int:
    if not (jdir / J.SCENE).exists():
        print(f"task begin: {jdir} is not a job folder (no {J.SCENE})", file=sys.stderr)
        return 2
    status = J.read_status(jdir) or {}
    if status.get("state") == S.DONE:
        J.update_state(jdir, lambda cur: {**cur, "state": S.DONE, "reason": None})
        return ALREADY_DONE
    sid = slurm_id()
    campaign_dir = jdir.parent
    log = None
    if os.environ.get("SLURM_ARRAY_JOB_ID"):
        log = str(campaign_dir / "logs" / f"{os.environ['SLURM_ARRAY_JOB_ID']}_"
                                         f"{os.environ.get('SLURM_ARRAY_TASK_ID')}.out")
    S.begin_attempt(jdir, "slurm" if sid else "script", slurm_job_id=sid,
                    slurm_jobid_raw=os.environ.get("SLURM_JOB_ID"), pid=os.getppid(),
                    tag=None, submission=submission, log=log)
    return 0


def end(jdir: Path, rc: int, signalled: str | None = None) -> int:
    st = S.end_attempt(jdir, rc, signalled)
    print(f"job {jdir.name}: {st['state']}" + (f" ({st['reason']})" if st.get("reason") else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hpc_sphdem.campaign.task")
    sub = ap.add_subparsers(dest="what", required=True)
    b = sub.add_parser("begin")
    b.add_argument("jobdir", type=Path)
    b.add_argument("--submission")
    e = sub.add_parser("end")
    e.add_argument("jobdir", type=Path)
    e.add_argument("rc", type=int)
    e.add_argument("--signalled", help="signal the batch script forwarded to the run (USR1, TERM)")
    a = ap.parse_args(argv)
    try:
        if a.what == "begin":
            return begin(a.jobdir.absolute(), a.submission)
        return end(a.jobdir.absolute(), a.rc, a.signalled)
    except OSError as err:
        print(f"task {a.what}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
