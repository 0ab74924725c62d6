"""Drafting-kissing-tumbling of two settling disks (paper Sec. III E) against Uhlmann (2005).

Disk 0 is the *leading* disk (initially the lower one), disk 1 the *trailing* one; the labels stay
with the disks after they tumble, as in the reference's figures. The events, defined once here and
applied alike to our run and to the digitised reference curves:

* drafting: the centre distance has shrunk to ``DRAFT_FRACTION`` of its initial value (the
  trailing disk catching up in the leading disk's wake);
* kissing: the first time the centre distance is at most ``KISS_FACTOR`` x D (a surface gap of
  5 % of D; on the reference curves this gives 0.169 s, the "about 0.17 s" of the literature);
* tumbling: the first time after kissing that the trailing disk is lower than the leading one
  (the vertical order swaps; 0.280 s on the reference curves);
* peak fall speeds: the largest downward speed of each disk up to ``T_WINDOW`` (the span of the
  reference curves), 18.0 cm/s leading and 19.3 cm/s trailing in the reference.
"""
from __future__ import annotations

import glob
import os

import numpy as np

from hpc_sphdem.validation import Row

SCENE = "dkt"
DESCRIPTION = "two settling disks: drafting, kissing, tumbling (Uhlmann 2005)"
CASES = {"default": {}}

KISS_FACTOR = 1.05
DRAFT_FRACTION = 0.9
T_WINDOW = 0.3
BOX_H_CM = 6.0

# the summary figures quoted with the curves (reference/dkt/README.md), used when the curves
# themselves are not in this checkout
QUOTED = {"t_kiss": 0.17, "t_tumble": 0.28, "v_peak_lead": 18.0, "v_peak_trail": 19.3}


def events(t, xl, yl, xt, yt, vyl, vyt, D, t_window=T_WINDOW):
    """The benchmark's figures from the two disks' histories (any consistent units; speeds
    positive downwards). Events that do not happen are NaN."""
    t = np.asarray(t, float)
    dist = np.hypot(np.asarray(xt) - xl, np.asarray(yt) - yl)
    out = {"t_draft": np.nan, "t_kiss": np.nan, "t_tumble": np.nan, "min_distance_over_D": np.nan,
           "height_at_tumble": np.nan}
    i = np.flatnonzero(dist <= DRAFT_FRACTION * dist[0])
    if len(i):
        out["t_draft"] = float(t[i[0]])
    i = np.flatnonzero(dist <= KISS_FACTOR * D)
    if len(i):
        k = i[0]
        out["t_kiss"] = float(t[k])
        j = np.flatnonzero(np.asarray(yt)[k:] < np.asarray(yl)[k:])
        if len(j):
            out["t_tumble"] = float(t[k + j[0]])
            out["height_at_tumble"] = float(min(yl[k + j[0]], yt[k + j[0]]))
        out["min_distance_over_D"] = float(dist[k:].min() / D)
    w = t <= t_window
    out["v_peak_lead"] = float(np.max(-np.asarray(vyl)[w])) if w.any() else np.nan
    out["v_peak_trail"] = float(np.max(-np.asarray(vyt)[w])) if w.any() else np.nan
    return out


def reference_dir():
    """reference/dkt: $HPC_SPHDEM_REFERENCE, the copy shipped with the package
    (hpc_sphdem/validation/reference, so a clean clone validates on its own), or the shared folder
    next to or inside the repository; None when absent."""
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    packaged = os.path.join(os.path.dirname(os.path.abspath(__file__)), "reference")
    for base in (os.environ.get("HPC_SPHDEM_REFERENCE"), packaged,
                 os.path.join(here, "shared", "reference"),
                 os.path.join(os.path.dirname(here), "shared", "reference")):
        if base and glob.glob(os.path.join(base, "dkt", "Uhlmann2005-fig6a-*.csv")):
            return os.path.join(base, "dkt")
    return None


def reference_curves():
    """{(fig, 'leading'|'trailing'): (t [s], value)} sorted in time, or {} without the files."""
    d = reference_dir()
    out = {}
    if d is None:
        return out
    for fig in ("fig6a", "fig6b", "fig7a"):
        for who in ("leading", "trailing"):
            path = os.path.join(d, f"Uhlmann2005-{fig}-{who}-particle.csv")
            if os.path.exists(path):
                a = np.loadtxt(path)
                a = a[np.argsort(a[:, 0])]
                out[(fig, who)] = (a[:, 0], a[:, 1])
    return out


def reference_events(curves=None, D_cm=0.25):
    """The events of the reference, by the same definitions (digitised curves resampled on one
    time grid; depths from the top and lateral positions in cm, speeds in cm/s)."""
    curves = reference_curves() if curves is None else curves
    need = [(f, w) for f in ("fig6a", "fig6b", "fig7a") for w in ("leading", "trailing")]
    if not all(k in curves for k in need):
        return dict(QUOTED), "quoted in reference/dkt/README.md (curves not found)"
    t0 = max(curves[k][0][0] for k in need)
    t1 = min(curves[k][0][-1] for k in need)
    t = np.linspace(t0, t1, 4001)
    at = {k: np.interp(t, *curves[k]) for k in need}
    ev = events(t, at[("fig7a", "leading")], BOX_H_CM - at[("fig6a", "leading")],
                at[("fig7a", "trailing")], BOX_H_CM - at[("fig6a", "trailing")],
                -at[("fig6b", "leading")], -at[("fig6b", "trailing")], D_cm)
    # the peaks come from the full velocity curves (finer than the common grid)
    ev["v_peak_lead"] = float(curves[("fig6b", "leading")][1].max())
    ev["v_peak_trail"] = float(curves[("fig6b", "trailing")][1].max())
    return ev, "Uhlmann (2005) curves, same event definitions"


def measured(run):
    ts = run.timeseries()
    info = run.info
    D = float(info["D"])
    ev = events(ts["t"], ts["grain_x"], ts["grain_y"], ts["grain1_x"], ts["grain1_y"],
                ts["grain_vy"], ts["grain1_vy"], D)
    ev["v_peak_lead"] *= 100.0  # cm/s, as the reference
    ev["v_peak_trail"] *= 100.0
    return ev


def evaluate(runs, full):
    run = runs["default"]
    ev = measured(run)
    ref, note = reference_events()
    info = run.info
    D = float(info["D"])
    res = f"D/dp = {float(info['D_over_dp']):.3g}"
    # A pair started on one vertical line stays on it (mirror symmetry, kept to round-off), so
    # its drafting and kissing are deterministic and it never tumbles. The CI variant (D/dp = 8)
    # runs that pair: at D/8 the tumble of an offset pair is set by the discretisation's noise,
    # not by the offset (the same physics with three seeds of D/250 gave a tumble at +8.9 %, a
    # run stopped by a fluid particle in the kiss, and no kiss at all), so it is checked at full
    # size only. Kiss +8.0 %, peaks +0.4 / +2.6 % (2026-12-21): 15 % bounds.
    symmetric = abs(float(info["x_trail0"]) - float(info["x_lead0"])) < 1e-12 * D
    tol_t, tol_v = (0.10, 0.15) if full else (0.15, 0.15)
    if symmetric:
        order = all(np.isfinite([ev["t_draft"], ev["t_kiss"]])) and ev["t_draft"] < ev["t_kiss"]
        rows = [Row(SCENE, "default", "draft < kiss", 1, float(order), 0, kind="bool",
                    note=f"t_draft={ev['t_draft']:.4g} t_kiss={ev['t_kiss']:.4g} s"),
                Row(SCENE, "default", "largest sideways drift / D", 0.0, lateral_drift(run) / D,
                    1e-5, kind="abs", note="a pair on one vertical line stays on it")]
    else:
        # a swap forced by the floor (the pair landing side by side) is no tumbling: the lower
        # disk must still be more than a diameter above the floor when the order swaps
        order = all(np.isfinite([ev["t_draft"], ev["t_kiss"], ev["t_tumble"]])) and \
            ev["t_draft"] < ev["t_kiss"] < ev["t_tumble"] and ev["height_at_tumble"] > 1.5 * D
        rows = [Row(SCENE, "default", "draft < kiss < tumble", 1, float(order), 0, kind="bool",
                    note=f"t_draft={ev['t_draft']:.4g} t_kiss={ev['t_kiss']:.4g} "
                         f"t_tumble={ev['t_tumble']:.4g} s, lower centre "
                         f"{ev['height_at_tumble'] / D:.3g} D above the floor then")]
    rows.append(Row(SCENE, "default", "t_kiss [s]", ref["t_kiss"], ev["t_kiss"], tol_t,
                    note=f"distance <= {KISS_FACTOR} D; {res}; ref: {note}"))
    if not symmetric:
        rows.append(Row(SCENE, "default", "t_tumble [s]", ref["t_tumble"], ev["t_tumble"], tol_t,
                        note=f"vertical order swaps; {res}"))
    rows += [Row(SCENE, "default", "peak fall speed leading [cm/s]", ref["v_peak_lead"],
                 ev["v_peak_lead"], tol_v, note=f"t <= {T_WINDOW} s; {res}"),
             Row(SCENE, "default", "peak fall speed trailing [cm/s]", ref["v_peak_trail"],
                 ev["v_peak_trail"], tol_v, note=f"t <= {T_WINDOW} s; {res}")]
    # the CI variant saves a third of its steps with c0 = 10 x the disks' speed (not the fluid's)
    rows.append(mach_row(SCENE, run, 0.12 if full else 0.2))
    return rows


def lateral_drift(run):
    """The largest sideways move of either disk from where it started [m]."""
    ts = run.timeseries()
    return max(float(np.max(np.abs(ts[k] - ts[k][0]))) for k in ("grain_x", "grain1_x"))


def mach_row(scene, run, tolerance):
    """Weak compressibility holds only while the fluid stays well below Mach 1 of the c0 in use
    (c0 comes from the scene's expected speed: this checks the guess against the run)."""
    c0 = float(run.info["c0"])
    mach = float(np.max(run.timeseries()["v_max"])) / c0
    return Row(scene, "default", "largest fluid Mach number", 0.0, mach, tolerance, kind="abs",
               note=f"c0 = {c0:.3g} m/s; max density error "
                    f"{float(np.max(run.timeseries()['max_density_error'])):.3g}")


def plot(runs, full, png_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = runs["default"]
    ts = run.timeseries()
    info = run.info
    H, W = float(info["H"]), float(info["W"])
    t = ts["t"]
    ours = {"fig6a": {"leading": (H - ts["grain_y"]) * 100, "trailing": (H - ts["grain1_y"]) * 100},
            "fig6b": {"leading": -ts["grain_vy"] * 100, "trailing": -ts["grain1_vy"] * 100},
            "fig7a": {"leading": (ts["grain_x"] - 0.5 * W) * 100,
                      "trailing": (ts["grain1_x"] - 0.5 * W) * 100}}
    labels = {"fig6a": "depth below the lid [cm]", "fig6b": "fall velocity [cm/s]",
              "fig7a": "lateral position from the centreline [cm]"}
    ref = reference_curves()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = {"leading": "tab:blue", "trailing": "tab:red"}
    for ax, key in zip(axes, ("fig6a", "fig6b", "fig7a")):
        for who in ("leading", "trailing"):
            ax.plot(t, ours[key][who], color=colours[who], label=f"SPH-DEM {who}")
            if (key, who) in ref:
                rt, rv = ref[(key, who)]
                ax.plot(rt, rv, "o", ms=3, mfc="none", color=colours[who], label=f"Uhlmann 2005 {who}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(labels[key])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"DKT, D/dp = {float(info['D_over_dp']):.3g}, {int(info['n_particles'])} particles")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
