"""Command line: hpc-sphdem run | validate | render | campaign … | aggregate-results."""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback

from hpc_sphdem.config import ConfigError


def _run(args) -> int:
    from hpc_sphdem.config import load_scene_file

    # validate before MPI or numba start: bad input costs nothing and writes nothing
    cfg = load_scene_file(args.scene, args.set)
    if args.threads is not None:
        cfg["backend"]["threads"] = args.threads
    out = args.out or os.path.join("runs", cfg["scene"])
    from mpi4py import MPI

    from hpc_sphdem import simulation

    comm = MPI.COMM_WORLD
    if args.resume:
        st = simulation.read_status(out)
        st = st or {}
        ms = cfg["time"]["max_steps"]
        # a run stopped by time.max_steps continues when resumed with a larger (or no) limit
        more = st.get("end") == "max_steps" and (ms is None or ms > int(st.get("step") or 0))
        if st.get("state") == "done" and not more:
            if comm.Get_rank() == 0:
                print(f"{out}: already done, nothing to do")
            return 0
    simulation.setup_logging(comm)
    try:
        sim = simulation.Simulation(cfg, out, comm, resume=args.resume)
        return sim.run()
    except ConfigError:
        raise
    except Exception as e:  # any rank: say who and what, mark the job failed, take the job down
        rank = comm.Get_rank()
        msg = f"{type(e).__name__}: {e}".replace("\n", " ")
        sys.stderr.write(f"[rank {rank}] ERROR {msg}\n")
        if os.environ.get("HPC_SPHDEM_TRACEBACK"):
            traceback.print_exc()
        try:
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, f"status.json.rank{rank}"), "w") as fh:
                json.dump({"state": "failed", "reason": f"rank {rank}: {msg}", "updated": time.time()}, fh)
            os.replace(os.path.join(out, f"status.json.rank{rank}"), os.path.join(out, "status.json"))
        except OSError:
            pass
        sys.stderr.flush()
        if comm.Get_size() > 1:
            comm.Abort(3)
        return 3


def build_parser():
    p = argparse.ArgumentParser(prog="hpc-sphdem", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run one scene (under mpirun for several ranks)")
    r.add_argument("scene", help="scene YAML")
    r.add_argument("--out", help="output folder (default runs/<scene>)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set sph.cfl=0.1")
    r.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.h5 if present")
    r.add_argument("--threads", type=int, help="numba threads per rank")
    r.set_defaults(func=_run)
    for mod in ("hpc_sphdem.campaign.cli", "hpc_sphdem.validation.cli", "hpc_sphdem.render"):
        try:
            m = __import__(mod, fromlist=["add_subparsers"])
        except ImportError:
            continue
        m.add_subparsers(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        # a scene error found at build time is raised on every rank: say it once
        mpi = sys.modules.get("mpi4py.MPI")
        if mpi is None or not mpi.Is_initialized() or mpi.COMM_WORLD.Get_rank() == 0:
            sys.stderr.write(f"error: {e}\n")
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
