"""Which jobs ``campaign submit`` / ``resubmit`` hand to the executor (:mod:`.executors`): the
``--ids`` check, the eligible jobs, and the states a dry run judges them by (read, not written)."""
from __future__ import annotations

from pathlib import Path

from . import jobs as J
from . import states as S
from .errors import CampaignError


def views_without_writing(cdir: Path, records: list[dict]) -> list[S.View]:
    out = []
    for rec in records:
        jdir = cdir / rec["id"]
        st = J.read_state(jdir) if jdir.is_dir() else J.new_state()
        rs = J.read_status(jdir) if jdir.is_dir() else None
        state = S.DONE if (rs or {}).get("state") == S.DONE else st.get("state", S.PENDING)
        out.append(S.View(id=rec["id"], label=rec.get("label", ""), state=state,
                          reason=st.get("reason"), attempts=int(st.get("attempts") or 0),
                          where=st.get("slurm_job_id"), step=None, t=None, t_end=rec.get("t_end"),
                          wall_s=None, resumable=bool(st.get("resumable", True))))
    return out


def check_ids(records: list[dict], ids: list[str] | None, campaign: str) -> None:
    """Every ``--ids`` entry names (a prefix of) a job id of the campaign: an unknown id is bad
    input, not "nothing to submit"."""
    for i in ids or []:
        if not i or not any(rec["id"].startswith(i) for rec in records):
            raise CampaignError(f"--ids {i!r}: no job of campaign {campaign} has this id "
                                f"(see `campaign status --all` for the ids)")


def eligible(records: list[dict], views: list[S.View], resubmit: bool, force: bool,
             ids: list[str] | None) -> list[dict]:
    chosen = []
    for rec, v in zip(records, views):
        if ids and not any(rec["id"].startswith(i) for i in ids):
            continue
        if resubmit:
            ok = v.state in (S.FAILED, S.TIMEOUT) and (v.resumable or force)
        else:
            ok = v.state == S.PENDING
        if ok:
            chosen.append(rec)
    return chosen
