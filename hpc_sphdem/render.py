"""hpc-sphdem render RUN.h5 [--step N] [--animate]: pictures of snapshots like the paper's Fig. 13.

The fluid's speed as a scatter field, walls in grey, each grain's particles coloured by the
grain's angular velocity (from the particle velocities: omega = (r x v)/|r|^2 averaged), and the
grain outlines (the convex hull of its particles is not the outline for a sunflower, so the
outline is drawn as the boundary particles themselves). Works for any scene.
"""
from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np


def _grain_spin(s, period=0.0):
    """Angular velocity of each grain from its particles' velocities (rigid: omega = r x v / r^2)."""
    g = s["kind"] == 2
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


def render_snapshot(path, index=-1, out=None, dpi=130):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hpc_sphdem.io.hdf5 import read_snapshot

    import h5py

    s = read_snapshot(path, index)
    with h5py.File(path, "r") as f:
        info = dict(f["info"].attrs) if "info" in f else {}
    period = float(info.get("lx", info.get("L", 0.0)) or 0.0)
    fig, ax = plt.subplots(figsize=(10, 5.5))
    speed = np.hypot(s["vx"], s["vy"])
    fluid = s["kind"] == 0
    wall = s["kind"] == 1
    n = len(s["x"])
    size = max(0.5, min(8.0, 60000.0 / max(n, 1)))
    if fluid.any():
        sc = ax.scatter(s["x"][fluid], s["y"][fluid], c=speed[fluid], s=size, cmap="viridis",
                        marker="s", linewidths=0)
        fig.colorbar(sc, ax=ax, fraction=0.03, pad=0.01, label="fluid speed [m/s]")
    if wall.any():
        ax.scatter(s["x"][wall], s["y"][wall], c="0.6", s=size, marker="s", linewidths=0)
    spin, per_particle = _grain_spin(s, period)
    if per_particle is not None:
        g = s["kind"] == 2
        lim = max(abs(per_particle).max(), 1e-30)
        gc = ax.scatter(s["x"][g], s["y"][g], c=per_particle, s=size, cmap="coolwarm", vmin=-lim,
                        vmax=lim, marker="s", linewidths=0)
        fig.colorbar(gc, ax=ax, fraction=0.03, pad=0.09, label="grain angular velocity [1/s]")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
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
