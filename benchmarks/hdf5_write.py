"""Snapshot output of 1 M particles from 2 ranks: collective 'mpio' write (each rank its slice
at an offset, the solver's RunFile.write_snapshot) against gathering to rank 0 and writing there.

    python benchmarks/hdf5_write.py [--n 1000000] [--ranks 2] [--repeat 3] [--dir /tmp]
    mpirun -n R python benchmarks/hdf5_write.py --worker ...        (one measurement)

Fields as in a snapshot: x y vx vy rho p (float64), kind (int8), body (int32), gid (int64):
61 bytes a particle. Each variant is timed from the open to the close of its file (the data are
then in the page cache, not necessarily on disk); best and median of --repeat runs, and both
files are checked to hold the same data.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

FIELDS = {"x": "f8", "y": "f8", "vx": "f8", "vy": "f8", "rho": "f8", "p": "f8", "kind": "i1",
          "body": "i4", "gid": "i8"}


def worker(args):
    import h5py
    import numpy as np
    from mpi4py import MPI

    from hpc_sphdem.io import hdf5

    comm = MPI.COMM_WORLD
    rank, size = comm.Get_rank(), comm.Get_size()
    counts = [args.n // size + (1 if r < args.n % size else 0) for r in range(size)]
    n = counts[rank]
    off = sum(counts[:rank])
    rng = np.random.default_rng(rank)
    f = {k: (rng.random(n) if dt == "f8" else (np.arange(off, off + n) % 3)).astype(dt)
         for k, dt in FIELDS.items()}
    f["gid"] = np.arange(off, off + n, dtype=np.int64)
    nbytes = sum(np.dtype(dt).itemsize for dt in FIELDS.values()) * args.n
    p_coll = os.path.join(args.dir, f"bench_collective_{os.getpid() if rank == 0 else 0}.h5")
    p_coll = comm.bcast(p_coll)
    p_gath = p_coll.replace("collective", "gather")

    def collective():
        rf = hdf5.open_parallel(p_coll, "w", comm)
        g = rf.create_group("snapshots").create_group("000000")
        o, total = hdf5.offsets(comm, n)
        for k in FIELDS:
            hdf5.write_distributed(g, k, f[k], comm, o, total)
        rf.close()

    def gather():
        out = {}
        for k in FIELDS:
            buf = np.empty(args.n, FIELDS[k]) if rank == 0 else None
            comm.Gatherv(f[k], (buf, counts) if rank == 0 else None, root=0)
            out[k] = buf
        if rank == 0:
            with h5py.File(p_gath, "w") as h:
                g = h.create_group("snapshots").create_group("000000")
                for k in FIELDS:
                    g.create_dataset(k, data=out[k])
        comm.Barrier()

    times = {"collective": [], "gather": []}
    for _ in range(args.repeat):
        for name, fn in (("collective", collective), ("gather", gather)):
            comm.Barrier()
            t0 = time.perf_counter()
            fn()
            comm.Barrier()
            times[name].append(time.perf_counter() - t0)
    if rank == 0:
        with h5py.File(p_coll, "r") as a, h5py.File(p_gath, "r") as b:
            same = all(np.array_equal(a["snapshots/000000"][k][...], b["snapshots/000000"][k][...])
                       for k in FIELDS)
        size_mb = os.path.getsize(p_coll) / 1e6
        os.remove(p_coll)
        os.remove(p_gath)
        print(json.dumps({"ranks": size, "n": args.n, "mb": nbytes / 1e6, "file_mb": size_mb,
                          "same": same, "times": times}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dir", default="/tmp")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args)
        return 0
    cmd = ["mpirun", "-n", str(args.ranks), "--oversubscribe", sys.executable, os.path.abspath(__file__),
           "--worker", "--n", str(args.n), "--repeat", str(args.repeat), "--dir", args.dir]
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.stderr.write(p.stdout + p.stderr)
        return 1
    d = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1])
    print(f"{d['n']} particles ({d['mb']:.1f} MB of data, file {d['file_mb']:.1f} MB) from "
          f"{d['ranks']} ranks into {args.dir}, {args.repeat} repeats, load average {load}; "
          f"files identical: {d['same']}")
    print(f"{'variant':>12} {'best s':>8} {'median s':>9} {'MB/s (best)':>12}")
    for name, ts in d["times"].items():
        ts = sorted(ts)
        print(f"{name:>12} {ts[0]:>8.3f} {ts[len(ts) // 2]:>9.3f} {d['mb'] / ts[0]:>12.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
