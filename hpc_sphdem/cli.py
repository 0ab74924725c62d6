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
    from hpc_sphdem import launch
    from hpc_sphdem.config import COMMON, load_scene_file
    from hpc_sphdem.io import run_folder


    # validate before MPI or numba start: bad input costs nothing and writes nothing
    cfg = load_scene_file(args.scene, args.set)
    if args.threads is not None:
        cfg["backend"]["threads"] = COMMON["backend"].fields["threads"].check("--threads", args.threads)
    if args.force and args.resume:
        raise ConfigError("--force and --resume: give one (--force moves the old run aside and "
                          "starts afresh, --resume continues it)")
    out = os.path.join("runs", cfg["scene"]) if args.out is None else args.out
    ident = run_folder.identity(cfg)
    plan = run_folder.check(out, cfg["scene"], ident["hash"], ident["resume_hash"], args.resume,
                            args.force, cfg["time"]["max_steps"])
    if plan.done:
        if _launcher_rank() == 0:
            print(f"{out}: already done, nothing to do")
        return 0
    if args.ranks is not None:
        return _launch(args, out, plan)
    launch.catch_stop_signals_early()  # valid input: from here a stop signal means checkpoint
    from mpi4py import MPI

    from hpc_sphdem import simulation

    comm = MPI.COMM_WORLD
    if plan.move:
        moved = None
        if comm.Get_rank() == 0:
            try:
                moved = run_folder.move_aside(out, plan)
            except ConfigError as e:
                moved = e
        moved = comm.bcast(moved) if comm.Get_size() > 1 else moved
        if isinstance(moved, Exception):
            raise moved
        if comm.Get_rank() == 0:
            print(f"{out}: the old run moved to {moved}")
    simulation.setup_logging(comm)
    try:
        sim = simulation.Simulation(cfg, out, comm, resume=args.resume and not plan.fresh)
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
                json.dump({"state": "failed", "reason": f"rank {rank}: {msg}", "updated": time.time(),
                           **ident}, fh)
            os.replace(os.path.join(out, f"status.json.rank{rank}"), os.path.join(out, "status.json"))
        except OSError:
            pass
        sys.stderr.flush()
        if comm.Get_size() > 1:
            comm.Abort(3)
        return 3


def _launch(args, out, plan) -> int:
    """--ranks N: this process starts mpirun and relays stop signals (hpc_sphdem.launch)."""
    from hpc_sphdem import launch
    from hpc_sphdem.campaign.environment import mpirun_prefix
    from hpc_sphdem.io import run_folder

    if not 1 <= args.ranks <= 100000:
        raise ConfigError(f"--ranks: must be an int in [1, 100000], got {args.ranks}")
    if any(k in os.environ for k in ("OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK")):
        raise ConfigError("--ranks: starts mpirun itself; run it without mpirun around it")
    if plan.move:
        print(f"{out}: the old run moved to {run_folder.move_aside(out, plan)}")
    return launch.supervise(mpirun_prefix(args.ranks) + launch.run_argv(args, out), out)


def _launcher_rank() -> int:
    """This process's rank as mpirun/srun announce it (MPI not initialised yet): 0 alone."""
    for k in ("OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK", "SLURM_PROCID"):
        if os.environ.get(k, "").isdigit():
            return int(os.environ[k])
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="hpc-sphdem", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run one scene (under mpirun for several ranks)")
    r.add_argument("scene", help="scene YAML")
    r.add_argument("--out", help="output folder (default runs/<scene>)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set sph.cfl=0.1")
    r.add_argument("--resume", action="store_true",
                   help="continue the run in OUT from its checkpoint (a new run if OUT holds none)")
    r.add_argument("--force", action="store_true",
                   help="OUT holds a run: move its files to a new folder OUT.old-N and start afresh")
    r.add_argument("--threads", type=int, help="numba threads per rank")
    r.add_argument("-n", "--ranks", type=int,
                   help="start this many ranks under mpirun; SIGTERM/SIGINT/SIGUSR1 to this "
                        "process make them checkpoint, and it exits 75 (timeout, resumable)")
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
        # a scene error is raised on every rank (before MPI starts or at build time): say it once
        mpi = sys.modules.get("mpi4py.MPI")
        if mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized():
            first = mpi.COMM_WORLD.Get_rank() == 0
        else:
            first = _launcher_rank() == 0
        if first:
            sys.stderr.write(f"error: {e}\n")
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
