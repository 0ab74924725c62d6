"""Campaign expansion: blocks (crossed axes x zipped groups x explicit cases) -> exclusions ->
repeats -> one validated, resolved scene per job, identified by the hash of that scene."""
from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

from .derived import check_value, derived_numbers
from .errors import CampaignError, one_line
from .spec import Campaign, get_dotted, set_dotted

ID_LEN = 12


@dataclass
class Job:
    id: str                  # first ID_LEN hex digits of hash
    hash: str                # scene_hash(resolved scene)
    label: str
    block: str
    case: dict               # dotted assignments that define this job (block set + axes + case + seed)
    scene: dict              # resolved scene (written to scene.yaml)
    resources: dict
    check: dict = field(default_factory=dict)
    derived: dict = field(default_factory=dict)
    repeat: int | None = None

    def record(self, campaign: str) -> dict:
        """The job.json content (also one entry of the campaign index)."""
        return {"campaign": campaign, "id": self.id, "hash": self.hash, "label": self.label,
                "block": self.block, "scene": self.scene.get("scene"), "case": self.case,
                "repeat": self.repeat, "check": self.check, "derived": self.derived,
                "resources": self.resources, "t_end": get_dotted(self.scene, "time.t_end", None)
                or get_dotted(self.scene, "params.t_default", None)}


@dataclass
class Expansion:
    campaign: Campaign
    jobs: list
    excluded: int = 0
    duplicates: list = field(default_factory=list)   # (label, id of the job it duplicates)

    def checks(self) -> list[tuple[Job, str, float, float | None, bool, float]]:
        """(job, quantity, expected, derived, ok, miss) for every case ``check``."""
        out = []
        for j in self.jobs:
            for q, exp in j.check.items():
                got = j.derived.get(q)
                if got is None:
                    out.append((j, q, exp, None, False, math.inf))
                else:
                    ok, miss = check_value(float(exp), float(got))
                    out.append((j, q, exp, got, ok, miss))
        return out


def config_api():
    """(resolve_scene, scene_hash, ConfigError) from hpc_sphdem.config, looked up at call time."""
    try:
        from hpc_sphdem import config
    except Exception as e:  # pragma: no cover - the package is importable in any real install
        raise CampaignError(f"scene validation unavailable: cannot import hpc_sphdem.config ({e})")
    resolve = getattr(config, "resolve_scene", None)
    hasher = getattr(config, "scene_hash", None)
    err = getattr(config, "ConfigError", None)
    if err is None:
        try:
            from hpc_sphdem.config.schema import ConfigError as err  # noqa: N813
        except Exception:
            err = ValueError
    if resolve is None or hasher is None:
        raise CampaignError("scene validation unavailable: hpc_sphdem.config has no "
                            "resolve_scene/scene_hash yet")
    return resolve, hasher, err


def expand(camp: Campaign) -> Expansion:
    """Every job of the campaign, in a stable order; raises CampaignError on the first bad case."""
    resolve, hasher, config_error = config_api()
    jobs: list[Job] = []
    by_id: dict[str, Job] = {}
    exp = Expansion(campaign=camp, jobs=jobs)
    n_case = 0
    for block in camp.blocks:
        combos = itertools.product(*block.factors) if block.factors else [()]
        for combo in combos:
            assign: dict[str, Any] = dict(block.set)
            check: dict = {}
            res_over: dict = {}
            explicit = None
            for c in combo:
                assign.update(c.assign)
                check.update(c.check)
                res_over.update(c.resources)
                if c.label:
                    explicit = c.label if explicit is None else f"{explicit} {c.label}"
            varying = {k: v for c in combo for k, v in c.assign.items()}
            for r in range(camp.repeats.count):
                n_case += 1
                case = dict(assign)
                if camp.repeats.count > 1:
                    case[camp.repeats.seed_key] = camp.repeats.seeds[r]
                label = explicit or _auto_label(varying) or block.name
                if camp.repeats.count > 1:
                    label += f" seed={camp.repeats.seeds[r]}"
                where = f"case {n_case} ({label}) of block {block.name!r}"
                raw = copy.deepcopy(camp.base)
                for k, v in case.items():
                    set_dotted(raw, k, v, where=where)
                if _excluded(raw, camp.exclude + block.exclude):
                    exp.excluded += 1
                    continue
                try:
                    resolved = resolve(raw)
                    h = str(hasher(resolved))
                except config_error as e:
                    raise CampaignError(f"{where}: {one_line(e)}")
                except CampaignError:
                    raise
                except Exception as e:
                    raise CampaignError(f"{where}: scene validation failed ({type(e).__name__}: {one_line(e)})")
                jid = h[:ID_LEN]
                if jid in by_id:
                    if by_id[jid].hash != h:
                        raise CampaignError(f"{where}: job id {jid} collides with {by_id[jid].label!r}")
                    exp.duplicates.append((label, jid))
                    continue
                resources = job_resources(camp, raw, resolved, res_over, where)
                job = Job(id=jid, hash=h, label=label, block=block.name, case=_jsonable(case),
                          scene=_jsonable(resolved), resources=resources, check=check,
                          derived=derived_numbers(resolved),
                          repeat=r if camp.repeats.count > 1 else None)
                by_id[jid] = job
                jobs.append(job)
    return exp


def job_resources(camp: Campaign, raw: dict, resolved: dict, override: dict, where: str) -> dict:
    res = dict(camp.resources)
    for match, values in camp.rules:
        if _matches(raw, match):
            res.update(values)
    res.update(override)
    if res.get("threads") is None:
        t = get_dotted(resolved, "backend.threads", None)
        res["threads"] = t if isinstance(t, int) and not isinstance(t, bool) and t >= 1 else 1
    if res["nodes"] > res["ranks"]:
        raise CampaignError(f"{where}: resources.nodes ({res['nodes']}) exceeds resources.ranks ({res['ranks']})")
    return res


def _auto_label(assign: dict) -> str:
    parts = []
    for k, v in assign.items():
        name = k[len("params."):] if k.startswith("params.") else k
        parts.append(f"{name}={_fmt(v)}")
    return " ".join(parts)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (dict, list)):
        return str(v).replace(" ", "")
    return str(v)


def _excluded(raw: dict, excludes: tuple) -> bool:
    return any(_matches(raw, e) for e in excludes)


def _matches(raw: dict, pattern: dict) -> bool:
    missing = object()
    for k, want in pattern.items():
        have = get_dotted(raw, k, missing)
        if have is missing:
            return False
        options = want if isinstance(want, list) and not isinstance(have, list) else [want]
        if not any(_equal(have, w) for w in options):
            return False
    return True


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15)
    return a == b


def _jsonable(x: Any) -> Any:
    """Plain JSON/YAML data (tuples -> lists, numpy scalars -> Python numbers)."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if x is None or isinstance(x, (str, bool, int, float)):
        return x
    item = getattr(x, "item", None)
    if callable(item):
        return _jsonable(item())
    return str(x)
