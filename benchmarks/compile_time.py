"""Cold-cache compile time of the two largest kernels: one fluid pair-loop variant and the DEM
narrow phase (each in a fresh process with an empty numba cache), and the time to load each
from a warm cache.

    python benchmarks/compile_time.py [--bits 129] [--repeat 1]

A new install, every CI run and every campaign job on a node without a shared cache pay this
once per specialisation: a pair-loop variant is one set of active terms (``--bits``; 129 is the
default central form with delta-SPH and the local normalisation, kernels/cpu.py's flag bits).
CPU seconds are printed next to the wall seconds: on a loaded machine the CPU time is the cost.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, os, resource, sys, time
import numpy as np
what, bits = sys.argv[1], int(sys.argv[2])
def cpu_s():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
if what == "pair_loop":
    from hpc_sphdem.kernels import cpu
    rng = np.random.default_rng(0)
    m, h = 400, 0.05
    x, y = rng.uniform(0, 1, m), rng.uniform(0, 1, m)
    cs = 2 * h
    nc = int(1 / cs) + 1
    cell, perm = np.empty(m, np.int64), np.empty(m, np.int64)
    start = np.empty(nc * nc + 1, np.int64)
    cpu.cell_sort(x, y, 0.0, 0.0, 1 / cs, nc, nc, cell, start, perm)
    params = cpu.empty_params()
    params[:13] = (h, 1e-3, 0.01 * h * h, 1000.0, 10.0, 0.1, 0.3, -9.8, 1e4, 7.0, 1e-4, 1e-5, 8e-3)
    if bits & cpu.LOCAL_VISC_NORM:
        params = np.concatenate([params, np.ones(m)])
    rho, mass = np.full(m, 1000.0), np.full(m, 2.5)
    u = rng.standard_normal(m)
    rows = [a[perm] for a in (x, y, u, u, u, u, rho, u, mass, mass / rho)]
    args = rows + [np.zeros(m, np.int8), np.ones(m, np.int8), cell[perm], start, nc, nc, params, bits]
    z = np.zeros(1)
    out = [np.empty(m) for _ in range(6)]
    t0, c0 = time.perf_counter(), cpu_s()
    cpu.fluid_rates(*args, z, z, z, *out)
else:
    from hpc_sphdem.dem.contacts import dem_forces
    R = 1e-3
    pos = np.array([[0.0, 0.0], [1.999e-3, 0.0]])
    t0, c0 = time.perf_counter(), cpu_s()
    dem_forces(pos, np.zeros(2), np.zeros((2, 2)), np.zeros(2), np.ones(2), np.full(2, R),
               np.full(2, R), np.ones(2, np.int8), np.zeros((2, 2)), np.array([0, 1, 2]), R, None,
               0.0, 1e6, 0.3, 0.4, 0.1, 1e-6, shape_kind=np.zeros(2, np.int8),
               shape_par=np.tile([R, 0, 0, 0, 0], (2, 1)))
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": cpu_s() - c0}))
"""


def timed(what, bits, cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD, what, str(bits)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bits", type=int, default=129, help="pair-loop variant (flag bits)")
    ap.add_argument("--repeat", type=int, default=1, help="cold compiles of each (fresh caches)")
    a = ap.parse_args(argv)
    print(f"# cores {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    for what in ("pair_loop", "dem_narrow_phase"):
        for _ in range(a.repeat):
            with tempfile.TemporaryDirectory() as cache:
                cold = timed(what, a.bits, cache)
                warm = timed(what, a.bits, cache)
            label = f"{what}" + (f" (variant {a.bits})" if what == "pair_loop" else "")
            print(f"{label:34s} cold compile {cold['wall_s']:6.1f} s wall {cold['cpu_s']:6.1f} s CPU"
                  f" | from cache {warm['wall_s']:5.2f} s")


if __name__ == "__main__":
    main()
