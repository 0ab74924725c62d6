"""Time random packings of the seed paper's grains at phi = 0.47 in an L = 2H = 100R cell.

    python benchmarks/packing.py [--phi 0.47] [--seeds 3] [--all]

Prints, per shape: grain count, realised phi, RSA-placed grains, Monte Carlo
sweeps of the relaxation and the wall time of each seed (numba compilation is
done -- and timed -- once before).  ``--all`` adds the AR 0.66 ellipse and the
CV 0.91 / 0.84 sunflowers.
"""
from __future__ import annotations

import argparse
import math
import time

from hpc_sphdem.geometry.packing import pack
from hpc_sphdem.geometry.shapes import Disk, Ellipse, Sunflower


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phi", type=float, default=0.47)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--R", type=float, default=1.0, help="equivalent radius")
    ap.add_argument("--all", action="store_true", help="all six grain shapes of the paper")
    args = ap.parse_args(argv)
    R = args.R
    box = (0.0, 100 * R, 0.0, 50 * R)
    shapes = {"disk": Disk(R), "ellipse AR=0.33": Ellipse.from_aspect_ratio(0.33, R)}
    if args.all:
        shapes["ellipse AR=0.66"] = Ellipse.from_aspect_ratio(0.66, R)
        shapes["sunflower CV=0.91"] = Sunflower.from_convexity(0.91, R)
        shapes["sunflower CV=0.84"] = Sunflower.from_convexity(0.84, R)
    shapes["sunflower CV=0.74"] = Sunflower.from_convexity(0.74, R)

    t0 = time.perf_counter()
    pack(Ellipse(R, 0.5 * R), n=2, box=box)  # compile (or load) the numba kernels
    print(f"numba kernels ready in {time.perf_counter() - t0:.2f} s")
    print(f"box L x H = {100:g}R x {50:g}R, periodic in x, walls at y = 0, H; target phi = {args.phi}")
    print(f"{'shape':<20}{'N':>6}{'phi':>8}{'RSA':>6}{'sweeps':>8}   times [s]")
    for name, s in shapes.items():
        times, info = [], None
        for seed in range(args.seeds):
            t = time.perf_counter()
            _, _, info = pack(s, phi=args.phi, box=box, seed=seed, return_info=True)
            times.append(time.perf_counter() - t)
            sweeps = info.mc_sweeps
        print(f"{name:<20}{info.n:>6}{info.phi:>8.4f}{info.rsa_placed:>6}{sweeps:>8}   "
              + " ".join(f"{x:.2f}" for x in times) + f"   (max {max(times):.2f})")
    print(f"(N = round(phi * L * H / (pi R^2)) = {round(args.phi * 5000 / math.pi)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
