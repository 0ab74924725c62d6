"""hpc-sphdem render RUN.h5 [--step N] [--animate]: pictures of snapshots like the paper's Fig. 13.

The speed as a continuous field (the Delaunay triangulation of every particle, a wall or grain
particle carrying its rigid velocity, Gouraud shaded; triangles longer than two particle spacings
left out), walls drawn over it in grey, and each grain as its filled outline at its position and angle (from the run's
grain snapshots and the scene's shape), coloured by its angular velocity: one colour bar per
quantity, the fluid's on the right, the grains' below. A scene without a shape in its
configuration (or a run written before grain snapshots existed) gets its grain particles drawn
instead, coloured by the grain's angular velocity from their velocities.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess

import numpy as np

from hpc_sphdem.particles import FLUID, GRAIN, WALL


def _grain_spin(s, period=0.0):
    """Angular velocity of each grain from its particles' velocities (rigid: omega = r x v / r^2)."""
    g = s["kind"] == GRAIN
    if not g.any():
        return {}, None
    body = s["body"][g]
    x, y, vx, vy = s["x"][g], s["y"][g], s["vx"][g], s["vy"][g]
    spin = {}
    for b in np.unique(body):
        m = body == b
        rx = x[m] - x[m][0]
        if period > 0:  # a grain across the periodic seam
            rx -= period * np.round(rx / period)
        rx -= rx.mean()
        ry = y[m] - y[m].mean()
        ux, uy = vx[m] - vx[m].mean(), vy[m] - vy[m].mean()
        r2 = float(np.sum(rx * rx + ry * ry))
        spin[int(b)] = float(np.sum(rx * uy - ry * ux) / r2) if r2 > 0 else 0.0
    return spin, np.array([spin[int(b)] for b in body])


def scene_shape(cfg: dict, info: dict):
    """The grains' shape (body frame) from the run's configuration, or None."""
    shape_cfg = (cfg.get("params") or {}).get("shape")
    R = info.get("R")
    if not isinstance(shape_cfg, dict) or not R:
        return None
    from hpc_sphdem.scenes.grain_scenes import shape_from

    try:
        return shape_from(shape_cfg, float(R))
    except Exception:  # noqa: BLE001 - a picture falls back to the particles
        return None


def grain_outlines(grains: dict, shape, period=0.0):
    """World-frame outline polygons, one (n, 2) array per grain, plus a copy shifted by the
    period for a grain across the periodic seam; and the grain id of each polygon."""
    body = shape.polygon()
    reach = shape.bounding_radius()
    polys, ids = [], []
    for i in range(len(grains["x"])):
        c, s = math.cos(grains["angle"][i]), math.sin(grains["angle"][i])
        xy = np.column_stack([c * body[:, 0] - s * body[:, 1] + grains["x"][i],
                              s * body[:, 0] + c * body[:, 1] + grains["y"][i]])
        polys.append(xy)
        ids.append(i)
        if period > 0:
            for shift in (-period, period):
                x0 = grains["x"][i] + shift
                if -reach < x0 < period + reach:
                    polys.append(xy + [shift, 0.0])
                    ids.append(i)
    return polys, np.array(ids, dtype=int)


def _periodic_copies(x, period, reach):
    """Indices and x of the copies, one period over, of the points within `reach` of the seam."""
    if period <= 0:
        return np.zeros(0, int), np.zeros(0)
    lo, hi = np.nonzero(x < reach)[0], np.nonzero(x > period - reach)[0]
    return np.concatenate([lo, hi]), np.concatenate([x[lo] + period, x[hi] - period])


def _speed_field(ax, x, y, v, spacing, cmap, period=0.0):
    """Continuous field of `v` over the points (and their copies across a periodic seam); None if
    they cannot be triangulated."""
    import matplotlib.tri as mtri

    idx, xc = _periodic_copies(x, period, 2.0 * spacing)
    x, y, v = np.concatenate([x, xc]), np.concatenate([y, y[idx]]), np.concatenate([v, v[idx]])
    if len(x) < 3:
        return None
    try:
        tri = mtri.Triangulation(x, y)
    except (ValueError, RuntimeError):
        return None
    t = tri.triangles
    ex = np.stack([x[t[:, k]] - x[t[:, (k + 1) % 3]] for k in range(3)])
    ey = np.stack([y[t[:, k]] - y[t[:, (k + 1) % 3]] for k in range(3)])
    tri.set_mask(np.max(np.hypot(ex, ey), axis=0) > 2.0 * spacing)
    return ax.tripcolor(tri, v, shading="gouraud", cmap=cmap, vmin=0.0, vmax=max(float(v.max()), 1e-30),
                        rasterized=True)


def render_snapshot(path, index=-1, out=None, dpi=130):
    import matplotlib

    matplotlib.use("Agg")
    import h5py
    import matplotlib.pyplot as plt
    import yaml
    from matplotlib.collections import PolyCollection

    from hpc_sphdem.io.hdf5 import read_grain_snapshot, read_snapshot

    s = read_snapshot(path, index)
    grains = read_grain_snapshot(path, index)
    with h5py.File(path, "r") as f:
        info = dict(f["info"].attrs) if "info" in f else {}
        cfg = yaml.safe_load(f["config"].attrs["yaml"]) if "config" in f and "yaml" in f["config"].attrs else {}
    period = float(info.get("lx", info.get("L", 0.0)) or 0.0)
    dp = float(info.get("dp") or (cfg.get("resolution") or {}).get("dp") or 0.0)
    fluid, wall, grain = s["kind"] == FLUID, s["kind"] == WALL, s["kind"] == GRAIN
    if dp <= 0:  # the median nearest-neighbour distance of a sample of particles
        pts = np.column_stack([s["x"], s["y"]])[:: max(1, len(s["x"]) // 400)]
        d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
        np.fill_diagonal(d, np.inf)
        dp = float(np.median(d.min(axis=1)))
    U = float(info.get("U_wall") or 0.0)
    speed = np.hypot(s["vx"], s["vy"]) / (U if U > 0 else 1.0)
    speed_label = "fluid speed |u| / U_wall" if U > 0 else "fluid speed [m/s]"

    from mpl_toolkits.axes_grid1 import make_axes_locatable

    fig, ax = plt.subplots(figsize=(10, 6))
    ax.set_aspect("equal")
    if period > 0:
        ax.set_xlim(0.0, period)
    else:
        ax.set_xlim(float(s["x"].min()) - 0.5 * dp, float(s["x"].max()) + 0.5 * dp)
    ax.set_ylim(float(s["y"].min()) - 0.5 * dp, float(s["y"].max()) + 0.5 * dp)
    divider = make_axes_locatable(ax)  # colour bars attached to the axes' drawn box
    cax_fluid = divider.append_axes("right", size="2.5%", pad=0.12)
    n = len(s["x"])
    size = max(0.5, min(8.0, 60000.0 / max(n, 1)))
    if fluid.any():
        # the field over every particle (a wall or grain particle carries its rigid velocity), so
        # that it runs continuously up to the walls and outlines drawn over it
        field = _speed_field(ax, s["x"], s["y"], speed, dp, "viridis", period)
        if field is None:
            field = ax.scatter(s["x"][fluid], s["y"][fluid], c=speed[fluid], s=size, cmap="viridis",
                               marker="s", linewidths=0)
        fig.colorbar(field, cax=cax_fluid, label=speed_label)
    else:
        cax_fluid.set_axis_off()
    fig.canvas.draw()  # the axes' size in points: a wall particle drawn as a dp x dp square
    bbox = ax.get_window_extent()
    side = dp * bbox.width / (ax.get_xlim()[1] - ax.get_xlim()[0]) * 72.0 / fig.dpi
    if wall.any():
        xw, yw = s["x"][wall], s["y"][wall]
        idx, xc = _periodic_copies(xw, period, dp)
        ax.scatter(np.concatenate([xw, xc]), np.concatenate([yw, yw[idx]]), c="0.55", s=side ** 2,
                   marker="s", linewidths=0, zorder=2)
    shape = scene_shape(cfg, info) if grains is not None else None
    gd = float(info.get("gamma_dot") or 0.0)
    spin_label = "grain angular velocity ω / γ̇" if gd > 0 else "grain angular velocity ω [1/s]"
    if shape is not None or grain.any():
        cax_grain = divider.append_axes("bottom", size="4%", pad=0.55)
    if shape is not None:
        polys, ids = grain_outlines(grains, shape, period)
        w = grains["omega"][ids] / (gd if gd > 0 else 1.0)
        lim = max(float(np.abs(w).max(initial=0.0)), 1e-30)
        pc = PolyCollection(polys, array=w, cmap="coolwarm", edgecolors="k", linewidths=0.4, zorder=3)
        pc.set_clim(-lim, lim)
        ax.add_collection(pc)
        fig.colorbar(pc, cax=cax_grain, orientation="horizontal", label=spin_label)
    elif grain.any():
        spin, per_particle = _grain_spin(s, period)
        per_particle = per_particle / (gd if gd > 0 else 1.0)
        lim = max(abs(per_particle).max(), 1e-30)
        gc = ax.scatter(s["x"][grain], s["y"][grain], c=per_particle, s=side ** 2, cmap="coolwarm",
                        vmin=-lim, vmax=lim, marker="s", linewidths=0, zorder=3)
        fig.colorbar(gc, cax=cax_grain, orientation="horizontal", label=spin_label)
    ax.set_xlabel("x [m]", labelpad=1)
    ax.set_ylabel("z [m]")
    ax.set_title(f"{os.path.basename(os.path.dirname(os.path.abspath(path)))}  t = {s['t']:.4g} s "
                 f"(step {s['step']})")
    out = out or os.path.splitext(path)[0] + f"_snap{s['step']:08d}.png"
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def render_animation(path, out=None):
    import h5py

    with h5py.File(path, "r") as f:
        n = len(f["snapshots"])
    frames = [render_snapshot(path, i, out=f"{os.path.splitext(path)[0]}_frame{i:05d}.png", dpi=80)
              for i in range(n)]
    base = os.path.splitext(path)[0]
    if shutil.which("ffmpeg") and frames:
        out = out or base + ".mp4"
        subprocess.run(["ffmpeg", "-y", "-loglevel", "error", "-framerate", "5", "-i",
                        f"{base}_frame%05d.png", "-pix_fmt", "yuv420p", "-vf",
                        "pad=ceil(iw/2)*2:ceil(ih/2)*2", out], check=True)
    else:
        from PIL import Image

        out = out or base + ".gif"
        imgs = [Image.open(fr).convert("P", palette=Image.ADAPTIVE) for fr in frames]
        imgs[0].save(out, save_all=True, append_images=imgs[1:], duration=200, loop=0)
    for fr in frames:
        os.remove(fr)
    return out


def _cmd(args):
    from hpc_sphdem.config import ConfigError

    if not os.path.exists(args.run):
        raise ConfigError(f"{args.run}: no such file")
    if args.animate:
        print(render_animation(args.run, args.out))
    else:
        print(render_snapshot(args.run, -1 if args.step is None else args.step, args.out))
    return 0


def add_subparsers(sub):
    p = sub.add_parser("render", help="picture of a snapshot (PNG) or an animation (GIF/MP4)")
    p.add_argument("run", help="run.h5")
    p.add_argument("--step", type=int, help="snapshot index (default: the last)")
    p.add_argument("--animate", action="store_true", help="all snapshots as an animation")
    p.add_argument("--out", help="output file")
    p.set_defaults(func=_cmd)
