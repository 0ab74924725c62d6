"""Aggregation: every finished job's run.h5 -> one summary row (steady-state means, their standard
errors and 95 % intervals from the series' own correlation time, effective sample counts, the
too-short flag, and whether wall and bulk mu_r agree) -> summary.csv, summary.h5, the paper's
figures (PNG), its claims checked against the rows (claims.py: claims.csv, claims.md) and
index.html.

A job contributes exactly one row, keyed by its id (the campaign index has each id once), however
many attempts it took; jobs that are not done are listed as skipped with their state.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from hpc_sphdem.diagnostics.stats import mean_estimate, t_quantile

from . import jobs as J
from . import states as S

QUANTITIES = ("mu_r_wall", "mu_r_bulk", "stress_fluid", "stress_hydro", "stress_contact",
              "stress_reynolds_grain", "stress_reynolds_fluid", "omega_star")
CASE_FIELDS = ("phi_nominal", "phi_realised", "Re_p", "density_ratio", "Ba", "gamma_dot",
               "shape", "AR", "CV", "end_reason")
# next to every mean (diagnostics/stats.py): standard error, 95 % half-width, effective sample
# count, correlation time (strain), 1 if the series is too short for its correlation time
STATS = ("mean", "sem", "ci95", "neff", "tau", "short")
AGREEMENT = ("mu_r_wall_bulk_agree", "mu_r_wall_bulk_z")
PROFILE_KEYS = ("z", "phi", "rho", "fluid_fraction", "u_fluid", "u_grain")
PAIR_KEYS = ("theta_deg", "g", "g_contact", "g_r", "r_edges", "g_r_theta", "counts", "expected")
# the cell in grain radii and the resolution in particles per diameter (what a cell can show)
CELL_FIELDS = ("L_over_R", "H_over_R", "D_over_dp")


@dataclass
class Record:
    """One finished job: its summary row plus the arrays the figures need."""
    row: dict
    profiles: dict = field(default_factory=dict)
    pair: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)


@dataclass
class Report:
    out: Path
    rows: list = field(default_factory=list)
    skipped: list = field(default_factory=list)        # (id, label, state, reason)
    figures: list = field(default_factory=list)        # (file, title)
    figures_skipped: list = field(default_factory=list)  # (name, reason)
    files: list = field(default_factory=list)
    claims: list = field(default_factory=list)         # claims.ClaimResult, the paper's order
    cell_note: str | None = None                        # what cells this small can show
    reduced_study: str = ""                             # link to the reduced study's page


def _py(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode(errors="replace")
    if isinstance(v, np.ndarray):
        if v.shape == ():
            return _py(v[()])
        if v.size == 1:
            return _py(v.reshape(-1)[0])
        return v
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_run(path: Path, rec: dict) -> Record:
    import h5py
    row: dict[str, Any] = {"id": rec["id"], "label": rec.get("label", "")}
    derived = rec.get("derived") or {}
    with h5py.File(path, "r") as f:
        row["scene"] = _py(f.attrs.get("scene", rec.get("scene")))
        row["hash"] = _py(f.attrs.get("hash", rec.get("hash")))
        summ = f.get("diagnostics/summary")
        attrs = {k: _py(v) for k, v in summ.attrs.items()} if summ is not None else {}
        stats = "solver" if summ is not None else None
        for k in CASE_FIELDS:
            v = attrs.get(k)
            if v is None:
                v = derived.get(k)
            if v is None and k == "phi_nominal":
                v = derived.get("phi_nominal")
            row[k] = v
        ts = f.get("timeseries")
        series = {}
        if ts is not None:
            for name in ts:
                try:
                    series[name] = np.asarray(ts[name][...], dtype=float)
                except (TypeError, ValueError):
                    continue
        for q in QUANTITIES:
            vals = {k: attrs.get(f"{q}_{k}") for k in STATS}
            if vals["mean"] is None and q in series and series[q].size >= 4:
                vals = last_half_stats(series[q])
                stats = stats or "timeseries (last half, correlation-time error bars)"
            for k, v in vals.items():
                row[f"{q}_{k}"] = v
        for k in AGREEMENT:
            row[k] = attrs.get(k)
        if row["mu_r_wall_bulk_agree"] is None:
            row["mu_r_wall_bulk_agree"], row["mu_r_wall_bulk_z"] = wall_bulk_agreement(row)
        row["stats"] = stats
        row["profile_samples"] = attrs.get("profile_samples")
        row.update(cell_geometry(f))
        profiles, pair = {}, {}
        g = f.get("diagnostics/profiles")
        if g is not None:
            for k in PROFILE_KEYS:
                if k in g:
                    profiles[k] = np.asarray(g[k][...], dtype=float)
        g = f.get("diagnostics/pair")
        if g is not None:
            for k in PAIR_KEYS:
                if k in g:
                    pair[k] = np.asarray(g[k][...], dtype=float)
    for k, v in (rec.get("check") or {}).items():
        row[f"{k}_expected"] = v
    if derived.get("Ba") is not None:
        row["Ba_campaign"] = derived["Ba"]
    row["repeat"] = rec.get("repeat")
    row.update(run_cost(path.parent / "status.json"))
    return Record(row=row, profiles=profiles, pair=pair,
                  series={k: v for k, v in series.items() if k in ("t", "mu_r_wall", "mu_r_bulk")})


def run_cost(status_path: Path) -> dict:
    """The run's wall seconds and steps from its status.json: the wall seconds of its computed
    path over every attempt (wall_s_run: a resumed run adds the seconds up to the checkpoint it
    resumed from; runs written before that key existed give their last attempt's); None where
    the file does not say."""
    try:
        st = json.loads(Path(status_path).read_text())
    except (OSError, ValueError):
        st = {}
    return {"wall_s": st.get("wall_s_run", st.get("wall_s")), "steps": st.get("step")}


def cell_geometry(f) -> dict:
    """CELL_FIELDS of a run: from its scene info (/info: L, H, R, dp), else from the scene's
    parameters in /config (a run written without /info); None where neither says."""
    info = {k: _py(v) for k, v in f["info"].attrs.items()} if "info" in f else {}
    if all(isinstance(info.get(k), (int, float)) and info[k] > 0 for k in ("L", "H", "R", "dp")):
        return {"L_over_R": info["L"] / info["R"], "H_over_R": info["H"] / info["R"],
                "D_over_dp": 2 * info["R"] / info["dp"]}
    import yaml
    try:
        scene = yaml.safe_load(f["config"].attrs["yaml"]) or {}
    except (KeyError, yaml.YAMLError):
        scene = {}
    params, res = scene.get("params") or {}, scene.get("resolution") or {}
    return {"L_over_R": params.get("L_over_R"), "H_over_R": params.get("H_over_R"),
            # dp given outright needs R to say D/dp: left unknown
            "D_over_dp": res.get("n") if res.get("dp") is None else None}


def last_half_stats(x: np.ndarray) -> dict:
    """The STATS of the last half of a series (a run without a solver summary)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    e = mean_estimate(x[len(x) // 2:])
    return {"mean": e.mean, "sem": e.sem, "ci95": e.half_width(0.95), "neff": e.n_eff,
            "tau": math.nan, "short": int(e.short)}  # tau in samples here, not strain: not quoted


def wall_bulk_agreement(row: dict) -> tuple:
    """('yes' / 'no' / 'undetermined ...', z) for a row whose solver wrote no verdict: the
    difference against the combined standard error, normal quantile (no degrees of freedom known)."""
    w, b = row.get("mu_r_wall_mean"), row.get("mu_r_bulk_mean")
    sw, sb = row.get("mu_r_wall_sem"), row.get("mu_r_bulk_sem")
    if None in (w, b, sw, sb) or row.get("mu_r_wall_short") or row.get("mu_r_bulk_short"):
        return "undetermined (no usable error bar)", math.nan
    s2 = float(sw) ** 2 + float(sb) ** 2
    if not (math.isfinite(s2) and s2 > 0):
        return "undetermined (no usable error bar)", math.nan
    z = (float(w) - float(b)) / math.sqrt(s2)
    return ("yes" if abs(z) <= t_quantile(0.975, math.inf) else "no"), z


def columns(rows: list[dict]) -> list[str]:
    first = ["id", "label", "scene", "hash", *CASE_FIELDS]
    qs = [f"{q}_{s}" for q in QUANTITIES for s in STATS] + list(AGREEMENT)
    rest = sorted({k for r in rows for k in r} - set(first) - set(qs))
    return first + qs + rest


def write_csv(path: Path, rows: list[dict], cols: list[str]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else _csv(r.get(c)) for c in cols])


def _csv(v: Any) -> Any:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan"
    return v


def write_h5(path: Path, rows: list[dict], cols: list[str], campaign: str, skipped: list) -> None:
    import h5py
    tmp = path.with_name(f".{path.name}.tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["campaign"] = campaign
        f.attrs["n_rows"] = len(rows)
        g = f.create_group("summary")
        for c in cols:
            vals = [r.get(c) for r in rows]
            if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in vals):
                g.create_dataset(c, data=np.array([math.nan if v is None else float(v) for v in vals],
                                                  dtype=float))
            else:
                g.create_dataset(c, data=np.array(["" if v is None else str(v) for v in vals],
                                                  dtype=h5py.string_dtype()))
        sk = f.create_group("skipped")
        sk.create_dataset("id", data=np.array([s[0] for s in skipped], dtype=h5py.string_dtype()))
        sk.create_dataset("state", data=np.array([s[2] for s in skipped], dtype=h5py.string_dtype()))
        sk.create_dataset("reason", data=np.array([s[3] or "" for s in skipped], dtype=h5py.string_dtype()))
    tmp.replace(path)


def group_repeats(rows: list[dict]) -> list[dict]:
    """Combine repeats (same case, different seeds): mean of the means, SEM across seeds."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        key = tuple(r.get(k) for k in ("scene", *CASE_FIELDS[:-1]) if k != "phi_realised")
        groups.setdefault(key, []).append(r)
    out = []
    for members in groups.values():
        base = {k: members[0].get(k) for k in ("scene", *CASE_FIELDS[:-1])}
        base["n_repeats"] = len(members)
        base["ids"] = " ".join(m["id"] for m in members)
        for q in QUANTITIES:
            vals = np.array([m.get(f"{q}_mean") for m in members if m.get(f"{q}_mean") is not None],
                            dtype=float)
            if vals.size:
                # independent seeds: the spread of their means is the error bar
                base[f"{q}_mean"] = float(vals.mean())
                if vals.size > 1:
                    base[f"{q}_sem"] = float(vals.std(ddof=1) / math.sqrt(vals.size))
                    base[f"{q}_ci95"] = t_quantile(0.975, vals.size - 1) * base[f"{q}_sem"]
                else:
                    base[f"{q}_sem"] = members[0].get(f"{q}_sem")
                    base[f"{q}_ci95"] = members[0].get(f"{q}_ci95")
                neff = [m.get(f"{q}_neff") for m in members if m.get(f"{q}_neff") is not None]
                base[f"{q}_neff"] = float(sum(neff)) if neff else None
                base[f"{q}_short"] = int(any(m.get(f"{q}_short") for m in members))
        base["mu_r_wall_bulk_agree"], base["mu_r_wall_bulk_z"] = wall_bulk_agreement(base)
        out.append(base)
    return out


def aggregate(cdir: Path, index: dict, out: Path, say: Callable[[str], None] | None = print,
              figures: bool = True) -> Report:
    from . import claims as C
    from . import figures as F
    from . import html as H
    from .executors import executor_for
    say = say or (lambda s: None)
    out.mkdir(parents=True, exist_ok=True)
    rep = Report(out=out)
    records_idx = index["jobs"]
    views, note = S.collect(cdir, records_idx, executor_for("slurm").live)
    recs: list[Record] = []
    seen = set()
    for rec, v in zip(records_idx, views):
        if rec["id"] in seen:      # an index never repeats an id; be defensive anyway
            continue
        seen.add(rec["id"])
        h5 = cdir / rec["id"] / J.RUN_H5
        if v.state != S.DONE:
            rep.skipped.append((rec["id"], rec.get("label", ""), v.state, v.reason))
            continue
        if not h5.exists():
            rep.skipped.append((rec["id"], rec.get("label", ""), "done", "no run.h5"))
            continue
        try:
            recs.append(read_run(h5, rec))
        except Exception as e:   # a damaged file must not stop the aggregate
            rep.skipped.append((rec["id"], rec.get("label", ""), "done",
                                f"unreadable run.h5 ({type(e).__name__}: {e})"))
    rep.rows = [r.row for r in recs]
    cols = columns(rep.rows)
    write_csv(out / "summary.csv", rep.rows, cols)
    write_h5(out / "summary.h5", rep.rows, cols, index.get("campaign", ""), rep.skipped)
    rep.files += [out / "summary.csv", out / "summary.h5"]
    if any(r.get("repeat") is not None for r in rep.rows):
        grouped = group_repeats(rep.rows)
        write_csv(out / "summary_by_case.csv", grouped, columns(grouped))
        rep.files.append(out / "summary_by_case.csv")
    if figures and recs:
        rep.figures, rep.figures_skipped = F.make_all(recs, out)
    elif figures:
        rep.figures_skipped = [("all figures", "no finished job")]
    rep.claims = C.evaluate(recs)
    rep.cell_note = C.small_cell_note(rep.rows, rep.claims)
    rep.reduced_study = C.reduced_study_link(out)
    write_csv(out / "claims.csv", C.as_rows(rep.claims), list(C.COLUMNS))
    (out / "claims.md").write_text(C.markdown(rep.claims, rep.cell_note, rep.reduced_study))
    rep.files += [out / "claims.csv", out / "claims.md"]
    H.write_index(out / "index.html", index.get("campaign", ""), rep, cols, QUANTITIES)
    rep.files.append(out / "index.html")
    say(f"aggregate {index.get('campaign', '')}: {len(rep.rows)} finished job(s) -> {out}"
        + (f"; skipped {len(rep.skipped)} unfinished" if rep.skipped else ""))
    for jid, label, state, reason in rep.skipped:
        say(f"  skipped {jid} ({label}): {state}" + (f" - {reason}" if reason else ""))
    say(f"  wrote summary.csv, summary.h5, claims.csv, claims.md, {len(rep.figures)} figure(s) "
        f"and {out / 'index.html'}")
    for name, reason in rep.figures_skipped:
        say(f"  figure {name} not written: {reason}")
    if note:
        say(f"  note: {note}")
    say(C.table(rep.claims))
    if rep.cell_note:
        say(f"  small cells: see {out / 'index.html'} and {C.REDUCED_STUDY.as_posix()}")
    return rep
