"""Solver throughput: particle-steps per second of the Poiseuille scene at ~100 000 particles on
1 and 2 numba threads (one rank), compile and warm-up excluded, and the memory per particle.

    python benchmarks/throughput.py [--n 312] [--steps 20] [--warmup 3] [--threads 1,2]
                                    [--viscosity spin|central|lo_shao|mixed] [--memory-sizes 156,312]
                                    [--wall-continuation pairwise|mirror]

n = 312 particles across the gap gives 97 344 fluid + 2 496 wall particles. A particle-step is one
particle advanced by one full symplectic step (two rate evaluations). Memory: the peak of the
Python/numpy heap (tracemalloc) while building the run and while stepping, and the growth of the
resident set (ru_maxrss) over the whole build + run, each divided by the particle count.
``--viscosity lo_shao`` runs the paper's laminar term (Lo & Shao) instead of the default central
form, which adds the per-particle normalisation pass (kernels.cpu.shear_moment). ``--memory-sizes``
runs the build + a few steps in a fresh process per size and fits the peak resident set against the
particle count: the slope is the memory each particle costs, the intercept the fixed cost of the
interpreter, numba, LLVM and the libraries.
The machine is shared: the load average is printed with the figures, and the CPU time this
process used per step (all its threads; with one thread, what the step costs on a core of its
own, which other load inflates far less than the wall time).
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
import tracemalloc

# a second thread waits in libgomp's barriers: spinning there on a loaded machine costs ~10x
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("NUMBA_NUM_THREADS", "2")


def maxrss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def scene_doc(args, threads):
    doc = {"scene": "poiseuille", "resolution": {"n": args.n}, "output": {"progress_every_s": 0},
           "backend": {"threads": threads}}
    if args.viscosity:
        doc.setdefault("sph", {})["viscosity"] = args.viscosity
    if args.wall_continuation:
        doc.setdefault("sph", {})["wall_continuation"] = args.wall_continuation
    return doc


def memory_fit(sizes, args) -> int:
    """Peak RSS of a fresh process per size (build + warm-up steps), fitted linearly."""
    import subprocess

    import numpy as np

    pts = []
    for n in sizes:
        cmd = [sys.executable, __file__, "--n", str(n), "--warmup", str(max(args.warmup, 2)),
               "--threads", "1", "--_rss-probe"] + (["--viscosity", args.viscosity]
                                                    if args.viscosity else []) + (
            ["--wall-continuation", args.wall_continuation] if args.wall_continuation else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        line = [ln for ln in out.splitlines() if ln.startswith("RSS_PROBE")][-1].split()
        pts.append((int(line[1]), float(line[2])))
        print(f"n={n}: {pts[-1][0]} particles, peak resident set {pts[-1][1]:.1f} MiB")
    npart = np.array([p[0] for p in pts], float)
    rss = np.array([p[1] for p in pts]) * 2**20
    slope, fixed = np.polyfit(npart, rss, 1)
    print(f"memory: {slope:.0f} B per particle + {fixed / 2**20:.0f} MiB fixed (peak RSS fitted "
          f"over {len(pts)} sizes); at {int(npart[-1])} particles that is "
          f"{rss[-1] / npart[-1]:.0f} B/particle in total")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=312, help="particles across the gap")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--wall-continuation", default=None, choices=("pairwise", "mirror"),
                    help="sph.wall_continuation (default: the scene's, pairwise)")
    ap.add_argument("--viscosity", default=None, choices=("spin", "central", "lo_shao", "mixed"),
                    help="laminar term (default: the scene's)")
    ap.add_argument("--memory-sizes", default=None,
                    help="comma-separated n: fit peak RSS = fixed + slope x particles instead")
    ap.add_argument("--_rss-probe", dest="rss_probe", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_sizes:
        return memory_fit([int(v) for v in args.memory_sizes.split(",")], args)

    import numba
    from mpi4py import MPI

    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.simulation import Simulation

    threads = [int(t) for t in args.threads.split(",")]
    if max(threads) > numba.config.NUMBA_NUM_THREADS:
        sys.exit(f"--threads {args.threads}: NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}")
    print(f"poiseuille n={args.n}, {args.steps} timed steps after {args.warmup} warm-up steps, "
          f"numba {numba.__version__}, OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}, load "
          f"average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    rss0 = maxrss_mib()
    tracemalloc.start()
    cfg = resolve_scene(scene_doc(args, max(threads)))
    sim = Simulation(cfg, None, MPI.COMM_SELF)
    s = sim.solver
    n = len(s.p)
    if args.rss_probe:
        for _ in range(args.warmup):
            s.advance()
        print(f"RSS_PROBE {n} {maxrss_mib()}")
        return 0
    _, peak_build = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    numba.set_num_threads(max(threads))
    for _ in range(args.warmup):  # first calls: cached compiled code is loaded, caches warm
        s.advance()
    _, peak_step = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rows = []
    for th in threads:
        numba.set_num_threads(th)
        s.advance()  # one untimed step on this thread count
        t0 = time.perf_counter()
        c0 = time.process_time()
        for _ in range(args.steps):
            s.advance()
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        rows.append((th, wall / args.steps, n * args.steps / wall, cpu / args.steps))
    rss1 = maxrss_mib()
    print(f"particles: {n} ({s.p.count(0)} fluid), threading layer {numba.threading_layer()}")
    print(f"{'threads':>8} {'s/step':>10} {'particle-steps/s':>18} {'speed-up':>9} "
          f"{'CPU s/step':>11}")
    for th, sps, pss, cps in rows:
        print(f"{th:>8} {sps:>10.4f} {pss:>18.4g} {pss / rows[0][2]:>9.2f} {cps:>11.4f}")
    print(f"memory: numpy/Python heap peak {peak_build / n:.0f} B/particle building the run, "
          f"{peak_step / n:.0f} B/particle during a step (tracemalloc); resident set grew by "
          f"{(rss1 - rss0) * 2**20 / n:.0f} B/particle (ru_maxrss, {rss1 - rss0:.0f} MiB)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
