"""Job folders and the campaign index on disk.

``<root>/<campaign>/index.json``           the jobs of the campaign in expansion order
``<root>/<campaign>/<job-id>/scene.yaml``  the resolved scene (input of ``hpc-sphdem run``)
``<root>/<campaign>/<job-id>/job.json``    campaign, case, resources, hash
``<root>/<campaign>/<job-id>/state.json``  the campaign's view (see :mod:`.states`)
``<root>/<campaign>/<job-id>/status.json`` written by the run itself (state, reason, step, t, wall_s)

Files are written atomically (temporary name + rename) and only when their bytes change, so
expanding twice changes nothing, not even a modification time.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import yaml

from .errors import CampaignError
from .matrix import Expansion

INDEX = "index.json"
STATE = "state.json"
STATUS = "status.json"
JOB = "job.json"
SCENE = "scene.yaml"
RUN_H5 = "run.h5"
CHECKPOINT = "checkpoint.h5"


def default_root() -> Path:
    return Path(os.environ.get("HPC_SPHDEM_JOBS_ROOT", "jobs"))


def campaign_dir(root: Path | str, name: str) -> Path:
    return Path(root).absolute() / name


# -------------------------------------------------------------------------------------------- files
def write_if_changed(path: Path, text: str) -> bool:
    """Atomically write ``text`` unless the file already holds exactly it; True if written."""
    data = text.encode()
    try:
        if path.read_bytes() == data:
            return False
    except FileNotFoundError:
        pass
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return True


def dump_json(obj: Any) -> str:
    return json.dumps(obj, indent=1, sort_keys=True, allow_nan=True) + "\n"


def read_json(path: Path) -> dict | None:
    try:
        with open(path) as f:
            obj = json.load(f)
        return obj if isinstance(obj, dict) else None
    except (FileNotFoundError, NotADirectoryError):
        return None
    except (json.JSONDecodeError, OSError, UnicodeDecodeError):
        return None


def scene_text(job_id: str, label: str, scene: dict) -> str:
    head = f"# job {job_id}: {label}\n# resolved scene written by `hpc-sphdem campaign expand`\n"
    return head + yaml.safe_dump(scene, sort_keys=False, default_flow_style=False, width=100)


@dataclass
class Materialised:
    root: Path
    new: list = field(default_factory=list)
    updated: list = field(default_factory=list)
    unchanged: list = field(default_factory=list)
    kept: list = field(default_factory=list)        # started jobs whose input would change
    stale: list = field(default_factory=list)       # folders of ids not in this expansion


def materialise(exp: Expansion, root: Path | str) -> Materialised:
    """Write the job folders and the index (idempotent)."""
    name = exp.campaign.name
    cdir = campaign_dir(root, name)
    out = Materialised(root=cdir)
    try:
        cdir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CampaignError(f"jobs root: cannot create {cdir} ({e.strerror or e})")
    for job in exp.jobs:
        jdir = cdir / job.id
        existed = jdir.is_dir()
        jdir.mkdir(exist_ok=True)
        changed = False
        started = existed and (jdir / STATE).exists() and \
            (read_json(jdir / STATE) or {}).get("attempts", 0) > 0
        scene = scene_text(job.id, job.label, job.scene)
        if started and (jdir / SCENE).exists() and (jdir / SCENE).read_text() != scene:
            out.kept.append(job.id)
        else:
            changed |= write_if_changed(jdir / SCENE, scene)
        changed |= write_if_changed(jdir / JOB, dump_json(job.record(name)))
        if not (jdir / STATE).exists():
            write_if_changed(jdir / STATE, dump_json(new_state()))
            changed = True
        (out.unchanged if not changed else out.updated if existed else out.new).append(job.id)
    index = {"campaign": name, "description": exp.campaign.description,
             "source": str(exp.campaign.source) if exp.campaign.source else None,
             "jobs": [j.record(name) for j in exp.jobs]}
    write_if_changed(cdir / INDEX, dump_json(index))
    ids = {j.id for j in exp.jobs}
    for d in sorted(cdir.iterdir()):
        if d.is_dir() and (d / JOB).exists() and d.name not in ids:
            out.stale.append(d.name)
    return out


def load_index(root: Path | str, name: str) -> dict:
    cdir = campaign_dir(root, name)
    idx = read_json(cdir / INDEX)
    if idx is None:
        raise CampaignError(f"{cdir / INDEX}: no campaign index; run `hpc-sphdem campaign expand` first")
    return idx


# -------------------------------------------------------------------------------------------- state
def new_state() -> dict:
    return {"state": "pending", "reason": None, "resumable": True, "attempts": 0,
            "submission": None, "slurm_job_id": None, "launch": None, "history": []}


@contextlib.contextmanager
def locked(jdir: Path) -> Iterator[None]:
    """Serialise read-modify-write of state.json between the submit host, array tasks and the
    local executor (flock on a sibling lock file)."""
    with open(jdir / ".state.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def read_state(jdir: Path) -> dict:
    st = read_json(jdir / STATE)
    base = new_state()
    if st is None:
        return base
    base.update(st)
    return base


def update_state(jdir: Path, fn: Callable[[dict], dict | None]) -> dict:
    """Apply ``fn`` to the current state under the lock; write only if the result differs."""
    with locked(jdir):
        cur = read_state(jdir)
        new = fn(dict(cur))
        if new is None:
            return cur
        if new != cur:
            new["updated"] = time.time()
            write_if_changed(jdir / STATE, dump_json(new))
        return new


def read_status(jdir: Path) -> dict | None:
    """The run's own status.json, or None if the run never wrote one."""
    return read_json(jdir / STATUS)


def hostname() -> str:
    return socket.gethostname()
