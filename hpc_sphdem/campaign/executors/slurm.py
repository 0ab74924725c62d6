"""Slurm executor: site profiles, array-script rendering from the templates in ``slurm/``, the
thin wrappers around sbatch, squeue and scontrol, and the submission itself: the chosen jobs are
grouped by resources (one array per group), each group's manifest and script are written under
``<campaign>/submissions/sub-NNNN/``, its jobs marked submitted, and the script sbatched."""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .. import jobs as J
from .. import states as S
from ..environment import clean_env, project_root
from ..errors import CampaignError
from ..spec import Campaign, format_time, parse_time
from .base import Executor, say

PROFILE_KEYS = ("name", "partition", "gpu_partition", "account", "qos", "launcher", "srun_args",
                "mpirun_args", "python", "run_command", "setup", "env", "throttle",
                "signal_minutes", "gpu_directive", "extra_directives")
PROFILE_DEFAULTS: dict[str, Any] = {
    "name": "custom", "partition": None, "gpu_partition": None, "account": None, "qos": None,
    "launcher": "srun", "srun_args": "", "mpirun_args": "", "python": "{python}",
    "run_command": "{python} -m hpc_sphdem run", "setup": [], "env": {}, "throttle": 4,
    "signal_minutes": 5, "gpu_directive": "--gres=gpu:{gpus}", "extra_directives": [],
}


def slurm_dir() -> Path:
    """Where the sbatch templates and site profiles live: $HPC_SPHDEM_SLURM_DIR, else slurm/ of
    the checkout, else ./slurm."""
    env = os.environ.get("HPC_SPHDEM_SLURM_DIR")
    if env:
        return Path(env)
    cand = project_root() / "slurm"
    return cand if cand.is_dir() else Path("slurm").absolute()


# ----------------------------------------------------------------------------------------- profiles
def load_profile(name_or_path: str) -> dict:
    """A site profile by name (slurm/profiles/<name>.yaml) or by path, merged over defaults."""
    p = Path(name_or_path)
    if not (p.suffix in (".yaml", ".yml") and p.exists()):
        p = slurm_dir() / "profiles" / f"{name_or_path}.yaml"
    try:
        raw = yaml.safe_load(p.read_text()) or {}
    except OSError:
        avail = sorted(x.stem for x in (slurm_dir() / "profiles").glob("*.yaml"))
        raise CampaignError(f"slurm.profile: no profile {name_or_path!r} "
                            f"(available: {', '.join(avail) or 'none'})")
    except yaml.YAMLError as e:
        raise CampaignError(f"slurm.profile: {p} is not valid YAML ({getattr(e, 'problem', None) or e})")
    if not isinstance(raw, dict):
        raise CampaignError(f"slurm.profile: {p} must be a mapping")
    for k in raw:
        if k not in PROFILE_KEYS:
            raise CampaignError(f"slurm.profile {p.name}: {k}: unknown key; allowed: {', '.join(PROFILE_KEYS)}")
    prof = dict(PROFILE_DEFAULTS)
    prof.update({k: v for k, v in raw.items() if v is not None or k in ("partition", "account", "qos")})
    if prof["launcher"] not in ("srun", "mpirun"):
        raise CampaignError(f"slurm.profile {p.name}: launcher: must be srun or mpirun, got {prof['launcher']!r}")
    if not isinstance(prof["setup"], list) or not all(isinstance(s, str) for s in prof["setup"]):
        raise CampaignError(f"slurm.profile {p.name}: setup: must be a list of shell lines")
    if not isinstance(prof["env"], dict):
        raise CampaignError(f"slurm.profile {p.name}: env: must be a mapping NAME: value")
    for k in prof["env"]:
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", str(k)):
            raise CampaignError(f"slurm.profile {p.name}: env.{k}: not a variable name")
    prof["path"] = str(p)
    return prof


# ---------------------------------------------------------------------------------------- rendering
@dataclass
class ArraySpec:
    """Everything one array script needs."""
    campaign: str
    submission: str
    job_ids: list
    resources: dict
    jobs_dir: Path           # <root>/<campaign>
    manifest: Path
    log_dir: Path
    throttle: int | None = None
    signal_minutes: float | None = None
    template: str | None = None        # cpu | gpu | a path
    job_name: str | None = None
    extra_directives: tuple = ()


def signal_seconds(minutes: float, time_s: int) -> int:
    """Lead time of the warning signal: ``minutes`` before the limit, at most half the limit."""
    return max(1, min(int(round(minutes * 60)), time_s // 2))


def render(spec: ArraySpec, profile: dict, *, python: str | None = None,
           root: Path | str | None = None) -> str:
    """The sbatch script for one array (deterministic: golden-file tested)."""
    python = python or sys.executable
    root = str(root or project_root())
    res = spec.resources
    gpus = int(res.get("gpus") or 0)
    tmpl_name = spec.template or ("gpu" if gpus else "cpu")
    tpath = Path(tmpl_name)
    if not tpath.exists():
        tpath = slurm_dir() / f"{tmpl_name}.sbatch.tmpl"
    try:
        template = tpath.read_text()
    except OSError:
        raise CampaignError(f"slurm.template: no template {tmpl_name!r} ({tpath})")

    def sub(s: str) -> str:
        return str(s).replace("{python}", python).replace("{project_root}", root) \
                     .replace("{gpus}", str(gpus)).replace("{campaign}", spec.campaign)

    time_s = int(res["time"])
    partition = res.get("partition") or (profile.get("gpu_partition") if gpus else None) \
        or profile.get("partition")
    directives = []
    for key, val in (("partition", partition), ("account", profile.get("account")),
                     ("qos", profile.get("qos")), ("mem", res.get("mem"))):
        if val:
            directives.append(f"#SBATCH --{key}={val}")
    for d in list(profile.get("extra_directives") or []) + list(spec.extra_directives):
        directives.append(f"#SBATCH {sub(d)}")
    env_lines = [f"export {k}={shlex.quote(sub(v))}" for k, v in (profile.get("env") or {}).items()]
    ranks, threads, nodes = int(res["ranks"]), int(res["threads"]), int(res["nodes"])
    if profile["launcher"] == "srun":
        launch = f"srun --ntasks={ranks} --cpus-per-task={threads}"
        if profile.get("srun_args"):
            launch += " " + sub(profile["srun_args"])
    else:
        launch = f"mpirun -n {ranks}"
        if profile.get("mpirun_args"):
            launch += " " + sub(profile["mpirun_args"])
    throttle = spec.throttle or int(profile.get("throttle") or 4)
    signal_min = spec.signal_minutes or float(profile.get("signal_minutes") or 5)
    ctx = {
        "campaign": spec.campaign,
        "submission": spec.submission,
        "njobs": str(len(spec.job_ids)),
        "template": tpath.name,
        "profile": str(profile.get("name", "custom")),
        "job_name": spec.job_name or f"sphdem-{spec.campaign}",
        "last": str(len(spec.job_ids) - 1),
        "throttle": str(throttle),
        "log_dir": str(spec.log_dir),
        "time": format_time(time_s),
        "nodes": str(nodes),
        "ranks": str(ranks),
        "threads": str(threads),
        "gpus": str(gpus),
        "gpu_directive": sub(profile.get("gpu_directive") or "--gres=gpu:{gpus}"),
        "signal_s": str(signal_seconds(signal_min, time_s)),
        "directives": "\n".join(directives),
        "setup": "\n".join(sub(s) for s in profile.get("setup") or []),
        "env": "\n".join(env_lines),
        "python": shlex.quote(sub(profile.get("python") or "{python}")),
        "manifest": shlex.quote(str(spec.manifest)),
        "jobs_dir": shlex.quote(str(spec.jobs_dir)),
        "launch": launch,
        "run": sub(profile.get("run_command") or "{python} -m hpc_sphdem run"),
    }
    return fill(template, ctx)


_PLACEHOLDER = re.compile(r"\{\{\s*([A-Za-z_][A-Za-z0-9_]*)\s*\}\}")


def fill(template: str, ctx: dict) -> str:
    """Replace ``{{name}}``; a line holding only a placeholder that renders empty is dropped."""
    out = []
    for line in template.splitlines():
        names = _PLACEHOLDER.findall(line)
        for n in names:
            if n not in ctx:
                raise CampaignError(f"slurm template: unknown placeholder {{{{{n}}}}}")
        text = _PLACEHOLDER.sub(lambda m: ctx[m.group(1)], line)
        if names and not text.strip() and _PLACEHOLDER.fullmatch(line.strip()):
            continue
        out.append(text)
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------- commands
class SlurmUnavailable(CampaignError):
    pass


def available() -> bool:
    return shutil.which("sbatch") is not None and shutil.which("squeue") is not None


def _run(cmd: list[str], timeout: float = 60, cwd: Path | None = None) -> subprocess.CompletedProcess:
    try:
        # sbatch exports this environment to the job: no MPI leftovers
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd,
                              env=clean_env())
    except FileNotFoundError:
        raise SlurmUnavailable(f"{cmd[0]}: not found (is Slurm installed and on PATH? "
                               f"`campaign submit --local` runs the jobs on this machine)")
    except subprocess.TimeoutExpired:
        raise SlurmUnavailable(f"{cmd[0]}: no answer within {timeout:.0f} s (is slurmctld running?)")


def sbatch(script: Path, cwd: Path) -> str:
    """Submit; return the (array) job id."""
    r = _run(["sbatch", "--parsable", str(script)], cwd=cwd)
    if r.returncode != 0:
        msg = (r.stderr or r.stdout).strip().splitlines()
        raise SlurmUnavailable(f"sbatch failed: {msg[-1] if msg else 'exit ' + str(r.returncode)}")
    jid = r.stdout.strip().split(";")[0]
    if not jid.isdigit():
        raise SlurmUnavailable(f"sbatch: unexpected answer {r.stdout.strip()!r}")
    return jid


@dataclass
class SlurmInfo:
    state: str            # PENDING, RUNNING, COMPLETED, FAILED, TIMEOUT, CANCELLED, ... or UNKNOWN
    reason: str | None = None
    exit_code: str | None = None

    @property
    def pending(self) -> bool:
        return self.state in LIVE_PENDING

    @property
    def running(self) -> bool:
        return self.state in LIVE_RUNNING

    @property
    def live(self) -> bool:
        return self.pending or self.running


LIVE_PENDING = {"PENDING", "CONFIGURING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "RESIZING"}
LIVE_RUNNING = {"RUNNING", "COMPLETING", "SUSPENDED", "STAGE_OUT", "SIGNALING", "STOPPED"}


def query(ids: list[str]) -> dict[str, SlurmInfo]:
    """State of Slurm jobs/array tasks ("123" or "123_4"): live ones from squeue, finished ones
    from scontrol (kept for MinJobAge); ids Slurm no longer knows are absent from the answer."""
    ids = sorted(set(i for i in ids if i))
    if not ids:
        return {}
    arrays = sorted({i.split("_")[0] for i in ids}, key=int)
    out: dict[str, SlurmInfo] = {}
    r = _run(["squeue", "-h", "-r", "-j", ",".join(arrays), "-o", "%i|%T|%r"])
    if r.returncode == 0:
        for line in r.stdout.splitlines():
            parts = line.strip().split("|")
            if len(parts) >= 2:
                out[parts[0]] = SlurmInfo(parts[1], parts[2] if len(parts) > 2 else None)
    elif "Invalid job id" not in (r.stderr or ""):
        raise SlurmUnavailable(f"squeue failed: {(r.stderr or r.stdout).strip()[:200]}")
    missing = [i for i in ids if i not in out]
    for a in sorted({i.split("_")[0] for i in missing}, key=int):
        r = _run(["scontrol", "-o", "show", "job", a])
        if r.returncode != 0:
            continue
        for rec in r.stdout.splitlines():
            f = dict(m.groups() for m in re.finditer(r"(\w+)=(\S*)", rec))
            state = f.get("JobState", "UNKNOWN")
            info = SlurmInfo(state, f.get("Reason"), f.get("ExitCode"))
            task = f.get("ArrayTaskId")
            if task is None:
                out.setdefault(f.get("JobId", a), info)
                continue
            for t in _expand_range(task):
                out.setdefault(f"{f.get('ArrayJobId', a)}_{t}", info)
    return {i: out[i] for i in ids if i in out}


def _expand_range(spec: str) -> list[int]:
    spec = spec.split("%")[0]
    vals: list[int] = []
    for part in spec.split(","):
        m = re.match(r"^(\d+)(?:-(\d+))?(?::(\d+))?$", part)
        if m:
            a, b, step = int(m.group(1)), int(m.group(2) or m.group(1)), int(m.group(3) or 1)
            vals.extend(range(a, b + 1, step))
    return vals


def cancel(ids: list[str]) -> None:
    if ids:
        _run(["scancel", *ids])


# -------------------------------------------------------------------------------------- submission
@dataclass
class Group:
    """One array of a submission: jobs that share their resources."""
    submission: str
    ids: list
    resources: dict
    script: str
    manifest: Path
    script_path: Path
    time: str
    slurm_id: str | None = None


def next_submission(cdir: Path, offset: int = 0) -> str:
    n = 0
    sdir = cdir / "submissions"
    if sdir.is_dir():
        for d in sdir.iterdir():
            m = re.match(r"^sub-(\d+)$", d.name)
            if m:
                n = max(n, int(m.group(1)))
    return f"sub-{n + 1 + offset:04d}"


def plan(camp: Campaign, cdir: Path, chosen: list[dict], args) -> list[Group]:
    """One array per distinct set of resources, each rendered; nothing is written."""
    profile = load_profile(getattr(args, "profile", None) or camp.slurm.get("profile") or "local")
    override_time = parse_time(args.time, "--time") if getattr(args, "time", None) else None
    groups: dict[tuple, list[dict]] = {}
    for rec in chosen:
        res = dict(rec["resources"])
        if override_time:
            res["time"] = override_time
        key = tuple(sorted((k, res.get(k)) for k in ("ranks", "threads", "gpus", "nodes", "time",
                                                     "partition", "mem")))
        groups.setdefault(key, []).append({**rec, "resources": res})
    out = []
    for gi, (key, recs) in enumerate(groups.items()):
        sub = next_submission(cdir, gi)
        sdir = cdir / "submissions" / sub
        res = dict(recs[0]["resources"])
        spec = ArraySpec(
            campaign=camp.name, submission=sub, job_ids=[r["id"] for r in recs], resources=res,
            jobs_dir=cdir, manifest=sdir / "manifest.txt", log_dir=cdir / "logs",
            throttle=getattr(args, "throttle", None) or camp.slurm.get("throttle"),
            signal_minutes=getattr(args, "signal_minutes", None) or camp.slurm.get("signal_minutes"),
            template=getattr(args, "template", None) or camp.slurm.get("template"),
            job_name=camp.slurm.get("job_name"),
            extra_directives=tuple(camp.slurm.get("extra_directives") or ()))
        script = render(spec, profile)
        out.append(Group(submission=sub, ids=spec.job_ids, resources=res, script=script,
                         manifest=spec.manifest, script_path=sdir / "job.sbatch",
                         time=format_time(res["time"])))
    return out


def submit_group(cdir: Path, grp: Group) -> str:
    """Write the group's manifest and script, mark its jobs submitted, sbatch; return the array
    id. A refused sbatch puts the jobs back as they were and is recorded in submission.json."""
    sdir = grp.manifest.parent
    sdir.mkdir(parents=True, exist_ok=True)
    (cdir / "logs").mkdir(exist_ok=True)
    J.write_if_changed(grp.manifest, "".join(f"{i}\n" for i in grp.ids))
    J.write_if_changed(grp.script_path, grp.script)
    previous = {}
    for jid in grp.ids:
        def mark(cur: dict, jid=jid) -> dict:
            previous[jid] = dict(cur)
            cur.update(state=S.SUBMITTED, submission=grp.submission, slurm_job_id=None,
                       reason=None, launch=None)
            return cur
        J.update_state(cdir / jid, mark)
    try:
        array_id = sbatch(grp.script_path, cwd=cdir)
    except CampaignError as e:
        for jid in grp.ids:
            def revert(cur: dict, jid=jid) -> dict | None:
                if cur.get("submission") == grp.submission and cur.get("state") == S.SUBMITTED:
                    return previous[jid]
                return None
            J.update_state(cdir / jid, revert)
        J.write_if_changed(sdir / "submission.json", J.dump_json(
            {"submission": grp.submission, "jobs": grp.ids, "error": str(e)}))
        raise
    grp.slurm_id = array_id
    for i, jid in enumerate(grp.ids):
        def set_id(cur: dict, i=i) -> dict | None:
            if cur.get("submission") != grp.submission:
                return None
            cur["slurm_job_id"] = f"{array_id}_{i}"
            return cur
        J.update_state(cdir / jid, set_id)
    J.write_if_changed(sdir / "submission.json", J.dump_json(
        {"submission": grp.submission, "slurm_array_id": array_id, "jobs": grp.ids,
         "resources": grp.resources, "script": str(grp.script_path)}))
    return array_id


class SlurmExecutor(Executor):
    """The default: the chosen jobs become Slurm arrays; the command returns once they are queued
    (``campaign status`` follows them)."""

    name = "slurm"

    def dry_run(self, camp: Campaign, cdir: Path, chosen: list[dict], args) -> None:
        if not chosen:
            print(f"dry run: nothing to {'re' if args.resubmit else ''}submit")
            return
        for grp in plan(camp, cdir, chosen, args):
            sys.stdout.write(grp.script)
            print(f"# dry run: would submit {len(grp.ids)} job(s) as {grp.submission}; "
                  f"nothing written")

    def submit(self, camp: Campaign, cdir: Path, chosen: list[dict], args) -> int:
        for grp in plan(camp, cdir, chosen, args):
            submit_group(cdir, grp)
            r = grp.resources
            say(args, f"submitted {len(grp.ids)} job(s) as Slurm array {grp.slurm_id} "
                      f"({grp.submission}: {r['ranks']} rank(s) x {r['threads']} thread(s)"
                      + (f", {r['gpus']} GPU(s)" if r.get("gpus") else "")
                      + f", {grp.time}); logs {cdir / 'logs'}/{grp.slurm_id}_*.out")
        return 0

    def live(self, ids: list[str]) -> tuple[dict[str, SlurmInfo] | None, str | None]:
        try:
            return query(ids), None
        except SlurmUnavailable as e:
            return None, str(e)
