"""Run under mpirun (tests/test_mpi.py): unit checks of SlabDomain.migrate / rebalance / halos.

Prints "SLABS-OK <rank>" on success; any failed assertion takes the whole job down (Abort).
"""
import sys
import traceback

import numpy as np
from mpi4py import MPI

from hpc_sphdem.parallel.slabs import SlabDomain

comm = MPI.COMM_WORLD
rank, size = comm.Get_rank(), comm.Get_size()


def gather_all(fields):
    parts = comm.allgather({k: v.copy() for k, v in fields.items()})
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def owner(bounds, x):
    return np.clip(np.searchsorted(bounds, x, side="right") - 1, 0, len(bounds) - 2)


def check_home(d, fields):
    x = fields["x"]
    assert ((x >= d.lo) & (x < d.hi)).all() or (rank == size - 1 and (x <= d.hi).all()), \
        (rank, d.lo, d.hi, x[(x < d.lo) | (x >= d.hi)])


def make(n, lo, hi, rng, gid0):
    x = rng.uniform(lo, hi, n)
    gid = gid0 + np.arange(n, dtype=np.int64)
    return {"x": x, "y": rng.uniform(0, 1, n), "gid": gid, "tag": gid * 3 + 1,
            "vec": np.stack([gid * 1.0, -gid * 1.0], axis=1), "kind": (gid % 3).astype(np.int8)}


def test_rebalance_moves_particles_two_ranks_in_one_go(periodic):
    assert size == 3
    d = SlabDomain(comm, 0.0, 3.0, periodic, 0.1)
    rng = np.random.default_rng(10 + rank)
    # nearly everything on rank 0: the new bounds both fall inside rank 0's old slab, so the
    # particles in its right third must travel two ranks (0 -> 2) in one migrate() call
    n = 300 if rank == 0 else 3
    f = make(n, d.lo, d.lo + 0.9 if rank == 0 else d.hi, rng, 1000 * rank)
    before = gather_all(f)
    old = d.bounds.copy()
    assert d.rebalance(f["x"])
    new = d.bounds.copy()
    assert np.all(np.diff(new) >= 0.1 * 1.001 - 1e-12), new
    assert new[2] < old[1], (old, new)  # two new bounds inside rank 0's old slab
    travels_two = owner(new, before["x"]) - owner(old, before["x"])
    assert (travels_two == 2).sum() > 0
    f = d.migrate(f)
    check_home(d, f)
    after = gather_all(f)
    o1, o2 = np.argsort(before["gid"]), np.argsort(after["gid"])
    for k in before:
        assert np.array_equal(before[k][o1], after[k][o2]), k  # nothing lost, duplicated or mixed
    counts = comm.allgather(len(f["x"]))
    assert max(counts) - min(counts) <= 0.05 * sum(counts) + 2, counts  # balanced
    # rebalancing the balanced set again changes (almost) nothing and moves nobody
    if d.rebalance(f["x"]):
        f2 = d.migrate(f)
        assert len(f2["x"]) == len(f["x"])


def test_migrate_across_the_periodic_seam():
    d = SlabDomain(comm, 0.0, 3.0, True, 0.1)
    rng = np.random.default_rng(20 + rank)
    f = make(50, d.lo, d.hi, rng, 1000 * rank)
    before = gather_all(f)
    # every particle jumps by up to +-1.9 slabs, many of them across the seam (x < 0 or >= 3)
    f["x"] = f["x"] + rng.uniform(-1.9, 1.9, len(f["x"]))
    moved = gather_all(f)
    f = d.migrate(f)
    check_home(d, f)
    assert ((f["x"] >= 0) & (f["x"] < 3.0)).all()
    after = gather_all(f)
    o1, o2 = np.argsort(before["gid"]), np.argsort(after["gid"])
    assert np.array_equal(before["gid"][o1], after["gid"][o2])
    assert np.allclose(np.mod(moved["x"][np.argsort(moved["gid"])], 3.0), after["x"][o2], rtol=0, atol=1e-12)
    assert np.array_equal(before["tag"][o1], after["tag"][o2])


def test_halo_images(periodic):
    d = SlabDomain(comm, 0.0, 3.0, periodic, 0.25)
    rng = np.random.default_rng(30 + rank)
    f = make(400, d.lo, d.hi, rng, 1000 * rank)
    halo = d.make_halo(f["x"])
    xc = halo.combine(f["x"], shift=True)
    gc = halo.combine(f["gid"])
    ghosts_x, ghosts_g = xc[halo.n_owned:], gc[halo.n_owned:]
    allf = gather_all(f)
    X, G = allf["x"], allf["gid"]
    # every ghost is a true particle (or its periodic image) within the halo width of the slab
    lut = dict(zip(G.tolist(), X.tolist()))
    for xg, g in zip(ghosts_x, ghosts_g):
        dx = xg - lut[int(g)]
        assert abs(dx) < 1e-12 or (periodic and abs(abs(dx) - 3.0) < 1e-12), (xg, g)
        assert d.lo - 0.25 - 1e-12 <= xg < d.lo or d.hi <= xg < d.hi + 0.25 + 1e-12, (rank, xg)
    # and every particle within the halo width of this slab (images included) is there
    want = set()
    for shift in ((-3.0, 0.0, 3.0) if periodic else (0.0,)):
        xs = X + shift
        near = ((xs >= d.lo - 0.25) & (xs < d.lo)) | ((xs >= d.hi) & (xs < d.hi + 0.25))
        want.update(zip(G[near].tolist(), np.round(xs[near], 12).tolist()))
    got = set(zip(ghosts_g.tolist(), np.round(ghosts_x, 12).tolist()))
    assert got == want, (rank, len(got), len(want))
    # refresh sends the owners' current values along the same route
    vals = np.concatenate([f["tag"].astype(float), np.zeros(halo.n_ghost)])
    halo.refresh(vals)
    tag = dict(zip(allf["gid"].tolist(), allf["tag"].tolist()))
    assert all(vals[halo.n_owned + i] == tag[int(g)] for i, g in enumerate(ghosts_g))


try:
    for periodic in (False, True):
        test_rebalance_moves_particles_two_ranks_in_one_go(periodic)
        test_halo_images(periodic)
    test_migrate_across_the_periodic_seam()
    comm.Barrier()
    print(f"SLABS-OK {rank}", flush=True)
except Exception:
    traceback.print_exc()
    sys.stdout.flush()
    sys.stderr.flush()
    comm.Abort(1)
