"""Periodic flow around a fixed 13-petal sunflower between no-slip walls (the paper's Sec. III C,
Figs. 7-8, after Pan et al.): steady x-velocity field and the profiles u(y) at x = L/2 (through
the body) and x = L (the periodic outlet).

The paper compares the profiles with Pan et al.'s SPH and FEM curves, which we do not have as
data; the checks are therefore what the physics fixes without them: the steady state (flux drift),
the momentum balance (drag on the body + wall shear = body force on the fluid), mass conservation
(the same flux through both sections), the mirror symmetry of the outlet profile about the
centreline, and agreement of the two sections' peak speed and flux between two resolutions.
"""
from __future__ import annotations

import numpy as np

from hpc_sphdem.validation import Row

SCENE = "sunflower_flow"
DESCRIPTION = "fixed 13-petal sunflower in a periodic channel: steady field and profiles"
# "paper": the paper's dp = 0.5 mm (L/dp = 200)
CASES = {"coarse": {"resolution": {"n": 50}}, "fine": {"resolution": {"n": 100}},
         "paper": {"resolution": {"n": 200}}}
CI_CASES = {"coarse": {"resolution": {"n": 32}}, "fine": {"resolution": {"n": 48}}}
TOL = {"drift": 0.005, "balance": 0.02, "flux": 0.02, "symmetry": 0.02, "resolution": 0.05}


def _wendland(r, h):
    q = np.clip(r / h, 0.0, 2.0)
    return (1 - q / 2) ** 4 * (2 * q + 1)


def profile(run, x0, ny=101):
    """u_x(y) across the channel at x = x0 from the last snapshot: a Shepard (kernel-weighted)
    average of every particle's velocity (the fixed body and the walls count with u = 0)."""
    s = run.snapshot(-1)
    info = run.info
    L, dp = info["L"], info["dp"]
    h = 1.7 * dp
    dx = s["x"] - x0
    dx -= L * np.round(dx / L)
    near = np.abs(dx) < 2 * h
    x, y, u = dx[near], s["y"][near], s["vx"][near]
    ys = np.linspace(0.0, L, ny)
    out = np.empty(ny)
    for i, yy in enumerate(ys):
        w = _wendland(np.hypot(x, y - yy), h)
        out[i] = np.sum(w * u) / max(np.sum(w), 1e-300)
    return ys, out


def measure(run):
    info, summ, ts = run.info, run.summary, run.timeseries()
    L = info["L"]
    rho0 = run.config()["fluid"]["rho0"]
    t = ts["t"]
    tail = t >= 0.9 * t[-1]
    wall = np.mean(ts["wall_fx_bottom"][tail] + ts["wall_fx_top"][tail])
    body = rho0 * info["g"] * summ["fluid_area_mean"]
    prof = {x0: profile(run, x0) for x0 in (0.5 * L, L)}
    flux = {x0: np.trapezoid(u, y) for x0, (y, u) in prof.items()}
    y, u = prof[L]
    sym = np.max(np.abs(u - u[::-1])) / np.max(np.abs(u))
    return {"drift": summ["u_drift"], "balance": (summ["drag_x_mean"] + wall) / body,
            "flux_ratio": flux[0.5 * L] / flux[L], "symmetry": sym, "profiles": prof,
            "n": round(L / info["dp"]), "U": summ["u_superficial_mean"]}


def evaluate(runs, full):
    rows = []
    ms = {}
    for label, run in runs.items():
        m = ms[label] = measure(run)
        note = f"L/dp={m['n']}, U_superficial={m['U']:.4g} m/s"
        rows += [Row(SCENE, label, "flux drift (last 10%)", 0.0, m["drift"], TOL["drift"], kind="abs", note=note),
                 Row(SCENE, label, "(drag + wall shear) / body force", 1.0, m["balance"], TOL["balance"]),
                 Row(SCENE, label, "flux x=L/2 / flux x=L", 1.0, m["flux_ratio"], TOL["flux"]),
                 Row(SCENE, label, "outlet profile asymmetry", 0.0, m["symmetry"], TOL["symmetry"], kind="abs")]
    if len(ms) > 1:
        by_n = sorted(ms.values(), key=lambda m: m["n"])
        lo, hi = by_n[-2], by_n[-1]  # the two finest: how far from converged the finest is
        # peak speed and flux of each section: a pointwise difference would mostly measure the
        # kernel smoothing (2h wide, so resolution-dependent) at the walls and the petals
        for x0 in hi["profiles"]:
            y, uf = hi["profiles"][x0]
            yc, uc = lo["profiles"][min(lo["profiles"], key=lambda k: abs(k - x0))]
            tag = f"x={x0:.3g} m, n={lo['n']} vs {hi['n']}"
            rows.append(Row(SCENE, "resolution", f"peak u_x {tag}", np.max(uf), np.max(uc),
                            TOL["resolution"]))
            rows.append(Row(SCENE, "resolution", f"flux {tag}", np.trapezoid(uf, y), np.trapezoid(uc, yc),
                            TOL["resolution"]))
    return rows


def plot(runs, full, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fine = max(runs.values(), key=lambda r: r.info["L"] / r.info["dp"])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.5))
    s = fine.snapshot(-1)
    sc = ax.scatter(s["x"], s["y"], c=s["vx"], s=2, cmap="viridis", marker="s", linewidths=0)
    fig.colorbar(sc, ax=ax, label="u_x [m/s]")
    ax.set_aspect("equal")
    ax.set_title(f"steady u_x, L/dp = {round(fine.info['L'] / fine.info['dp'])}", fontsize=9)
    for label, run in sorted(runs.items()):
        m = measure(run)
        for x0, (y, u) in m["profiles"].items():
            bx.plot(u, y, label=f"x = {x0:.3g} m ({label}, L/dp = {m['n']})")
    bx.set_xlabel("u_x [m/s]")
    bx.set_ylabel("y [m]")
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
