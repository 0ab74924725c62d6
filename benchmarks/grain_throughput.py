"""Cost of grains: a Couette cell with disks at phi = 0.36 (dp = D/30, ~100 000 particles) against
the same cell of pure fluid, with the share of a step spent in the grain sums and DEM.

    python benchmarks/grain_throughput.py [--steps 10] [--threads 1]

Target (issue 3): grains cost <= 30 % over the pure-fluid throughput at the same particle count.
"""
from __future__ import annotations

import argparse
import os
import time


def run(phi, steps, threads):
    from mpi4py import MPI

    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.simulation import Simulation

    cfg = resolve_scene({"scene": "couette_suspension",
                         "params": {"phi": phi, "Re_p": 0.3, "L_over_R": 30, "H_over_R": 15},
                         "resolution": {"n": 30}, "backend": {"threads": threads},
                         "output": {"snapshots": 0}})
    sim = Simulation(cfg, None, MPI.COMM_WORLD)
    s = sim.solver
    acc = {"grains": 0.0}
    if s.grains is not None:
        g = s.grains
        for name in ("absorb", "half_step", "full_step"):
            fn = getattr(g, name)

            def timed(*a, _fn=fn, **k):
                t0 = time.perf_counter()
                out = _fn(*a, **k)
                acc["grains"] += time.perf_counter() - t0
                return out
            setattr(g, name, timed)
    for _ in range(2):  # compile + warm-up
        s.advance()
    acc["grains"] = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        s.advance()
    wall = time.perf_counter() - t0
    n = len(s.p)
    return n, wall / steps, n * steps / wall, acc["grains"] / wall, (s.grains.n if s.grains is not None else 0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", str(a.threads))
    print(f"load average {os.getloadavg()} on {os.cpu_count()} cores, {a.threads} thread(s)")
    n0, s0, p0, _, _ = run(0.0, a.steps, a.threads)
    n1, s1, p1, share, ng = run(0.36, a.steps, a.threads)
    print(f"pure fluid : {n0} particles, {s0 * 1e3:.1f} ms/step, {p0:.3e} particle-steps/s")
    print(f"phi = 0.36 : {n1} particles ({ng} disks), {s1 * 1e3:.1f} ms/step, {p1:.3e} particle-steps/s,"
          f" grain sums + DEM + rigid-body update {100 * share:.1f} % of the step")
    print(f"grain overhead at equal particle count: {100 * (p0 / p1 - 1):.1f} % (target <= 30 %)")


if __name__ == "__main__":
    main()
