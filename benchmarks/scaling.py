"""Strong scaling 1 -> 2 MPI ranks (one numba thread each) of the Poiseuille scene at ~200 000
particles, with the time of a step split into compute / halo exchange / migration / reduction /
output.

    python benchmarks/scaling.py [--n 442] [--steps 10] [--ranks 1,2]     (launches mpirun)
    mpirun -n R python benchmarks/scaling.py --worker ...                  (one measurement)

The split comes from timing wrappers put around the solver's communication calls in this process
only (Halo.combine/refresh and make_halo: halo exchange; SlabDomain.migrate/rebalance: migration;
Solver.allreduce_*: reduction; RunFile writes and the timeseries row: output); compute is the rest
of the step. Nothing is added to the solver itself, so a production run pays nothing. Waiting for
a slower rank shows up in the first blocking call after it (usually the halo exchange).
Output: one timeseries row every 5 steps and one snapshot at the end of the timed steps, as a
short production run would write; the file goes to a temporary folder.
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def worker(args):
    os.environ["NUMBA_NUM_THREADS"] = "1"
    from mpi4py import MPI

    from hpc_sphdem.config import dump_yaml, resolve_scene, scene_hash
    from hpc_sphdem.io import hdf5
    from hpc_sphdem.parallel import slabs
    from hpc_sphdem.simulation import Simulation

    comm = MPI.COMM_WORLD
    acc = {}

    def timed(key, fn):
        @functools.wraps(fn)
        def w(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t0
        return w

    slabs.Halo.combine = timed("halo", slabs.Halo.combine)
    slabs.Halo.refresh = timed("halo", slabs.Halo.refresh)
    slabs.SlabDomain.make_halo = timed("halo", slabs.SlabDomain.make_halo)
    slabs.SlabDomain.migrate = timed("migration", slabs.SlabDomain.migrate)
    slabs.SlabDomain.rebalance = timed("migration", slabs.SlabDomain.rebalance)
    hdf5.RunFile.append_timeseries = timed("output", hdf5.RunFile.append_timeseries)
    hdf5.RunFile.write_snapshot = timed("output", hdf5.RunFile.write_snapshot)

    cfg = resolve_scene({"scene": "poiseuille", "resolution": {"n": args.n},
                         "backend": {"threads": 1}, "output": {"progress_every_s": 0}})
    sim = Simulation(cfg, None, comm)
    s = sim.solver
    for name in ("allreduce_sum", "allreduce_max", "allreduce_min"):
        setattr(s, name, timed("reduction", getattr(s, name)))
    sim.timeseries_row = timed("output", sim.timeseries_row)
    n_glob = comm.allreduce(len(s.p))
    tmp = tempfile.mkdtemp(prefix="hpc_sphdem_scaling_") if comm.Get_rank() == 0 else None
    tmp = comm.bcast(tmp)
    rf = hdf5.RunFile(os.path.join(tmp, "run.h5"), comm, dump_yaml(cfg), "poiseuille",
                      scene_hash(cfg), hdf5.provenance(comm, sim.arch.name), {})
    for _ in range(args.warmup):
        s.advance()
    comm.Barrier()
    acc.clear()
    t0 = time.perf_counter()
    for i in range(args.steps):
        s.advance()
        if (i + 1) % 5 == 0:
            rf.append_timeseries(sim.timeseries_row())
    rf.write_snapshot(0, s.t, s.step, sim.snapshot_fields())
    comm.Barrier()
    total = time.perf_counter() - t0
    rf.close()
    parts = {k: acc.get(k, 0.0) for k in ("halo", "migration", "reduction", "output")}
    # timeseries_row's reductions are counted in output only
    parts["compute"] = total - sum(parts.values())
    allp = comm.gather(dict(parts, total=total, n_local=len(s.p)))
    if comm.Get_rank() == 0:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
        print(json.dumps({"ranks": comm.Get_size(), "n": n_glob, "steps": args.steps,
                          "per_rank": allp}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=442, help="particles across the gap (442: ~199 000)")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args)
        return 0
    print(f"poiseuille n={args.n}, {args.steps} timed steps, 1 thread per rank, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores", flush=True)
    res = []
    for r in [int(x) for x in args.ranks.split(",")]:
        cmd = ["mpirun", "-n", str(r), "--oversubscribe", sys.executable, os.path.abspath(__file__),
               "--worker", "--n", str(args.n), "--steps", str(args.steps), "--warmup", str(args.warmup)]
        env = dict(os.environ, NUMBA_NUM_THREADS="1")
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if p.returncode != 0:
            sys.stderr.write(p.stdout + p.stderr)
            return 1
        res.append(json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1]))
    keys = ("compute", "halo", "migration", "reduction", "output")
    print("per-step split in ms, the max over the ranks")
    print(f"{'ranks':>5} {'particles':>9} {'s/step':>8} {'speed-up':>8} {'effic.':>7} "
          + " ".join(f"{k:>9}" for k in keys) + "   particles/rank")
    t1 = None
    for d in res:
        per = d["per_rank"]
        sps = max(p["total"] for p in per) / d["steps"]
        t1 = t1 or sps
        split = " ".join(f"{1e3 * max(p[k] for p in per) / d['steps']:>9.2f}" for k in keys)
        print(f"{d['ranks']:>5} {d['n']:>9} {sps:>8.3f} {t1 / sps:>8.2f} {t1 / sps / d['ranks']:>7.2f} "
              f"{split}   {' '.join(str(p['n_local']) for p in per)}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
