"""Jeffery orbit of a free ellipse (AR = 0.5) in a Couette cell: the time to turn by pi (half the
orbit period, by the ellipse's symmetry) against pi (a^2 + b^2) / (gamma_dot a b).

    python benchmarks/jeffery_orbit.py [--out runs/jeffery] [--n 16] [--re 0.5]

Measured on 2 shared cores (n = 16 per equivalent diameter, H/D = 10, L/H = 0.5, Re_p = 0.5,
13 440 particles, 60 236 steps, 28 min): half period 0.6496 s vs 0.6283 s predicted, +3.4 %.
"""
import argparse
import subprocess
import sys

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/jeffery")
    ap.add_argument("--n", type=int, default=16)
    ap.add_argument("--re", type=float, default=0.5)
    a = ap.parse_args()
    scene = a.out + ".yaml"
    with open(scene, "w") as fh:
        fh.write("scene: shear_ellipse\n"
                 f"params: {{Re_p: {a.re}, H_over_D: 10, L_over_H: 0.5, t_strain: 8.5,"
                 " shape: {type: ellipse, AR: 0.5}}\n"
                 f"resolution: {{n: {a.n}}}\ndem: {{enabled: false}}\n"
                 "output: {snapshots: 2, progress_every_s: 60, timeseries_every: 50}\n")
    subprocess.run([sys.executable, "-m", "hpc_sphdem", "run", scene, "--out", a.out], check=True)
    with h5py.File(a.out + "/run.h5", "r") as f:
        ts = f["timeseries"]
        info = dict(f["info"].attrs)
        t = ts["t"][...]
        turned = -(ts["grain_angle"][...] - ts["grain_angle"][0])  # clockwise in this shear
    half = info["jeffery_period"] / 2
    if turned.max() < np.pi:
        print(f"turned only {turned.max():.3f} rad by t = {t[-1]:.4g} s")
        return 1
    tp = float(np.interp(np.pi, turned, t))
    print(f"half period measured {tp:.4f} s, predicted {half:.4f} s: {100 * (tp / half - 1):+.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
