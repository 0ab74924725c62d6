"""``hpc-sphdem campaign {expand,estimate,submit,status,resubmit}`` and
``hpc-sphdem aggregate-results``.

The package CLI calls :func:`add_subparsers`; each command stores ``func(args) -> int`` as its
default. ``python -m hpc_sphdem.campaign ...`` runs the same commands standalone.
Exit codes: 0 ok, 1 some jobs not done (failed/timed out), 2 bad campaign or case, 124 a
``status --wait`` that timed out, 130 interrupted.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from . import jobs as J
from . import states as S
from .errors import CampaignError, one_line
from .executors.base import say as _say


# ------------------------------------------------------------------------------------------ wiring
def add_subparsers(subparsers) -> None:
    """Register ``campaign`` (with expand/submit/status/resubmit) and ``aggregate-results``."""
    camp = subparsers.add_parser("campaign", help="expand, submit and follow a parameter campaign",
                                 description="Parameter campaigns: expand a campaign YAML into job "
                                             "folders, submit them as Slurm arrays (or run them "
                                             "locally), follow and resubmit them.")
    csub = camp.add_subparsers(dest="campaign_cmd",
                               metavar="{expand,estimate,submit,status,resubmit}")
    csub.required = True

    p = csub.add_parser("expand", help="write jobs/<campaign>/<job-id>/scene.yaml and the index")
    _common(p)
    p.set_defaults(func=cmd_expand)

    p = csub.add_parser("estimate", help="particles, steps, particle-steps, core- and GPU-hours "
                                         "per job and in total (nothing is written)")
    _common(p)
    _rate_options(p)
    p.set_defaults(func=cmd_estimate)

    for name, helptext in (("submit", "submit pending jobs (Slurm array, or --local)"),
                           ("resubmit", "resubmit failed and timed-out jobs; they resume from "
                                        "their checkpoints")):
        p = csub.add_parser(name, help=helptext)
        _common(p)
        p.add_argument("--dry-run", action="store_true",
                       help="print the sbatch script(s) and write or submit nothing")
        p.add_argument("--local", action="store_true", help="run on this machine with mpirun")
        p.add_argument("-j", "--jobs", type=int, default=None, metavar="N",
                       help="--local: jobs at a time (default: cores / cores per job)")
        p.add_argument("--cores", type=int, default=None, metavar="N",
                       help="--local: cores the running jobs may use together (default: all)")
        p.add_argument("--launcher", choices=("mpirun", "none"), default="mpirun",
                       help="--local: start jobs with mpirun (default) or, for 1 rank, directly")
        p.add_argument("--profile", help="site profile: slurm/profiles/NAME.yaml or a path "
                                         "(default: the campaign's slurm.profile, else local)")
        p.add_argument("--template", help="sbatch template: cpu, gpu or a path")
        p.add_argument("--throttle", type=int, help="at most P array tasks at once (--array=0-N%%P)")
        p.add_argument("--time", help="override every job's wall time (Slurm format)")
        p.add_argument("--signal-minutes", type=float,
                       help="send USR1 this many minutes before the time limit")
        p.add_argument("--ids", nargs="+", action="extend", metavar="ID",
                       help="only these job ids (space-separated; --ids may repeat)")
        if name == "submit":
            _rate_options(p)
        if name == "resubmit":
            p.add_argument("--force", action="store_true",
                           help="also resubmit failures marked not resumable (config errors)")
        p.set_defaults(func=cmd_submit if name == "submit" else cmd_resubmit,
                       resubmit=name == "resubmit")

    p = csub.add_parser("status", help="table of job states")
    _common(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--wait", action="store_true",
                   help="poll until no job is pending in Slurm or running")
    p.add_argument("--timeout", type=float, default=None, help="--wait: give up after S seconds")
    p.add_argument("--interval", type=float, default=5.0, help="--wait: poll every S seconds")
    p.add_argument("--all", action="store_true", help="list every job, not only the unfinished")
    p.set_defaults(func=cmd_status)

    agg = subparsers.add_parser("aggregate-results",
                                help="summary table and the paper's figures from finished jobs")
    _common(agg)
    agg.add_argument("--out", type=Path, default=None,
                     help="output folder (default: <jobs-root>/<campaign>/results)")
    agg.set_defaults(func=cmd_aggregate)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("campaign_file", type=Path, metavar="CAMPAIGN.yaml")
    p.add_argument("--jobs-root", type=Path, default=None,
                   help="root of the job folders (default: ./jobs or $HPC_SPHDEM_JOBS_ROOT)")
    p.add_argument("-q", "--quiet", action="store_true", help="errors only")


def _rate_options(p: argparse.ArgumentParser) -> None:
    from .estimate import DEFAULT_CPU_RATE
    p.add_argument("--cpu-rate", type=_positive, default=DEFAULT_CPU_RATE, metavar="R",
                   help=f"estimate: particle-steps per core-second (default {DEFAULT_CPU_RATE:.3g})")
    p.add_argument("--gpu-rate", type=_positive, default=None, metavar="R",
                   help="estimate: particle-steps per GPU-second (default: none, GPU-hours n/a)")


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hpc-sphdem")
    sub = ap.add_subparsers(dest="cmd", required=True)
    add_subparsers(sub)
    args = ap.parse_args(argv)
    return args.func(args)


def _guard(fn):
    def wrapped(args) -> int:
        try:
            return fn(args)
        except CampaignError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:      # e.g. `... --dry-run | head`
            try:
                sys.stdout = open(os.devnull, "w")
            except OSError:
                pass
            return 0
        except Exception as e:
            if type(e).__name__ == "ConfigError":
                print(f"error: {one_line(e)}", file=sys.stderr)
                return 2
            raise
    wrapped.__name__ = fn.__name__
    wrapped.__doc__ = fn.__doc__
    return wrapped


# ----------------------------------------------------------------------------------------- helpers
def _root(args) -> Path:
    return (args.jobs_root or J.default_root()).absolute()


def _load(args):
    from .matrix import expand
    from .spec import load_campaign
    camp = load_campaign(args.campaign_file)
    return camp, expand(camp)


def _expand_and_write(args):
    camp, exp = _load(args)
    mat = J.materialise(exp, _root(args))
    n = len(exp.jobs)
    _say(args, f"campaign {camp.name}: {n} job{'s' * (n != 1)} in {mat.root} "
               f"({len(mat.new)} new, {len(mat.updated)} updated, {len(mat.unchanged)} unchanged"
               + (f"; {exp.excluded} excluded" if exp.excluded else "")
               + (f"; {len(exp.duplicates)} duplicate case(s) merged" if exp.duplicates else "")
               + ")")
    checks = exp.checks()
    if checks:
        bad = [c for c in checks if not c[4]]
        qs = sorted({c[1] for c in checks})
        _say(args, f"checks: {', '.join(qs)} within 5% of the campaign's values for "
                   f"{len(checks) - len(bad)}/{len(checks)} case(s)")
        for j, q, want, got, _, miss in bad:
            print(f"warning: job {j.id} ({j.label}): {q} = "
                  f"{'n/a' if got is None else f'{got:.4g}'}, expected {want} ({100 * miss:.1f}% off)",
                  file=sys.stderr)
    if mat.kept:
        print(f"warning: {len(mat.kept)} started job(s) keep their scene.yaml although the "
              f"expansion differs: {', '.join(mat.kept[:5])}", file=sys.stderr)
    if mat.stale:
        _say(args, f"note: {len(mat.stale)} job folder(s) from earlier expansions are not in this "
                   f"campaign any more (left untouched)")
    return camp, exp, mat


# ---------------------------------------------------------------------------------------- commands
@_guard
def cmd_expand(args) -> int:
    """Expand the campaign into job folders (idempotent)."""
    _expand_and_write(args)
    return 0


@_guard
def cmd_estimate(args) -> int:
    """Per-job and total cost of the campaign at the stated throughputs."""
    from .estimate import estimate_jobs, measured_line, measured_rate, table
    camp, exp = _load(args)
    est = estimate_jobs(exp.jobs, args.cpu_rate, args.gpu_rate)
    print(f"campaign {camp.name}: estimate")
    print(table(est, args.cpu_rate, args.gpu_rate))
    # the rate this campaign's own finished jobs ran at (read only: an estimate writes nothing)
    cdir = J.campaign_dir(_root(args), camp.name)
    statuses, cores = {}, {}
    for j in exp.jobs:
        st = J.read_status(cdir / j.id) if (cdir / j.id).is_dir() else None
        if st is not None:
            st["attempts"] = J.read_state(cdir / j.id)["attempts"] or 1
            statuses[j.id] = st
        cores[j.id] = j.resources.get("ranks", 1) * (j.resources.get("threads") or 1)
    print(measured_line(est, measured_rate(est, statuses, cores)))
    return 0


def _say_estimate(args, exp, chosen) -> None:
    """The total cost of the jobs about to be submitted; never stops a submission."""
    from .estimate import estimate_jobs, total_line
    ids = {r["id"] for r in chosen}
    try:
        est = estimate_jobs([j for j in exp.jobs if j.id in ids], args.cpu_rate, args.gpu_rate)
    except Exception as e:  # a scene that does not build fails its own run with the reason
        _say(args, f"estimate: not available ({one_line(e)})")
        return
    _say(args, f"estimate: {total_line(est, args.gpu_rate)} "
               f"(`campaign estimate` for the per-job table)")


@_guard
def cmd_submit(args) -> int:
    """Hand the pending jobs to the executor (Slurm, or this machine with --local)."""
    return _submit(args)


@_guard
def cmd_resubmit(args) -> int:
    """Hand the failed and timed-out jobs to the executor again; they resume."""
    return _submit(args)


def _submit(args) -> int:
    """submit / resubmit: choose the jobs here, run them through the executor ``--local`` picks."""
    from . import submit as SUB
    from .executors import executor_for
    ex = executor_for(args)
    resubmit = args.resubmit
    if args.dry_run:
        camp, exp = _load(args)
        cdir = J.campaign_dir(_root(args), camp.name)
        records = [j.record(camp.name) for j in exp.jobs]
        SUB.check_ids(records, args.ids, camp.name)
        views = SUB.views_without_writing(cdir, records)
        chosen = SUB.eligible(records, views, resubmit, getattr(args, "force", False), args.ids)
        ex.dry_run(camp, cdir, chosen, args)
        return 0
    if args.ids:  # an unknown id is refused before anything is written
        camp, exp = _load(args)
        SUB.check_ids([j.record(camp.name) for j in exp.jobs], args.ids, camp.name)
    camp, exp, mat = _expand_and_write(args)
    cdir = mat.root
    records = [j.record(camp.name) for j in exp.jobs]
    views, note = S.collect(cdir, records, ex.live)
    if note:
        _say(args, f"note: {note}")
    chosen = SUB.eligible(records, views, resubmit, getattr(args, "force", False), args.ids)
    counts = _counts(views)
    if not chosen:
        _say(args, f"nothing to {'re' if resubmit else ''}submit ({_counts_text(counts)})"
             + ("" if resubmit or not (counts.get(S.FAILED) or counts.get(S.TIMEOUT))
                else "; use `campaign resubmit` for failed and timed-out jobs"))
        return 0
    if not resubmit:  # a resubmitted job resumes: its full cost would overstate what is left
        _say_estimate(args, exp, chosen)
    return ex.submit(camp, cdir, chosen, args)


@_guard
def cmd_status(args) -> int:
    """Table of job states from the job folders and squeue/scontrol."""
    from .executors import executor_for
    from .spec import load_campaign
    camp = load_campaign(args.campaign_file)
    cdir = J.campaign_dir(_root(args), camp.name)
    idx = J.load_index(_root(args), camp.name)
    records = idx["jobs"]
    live = executor_for(args).live
    t0 = time.monotonic()
    while True:
        views, note = S.collect(cdir, records, live)
        counts = _counts(views)
        busy = counts.get(S.SUBMITTED, 0) + counts.get(S.RUNNING, 0)
        if not args.wait or busy == 0:
            break
        if args.timeout is not None and time.monotonic() - t0 > args.timeout:
            _print_status(args, camp.name, views, note)
            print(f"status --wait: {busy} job(s) still busy after {args.timeout:.0f} s", file=sys.stderr)
            return 124
        if not args.json and not args.quiet:
            print(f"waiting: {_counts_text(counts)}", file=sys.stderr)
        time.sleep(args.interval)
    _print_status(args, camp.name, views, note)
    if args.wait:
        return 0 if counts.get(S.DONE, 0) == len(views) else 1
    return 0


def _print_status(args, name: str, views: list, note: str | None) -> None:
    if args.json:
        print(json.dumps([{**v.__dict__, "progress": v.progress} for v in views], indent=1))
        return
    counts = _counts(views)
    print(f"campaign {name}: {len(views)} jobs: {_counts_text(counts)}")
    if note:
        print(f"note: {note}")
    rows = views if args.all or len(views) <= 40 else [v for v in views if v.state != S.DONE]
    if len(rows) < len(views):
        print(f"({len(views) - len(rows)} done jobs not listed; --all lists them)")
    if not rows:
        return
    hdr = ("ID", "STATE", "ATT", "PROG", "WHERE", "LABEL", "REASON")
    table = [hdr]
    for v in rows:
        state = v.state + ("" if v.resumable or v.state in (S.DONE, S.PENDING) else "!")
        prog = "" if v.progress is None else f"{100 * v.progress:.0f}%"
        table.append((v.id, state, str(v.attempts), prog, v.where or "", v.label, v.reason or ""))
    widths = [max(len(r[i]) for r in table) for i in range(len(hdr) - 1)]
    for r in table:
        print("  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1])


def _counts(views) -> dict:
    c: dict = {}
    for v in views:
        c[v.state] = c.get(v.state, 0) + 1
    return c


def _counts_text(c: dict) -> str:
    order = (S.DONE, S.RUNNING, S.SUBMITTED, S.PENDING, S.TIMEOUT, S.FAILED)
    return ", ".join(f"{c[k]} {k}" for k in order if c.get(k)) or "no jobs"


@_guard
def cmd_aggregate(args) -> int:
    """Summary table and figures from every finished job."""
    from .aggregate import aggregate
    from .spec import load_campaign
    camp = load_campaign(args.campaign_file)
    root = _root(args)
    idx = J.load_index(root, camp.name)
    cdir = J.campaign_dir(root, camp.name)
    out = (args.out or cdir / "results").absolute()
    rep = aggregate(cdir, idx, out, say=None if args.quiet else print)
    return 0 if rep.rows else 1
