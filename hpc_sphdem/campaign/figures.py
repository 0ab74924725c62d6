"""The paper's figures (Sec. IV) from aggregated records, as PNG.

Error bars are the 95 % intervals of the summary (diagnostics/stats.py: the series' own
correlation time); a mean whose series is too short for its correlation time is drawn hollow with
± its series' standard deviation. Profile layers that never held a phase are gaps (NaN).

Each figure picks the records it needs generically (e.g. "disks, varying phi, at the
(Re_p, rho_s/rho_f) that has the most phi values"), so any campaign of couette_suspension jobs
gets every figure; a figure whose quantities are absent from all jobs is skipped with a reason.
"""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


class Skip(Exception):
    pass


def _v(r, k, default=math.nan):
    x = r.row.get(k)
    return default if x is None else x


def shape_of(r) -> str:
    s = str(r.row.get("shape") or "disk")
    if s == "ellipse":
        return f"ellipse AR={_v(r, 'AR'):g}"
    if s == "sunflower":
        return f"sunflower CV={_v(r, 'CV'):g}"
    return s


def is_disk(r) -> bool:
    return str(r.row.get("shape") or "disk") == "disk"


def phi_of(r) -> float:
    x = r.row.get("phi_realised")
    return float(x) if x is not None and np.isfinite(x) else float(_v(r, "phi_nominal"))


def _need(recs, *keys) -> list:
    have = [r for r in recs if all(r.row.get(k) is not None and
                                   not (isinstance(r.row.get(k), float) and math.isnan(r.row[k]))
                                   for k in keys)]
    if not have:
        raise Skip(f"no finished job has {', '.join(keys)}")
    return have


def _select(recs, vary: Callable, fixed: Callable) -> list:
    """Records sharing the value of ``fixed`` that has the most distinct ``vary`` values."""
    groups: dict = {}
    for r in recs:
        groups.setdefault(fixed(r), []).append(r)
    best = max(groups.values(), key=lambda g: (len({vary(r) for r in g}), len(g)))
    return sorted(best, key=lambda r: vary(r))


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def error_of(r, q) -> tuple[float, bool]:
    """(error bar of quantity q, whether its series is too short): the 95 % interval, else (a
    short series, or a summary without intervals) the standard error."""
    short = bool(r.row.get(f"{q}_short"))
    ci = _v(r, f"{q}_ci95")
    e = ci if (not short and ci is not None and np.isfinite(ci)) else _v(r, f"{q}_sem")
    return float(e) if e is not None and np.isfinite(e) else 0.0, short


def _errbar(ax, x, rs, q, label, **kw):
    """Means of q over records rs at abscissae x with their error bars; short series hollow."""
    order = np.argsort(x)
    x = np.asarray(x, dtype=float)[order]
    rs = [rs[i] for i in order]
    y = np.array([_v(r, f"{q}_mean") for r in rs], dtype=float)
    e, short = (np.array(v) for v in zip(*[error_of(r, q) for r in rs]))
    line = ax.errorbar(x, y, yerr=e, marker="o", capsize=3, label=label, **kw)
    if short.any():
        ax.plot(x[short], y[short], "o", mfc="white", mec=line[0].get_color(), zorder=5)


BARS = "bars: 95 % intervals from each series' correlation time; hollow: series too short"


def _grouped(rs, key):
    """{key(r): [rows]} of the rows, in their order within each group."""
    series: dict = {}
    for r in rs:
        series.setdefault(key(r), []).append(r)
    return series


def _finish(fig, ax, xlabel, ylabel, title, legend_size=7):
    """Axis labels, title, legend and the error bars' note of a one-panel figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=legend_size)
    fig.text(0.01, 0.005, BARS, fontsize=5.5)


# --------------------------------------------------------------------------------------- figures
def _same_case(r):
    return (_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio"), shape_of(r))


def _r3(x):
    return round(float(x), 3)


def fig14(recs, path):
    """Wall and bulk mu_r against the resolution (at the cell with the most resolutions) and
    against the cell (L = 2H, at the resolution with the most cells), for one case."""
    rs = _need(recs, "D_over_dp", "L_over_R", "mu_r_wall_mean")
    by_res = _select(rs, lambda r: _r3(_v(r, "D_over_dp")),
                     lambda r: (_same_case(r), _r3(_v(r, "L_over_R"))))
    by_cell = _select(rs, lambda r: _r3(_v(r, "L_over_R")),
                      lambda r: (_same_case(r), _r3(_v(r, "D_over_dp"))))
    n_res = len({_r3(_v(r, "D_over_dp")) for r in by_res})
    n_cell = len({_r3(_v(r, "L_over_R")) for r in by_cell})
    if max(n_res, n_cell) < 2:
        raise Skip("no two finished jobs of one case differ only in resolution or cell")
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, group, key, xlabel, fixed in (
            (axes[0], by_res, "D_over_dp", "grain diameter / particle spacing D/dp",
             f"L = {_v(by_res[0], 'L_over_R'):.3g} R"),
            (axes[1], by_cell, "L_over_R", "cell length L/R (L = 2H)",
             f"D/dp = {_v(by_cell[0], 'D_over_dp'):.3g}")):
        x = [_v(r, key) for r in group]
        for q, label, colour in (("mu_r_wall", "wall", "C0"), ("mu_r_bulk", "bulk", "C1")):
            if all(r.row.get(f"{q}_mean") is not None for r in group):
                _errbar(ax, x, group, q, label, color=colour)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("relative viscosity μr")
        ax.set_title(fixed if len(set(x)) > 1 else f"{fixed}: one value only", fontsize=9)
        ax.legend(fontsize=7)
    phi, re_p, rho, shape = _same_case(by_res[0])
    fig.suptitle(f"Convergence (cf. Fig. 14): φ={100 * phi:.0f}%, Re_p={re_p:g}, ρs/ρf={rho:g}, "
                 f"{shape}", fontsize=10)
    fig.text(0.01, 0.005, BARS, fontsize=5.5)
    return _save(fig, path)


def fig15(recs, path):
    rs = _need([r for r in recs if is_disk(r)] or recs, "gamma_dot", "mu_r_wall_mean")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    series = _grouped(rs, lambda r: (_v(r, "phi_nominal"), _v(r, "density_ratio")))
    for (phi, rho), g in sorted(series.items()):
        _errbar(ax, [_v(r, "gamma_dot") for r in g], g, "mu_r_wall", f"φ={100 * phi:.0f}%, ρs/ρf={rho:g}")
    _finish(fig, ax, "shear rate γ̇ [1/s]", "relative viscosity μr", "Flow curves (cf. Fig. 15)")
    return _save(fig, path)


def fig16(recs, path):
    rs = _need(recs, "mu_r_wall_mean")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    series = _grouped(rs, lambda r: (shape_of(r), _v(r, "Re_p"), _v(r, "density_ratio")))
    for (shape, re, rho), g in sorted(series.items(), key=lambda kv: str(kv[0])):
        _errbar(ax, [phi_of(r) for r in g], g, "mu_r_wall", f"{shape}, Re_p={re:g}, ρs/ρf={rho:g}",
                linestyle="-" if shape == "disk" else "none")
    _finish(fig, ax, "solid fraction φ (realised)", "relative viscosity μr",
            "μr against φ (cf. Fig. 16)", legend_size=6)
    return _save(fig, path)


AGREE_STYLE = {"yes": ("tab:green", "agree"), "no": ("tab:red", "disagree")}


def fig17(recs, path):
    rs = _need(recs, "mu_r_wall_mean", "mu_r_bulk_mean")
    fig, ax = plt.subplots(figsize=(4.8, 4.3))
    w = np.array([_v(r, "mu_r_wall_mean") for r in rs])
    b = np.array([_v(r, "mu_r_bulk_mean") for r in rs])
    counts = Counter()
    for r, wi, bi in zip(rs, w, b):
        verdict = str(r.row.get("mu_r_wall_bulk_agree") or "undetermined")
        key = verdict if verdict in AGREE_STYLE else "undetermined"
        counts[key] += 1
        color, name = AGREE_STYLE.get(key, ("tab:gray", "undetermined (series too short)"))
        (ew, sw), (eb, sb) = error_of(r, "mu_r_wall"), error_of(r, "mu_r_bulk")
        ax.errorbar([wi], [bi], xerr=[ew], yerr=[eb], fmt="o", capsize=3, color=color,
                    mfc="white" if (sw or sb) else color, label=name if counts[key] == 1 else None)
    lo, hi = float(np.nanmin([w.min(), b.min()])), float(np.nanmax([w.max(), b.max()]))
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="1:1")
    ax.set_xlabel("μr from the wall stress (Eq. 19)")
    ax.set_ylabel("μr from the bulk stress (Eq. 20)")
    ax.set_title(f"Wall against bulk (cf. Fig. 17), combined 95 % intervals:\n{counts['yes']} agree, "
                 f"{counts['no']} disagree, {counts['undetermined']} undetermined", fontsize=9)
    ax.legend(fontsize=7)
    fig.text(0.01, 0.005, BARS, fontsize=5.5)
    return _save(fig, path)


STRESS = (("stress_fluid", "fluid viscous"), ("stress_hydro", "grain hydrodynamic"),
          ("stress_contact", "inter-grain collision"),
          ("stress_reynolds_grain", "Reynolds (grains)"), ("stress_reynolds_fluid", "Reynolds (fluid)"))


def _stacked(recs, labels, path, title):
    fig, ax = plt.subplots(figsize=(max(5.0, 0.55 * len(recs) + 2) + 1.6, 4))
    x = np.arange(len(recs))
    bottom = np.zeros(len(recs))
    for key, name in STRESS:
        vals = np.array([_v(r, f"{key}_mean", 0.0) for r in recs], dtype=float)
        vals = np.nan_to_num(vals)
        ax.bar(x, vals, bottom=bottom, label=name)
        bottom += vals
    mu = [_v(r, "mu_r_wall_mean") for r in recs]
    ax.plot(x, mu, "k_", markersize=18, label="μr (wall)")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("contribution to μr")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, path)


def fig18(recs, path):
    rs = _need([r for r in recs if is_disk(r)] or recs, "stress_fluid_mean")
    rho = Counter(_v(r, "density_ratio") for r in rs).most_common(1)[0][0]
    rs = sorted([r for r in rs if _v(r, "density_ratio") == rho],
                key=lambda r: (_v(r, "Re_p"), _v(r, "phi_nominal")))
    return _stacked(rs, [f"Re={_v(r, 'Re_p'):g} φ={100 * _v(r, 'phi_nominal'):.0f}%" for r in rs],
                    path, f"Stress contributions, disks, ρs/ρf={rho:g} (cf. Fig. 18)")


def fig19(recs, path):
    rs = _need([r for r in recs if is_disk(r)] or recs, "stress_fluid_mean")
    multi = {p for p in {_v(r, "phi_nominal") for r in rs}
             if len({_v(r, "density_ratio") for r in rs if _v(r, "phi_nominal") == p}) > 1}
    if multi:
        rs = [r for r in rs if _v(r, "phi_nominal") in multi]
    rs = sorted(rs, key=lambda r: (_v(r, "phi_nominal"), _v(r, "density_ratio"), _v(r, "Re_p")))
    return _stacked(rs, [f"φ={100 * _v(r, 'phi_nominal'):.0f}% ρ={_v(r, 'density_ratio'):g} "
                         f"Re={_v(r, 'Re_p'):g}" for r in rs],
                    path, "Stress contributions by density ratio (cf. Fig. 19)")


def fig20(recs, path):
    rs = _need(recs, "stress_fluid_mean")
    shaped = [r for r in rs if not is_disk(r)]
    if shaped:
        keys = {(_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio")) for r in shaped}
        rs = [r for r in rs if (_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio")) in keys]
    order = {"disk": 0, "ellipse": 1, "sunflower": 2}
    rs = sorted(rs, key=lambda r: (_v(r, "Re_p"), order.get(str(r.row.get("shape") or "disk"), 3),
                                   -float(_v(r, "AR", 1.0) if not math.isnan(_v(r, "AR", 1.0)) else 1.0),
                                   -float(_v(r, "CV", 1.0) if not math.isnan(_v(r, "CV", 1.0)) else 1.0)))
    return _stacked(rs, [f"{shape_of(r)} Re={_v(r, 'Re_p'):g}" for r in rs], path,
                    "Stress contributions by grain shape (cf. Fig. 20)")


def _profiles(ax, rs, key, label):
    for r in rs:
        z, y = r.profiles.get("z"), r.profiles.get(key)
        if z is None or y is None or len(z) != len(y):
            continue
        ax.plot(z, y, lw=1, label=label(r))
    ax.set_xlabel("z / H")


def _with_profile(recs, key):
    rs = [r for r in recs if "z" in r.profiles and key in r.profiles]
    if not rs:
        raise Skip(f"no finished job has /diagnostics/profiles/{key}")
    return rs


def _concentration_figure(rs, label_of, title, path):
    """One panel of solid-fraction profiles, one line per row (Figs. 21-23)."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    _profiles(ax, rs, "phi", label_of)
    ax.set_ylabel("local solid fraction")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig21(recs, path):
    rs = _with_profile([r for r in recs if is_disk(r)] or recs, "phi")
    rs = _select(rs, lambda r: _v(r, "phi_nominal"), lambda r: (_v(r, "Re_p"), _v(r, "density_ratio")))
    return _concentration_figure(rs, lambda r: f"φ={100 * _v(r, 'phi_nominal'):.0f}%",
                                 f"Concentration profiles, Re_p={_v(rs[0], 'Re_p'):g}, "
                                 f"ρs/ρf={_v(rs[0], 'density_ratio'):g} (cf. Fig. 21)", path)


def fig22(recs, path):
    rs = _with_profile([r for r in recs if is_disk(r)] or recs, "phi")
    rs = _select(rs, lambda r: (_v(r, "Re_p"), _v(r, "density_ratio")), lambda r: _v(r, "phi_nominal"))
    return _concentration_figure(
        rs, lambda r: f"Re_p={_v(r, 'Re_p'):g}, ρs/ρf={_v(r, 'density_ratio'):g}",
        f"Concentration profiles, φ={100 * _v(rs[0], 'phi_nominal'):.0f}% (cf. Fig. 22)", path)


def fig23(recs, path):
    rs = _with_profile(recs, "phi")
    rs = _select(rs, shape_of, lambda r: (_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio")))
    return _concentration_figure(rs, shape_of,
                                 f"Concentration by grain shape, φ={100 * _v(rs[0], 'phi_nominal'):.0f}%, "
                                 f"Re_p={_v(rs[0], 'Re_p'):g} (cf. Fig. 23)", path)


def fig24(recs, path):
    rs = _with_profile(recs, "u_fluid")
    disks = [r for r in rs if is_disk(r)] or rs
    a = _select(disks, lambda r: (_v(r, "phi_nominal"), _v(r, "Re_p")), lambda r: _v(r, "density_ratio"))
    b = _select(rs, shape_of, lambda r: (_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio")))
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, sel, lab, title in ((axes[0], a, lambda r: f"φ={100 * _v(r, 'phi_nominal'):.0f}% "
                                                      f"Re={_v(r, 'Re_p'):g}", "(a) φ and Re_p"),
                                (axes[1], b, shape_of, "(b) grain shape")):
        _profiles(ax, sel, "u_fluid", lab)
        ax.plot([0, 1], [0, 1], "k--", lw=0.7, label="1:1")
        ax.set_ylabel("u / Uw (fluid)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6)
    fig.suptitle("Velocity profiles (cf. Fig. 24)", fontsize=10)
    return _save(fig, path)


def _with_pair(recs):
    rs = [r for r in recs if "theta_deg" in r.pair and "g" in r.pair]
    if not rs:
        raise Skip("no finished job has /diagnostics/pair/theta_deg and g")
    return rs


def _pair_panel(ax, rs, label):
    for r in rs:
        th, g = r.pair["theta_deg"], r.pair["g"]
        if len(th) != len(g):
            continue
        edges = r.pair.get("r_edges")
        extra = f" (r_min={edges[0]:.2f}R)" if edges is not None and len(edges) else ""
        line, = ax.plot(th, g, lw=1, label=label(r) + extra)
        gc = r.pair.get("g_contact")
        if gc is not None and len(gc) == len(th):
            ax.plot(th, gc, lw=0.8, ls="--", color=line.get_color())
    first = "dashed: contact shell r_min < r < 2R"
    ax.set_xlabel("θ [deg]")
    ax.set_ylabel("g(r, θ), 2R < r < 2.1R")
    ax.set_xlim(0, 180)
    ax.axhline(1.0, color="k", lw=0.5, ls=":")
    ax.legend(fontsize=6, title=first, title_fontsize=6)


def fig25(recs, path):
    rs = _with_pair([r for r in recs if is_disk(r)] or recs)
    phis = sorted({_v(r, "phi_nominal") for r in rs})[:4]
    fig, axes = plt.subplots(1, len(phis), figsize=(4 * len(phis), 3.6), squeeze=False)
    for ax, p in zip(axes[0], phis):
        sel = sorted([r for r in rs if _v(r, "phi_nominal") == p],
                     key=lambda r: (_v(r, "density_ratio"), _v(r, "Re_p")))
        _pair_panel(ax, sel, lambda r: f"Re={_v(r, 'Re_p'):g} ρ={_v(r, 'density_ratio'):g}")
        ax.set_title(f"φ={100 * p:.0f}%", fontsize=9)
    fig.suptitle("Pair distribution of nearest neighbours (cf. Fig. 25)", fontsize=10)
    return _save(fig, path)


def fig26(recs, path):
    rs = _with_pair(recs)
    rs = _select(rs, shape_of, lambda r: (_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio")))
    fig, ax = plt.subplots(figsize=(5.5, 4))
    _pair_panel(ax, rs, shape_of)
    ax.set_title(f"g(r, θ) by grain shape, φ={100 * _v(rs[0], 'phi_nominal'):.0f}% (cf. Fig. 26)",
                 fontsize=9)
    return _save(fig, path)


def fig27(recs, path):
    rs = _need([r for r in recs if is_disk(r)] or recs, "omega_star_mean")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    series = _grouped(rs, lambda r: (_v(r, "Re_p"), _v(r, "density_ratio")))
    for (re, rho), g in sorted(series.items()):
        _errbar(ax, [phi_of(r) for r in g], g, "omega_star", f"Re_p={re:g}, ρs/ρf={rho:g}")
    _finish(fig, ax, "solid fraction φ (realised)", "Ω* = Ω / γ̇", "Mean grain rotation (cf. Fig. 27)")
    return _save(fig, path)


def fig28(recs, path):
    rs = _need(recs, "omega_star_mean")
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, kind, key, name in ((axes[0], "ellipse", "AR", "aspect ratio AR"),
                                (axes[1], "sunflower", "CV", "convexity CV")):
        sel = [r for r in rs if str(r.row.get("shape") or "disk") in ("disk", kind)]
        series = _grouped(sel, lambda r: (_v(r, "phi_nominal"), _v(r, "Re_p"), _v(r, "density_ratio")))
        with_variants = {k: g for k, g in series.items() if any(not is_disk(r) for r in g)}
        for (p, re, rho), g in sorted((with_variants or series).items()):
            x = [1.0 if is_disk(r) else _v(r, key) for r in g]
            _errbar(ax, x, g, "omega_star", f"φ={100 * p:.0f}% Re={re:g} ρ={rho:g}")
        ax.set_xlabel(f"{name} (disk = 1)")
        ax.set_ylabel("Ω*")
        ax.legend(fontsize=6)
    fig.suptitle("Grain rotation against shape (cf. Fig. 28)", fontsize=10)
    fig.text(0.01, 0.005, BARS, fontsize=5.5)
    return _save(fig, path)


FIGURES = (
    ("fig14_convergence.png", "Fig. 14: μr against resolution and cell size", fig14),
    ("fig15_flow_curves.png", "Fig. 15: flow curves μr vs γ̇", fig15),
    ("fig16_mu_vs_phi.png", "Fig. 16: μr vs φ", fig16),
    ("fig17_wall_vs_bulk.png", "Fig. 17: μr from wall and bulk stress", fig17),
    ("fig18_stress_contributions.png", "Fig. 18: stress contributions (disks)", fig18),
    ("fig19_stress_by_density.png", "Fig. 19: stress contributions by density ratio", fig19),
    ("fig20_stress_by_shape.png", "Fig. 20: stress contributions by grain shape", fig20),
    ("fig21_phi_profiles_by_phi.png", "Fig. 21: concentration profiles by φ", fig21),
    ("fig22_phi_profiles_by_inertia.png", "Fig. 22: concentration profiles by Re_p and ρs/ρf", fig22),
    ("fig23_phi_profiles_by_shape.png", "Fig. 23: concentration profiles by grain shape", fig23),
    ("fig24_velocity_profiles.png", "Fig. 24: velocity profiles", fig24),
    ("fig25_pair_distribution.png", "Fig. 25: pair distribution g(r, θ)", fig25),
    ("fig26_pair_by_shape.png", "Fig. 26: g(r, θ) by grain shape", fig26),
    ("fig27_omega_vs_phi.png", "Fig. 27: Ω* vs φ", fig27),
    ("fig28_omega_vs_shape.png", "Fig. 28: Ω* vs AR and CV", fig28),
)


def make_all(recs, out: Path) -> tuple[list, list]:
    written, skipped = [], []
    for fname, title, fn in FIGURES:
        try:
            fn(recs, out / fname)
            written.append((fname, title))
        except Skip as e:
            skipped.append((fname, str(e)))
            (out / fname).unlink(missing_ok=True)
        except Exception as e:       # a figure must never sink the whole aggregate
            plt.close("all")
            skipped.append((fname, f"failed: {type(e).__name__}: {e}"))
            (out / fname).unlink(missing_ok=True)
    return written, skipped
