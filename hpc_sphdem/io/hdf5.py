"""One HDF5 layout everywhere (DESIGN.md), written collectively with the 'mpio' driver.

    /            attrs: scene, hash, version, provenance (git commit, host, ranks, backend, Slurm ids)
    /config      attrs: yaml (the resolved scene), hash
    /timeseries/<name>        1-D, appended every few steps (rank 0 writes, all ranks resize)
    /snapshots/NNNNNN/<field> particle arrays, each rank its slice at an offset from an exclusive scan
    /diagnostics/...          scene diagnostics (summary attrs, profiles)
    /status                   attrs: state, reason, step, t

Checkpoints use the same writer with every field of the state (``write_checkpoint``), written to
a temporary name and renamed so a crash never leaves a half-written checkpoint behind.
"""
from __future__ import annotations

import os
import socket
import subprocess

import h5py
import numpy as np
from mpi4py import MPI

import hpc_sphdem

SNAPSHOT_FIELDS = ("x", "y", "vx", "vy", "rho", "p", "kind", "body", "gid")


def _git_commit():
    try:
        here = os.path.dirname(os.path.abspath(hpc_sphdem.__file__))
        return subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5).stdout.strip() or "unknown"
    except Exception:
        return "unknown"


def provenance(comm, backend_name):
    return {
        "version": hpc_sphdem.__version__,
        "git_commit": _git_commit(),
        "host": socket.gethostname(),
        "ranks": comm.Get_size(),
        "backend": backend_name,
        "slurm_job_id": os.environ.get("SLURM_JOB_ID", ""),
        "slurm_array_job_id": os.environ.get("SLURM_ARRAY_JOB_ID", ""),
        "slurm_array_task_id": os.environ.get("SLURM_ARRAY_TASK_ID", ""),
    }


def open_parallel(path, mode, comm):
    if comm.Get_size() == 1:
        return h5py.File(path, mode)
    return h5py.File(path, mode, driver="mpio", comm=comm)


def offsets(comm, n):
    """(offset of this rank, total) from an exclusive scan of the local counts."""
    off = comm.exscan(n) if comm.Get_size() > 1 else 0
    total = comm.allreduce(n) if comm.Get_size() > 1 else n
    return (off or 0), total


def write_distributed(group, name, local, comm, off, total):
    """Create dataset `name` (collective) and write this rank's rows at `off`."""
    local = np.ascontiguousarray(local)
    dset = group.create_dataset(name, shape=(total,) + local.shape[1:], dtype=local.dtype)
    if comm.Get_size() > 1:
        with dset.collective:
            dset[off: off + len(local)] = local
    elif total:
        dset[...] = local
    return dset


class RunFile:
    """The run's HDF5 file, open for the whole run (every rank holds the handle)."""

    def __init__(self, path, comm, resolved_yaml, scene_name, hash_, prov, info, resume=False):
        self.path = path
        self.comm = comm
        self.rank = comm.Get_rank()
        if resume and os.path.exists(path):
            self.f = open_parallel(path, "a", comm)
        else:
            self.f = open_parallel(path, "w", comm)
            f = self.f
            f.attrs["scene"] = scene_name
            f.attrs["hash"] = hash_
            for k, v in prov.items():
                f.attrs[k] = v
            cg = f.create_group("config")
            cg.attrs["yaml"] = resolved_yaml
            cg.attrs["hash"] = hash_
            ig = f.create_group("info")
            for k, v in info.items():
                if isinstance(v, (int, float, str, bool, np.integer, np.floating)):
                    ig.attrs[k] = v
            f.create_group("timeseries")
            f.create_group("snapshots")
            f.create_group("diagnostics")
            st = f.create_group("status")
            st.attrs["state"] = "running"
            st.attrs["reason"] = ""
        self.f.attrs["provenance_ranks_last"] = comm.Get_size()

    # -- timeseries -------------------------------------------------------------------------
    def append_timeseries(self, row: dict):
        """Append one row; all ranks call this with the same (already reduced) values."""
        g = self.f["timeseries"]
        for k, v in row.items():
            v = np.asarray(v, dtype=np.float64)
            if k not in g:
                # chunks allocated when the dataset grows, by every rank alike: a serial
                # (1-rank) file's default is to allocate them on first write, which only rank 0
                # does, so a run resumed on more ranks saw two different file sizes and failed
                # its first flush (MPI_File_set_size)
                dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
                dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
                g.create_dataset(k, shape=(0,) + v.shape, maxshape=(None,) + v.shape,
                                 dtype=np.float64, chunks=(256,) + v.shape, dcpl=dcpl)
            d = g[k]
            n = d.shape[0]
            d.resize(n + 1, axis=0)
            if self.rank == 0 or self.comm.Get_size() == 1:
                d[n] = v

    def truncate_timeseries(self, step):
        """On resume: drop rows written after the checkpoint's step (they will be recomputed)."""
        g = self.f["timeseries"]
        if "step" not in g:
            return
        steps = g["step"][...]
        keep = int(np.searchsorted(steps, step, side="right"))
        for k in g:
            if g[k].shape[0] > keep:
                g[k].resize(keep, axis=0)

    # -- snapshots --------------------------------------------------------------------------
    def write_snapshot(self, index, t, step, fields: dict):
        g = self.f["snapshots"]
        name = f"{index:06d}"
        if name in g:
            del g[name]
        sg = g.create_group(name)
        sg.attrs["t"] = t
        sg.attrs["step"] = step
        n = len(fields["x"])
        off, total = offsets(self.comm, n)
        for k in SNAPSHOT_FIELDS:
            write_distributed(sg, k, fields[k], self.comm, off, total)
        return total

    def set_status(self, state, reason="", **extra):
        st = self.f["status"]
        st.attrs["state"] = state
        st.attrs["reason"] = reason
        for k, v in extra.items():
            st.attrs[k] = v

    def flush(self):
        self.f.flush()

    def close(self):
        if self.f:
            self.f.close()
            self.f = None


def write_checkpoint(path, comm, state: dict, meta: dict, arrays_replicated: dict):
    """state: owned particle fields; meta: scalars; arrays_replicated: same on every rank."""
    tmp = path + ".tmp"
    f = open_parallel(tmp, "w", comm)
    try:
        n = len(state["x"])
        off, total = offsets(comm, n)
        counts = np.array(comm.allgather(n) if comm.Get_size() > 1 else [n], dtype=np.int64)
        pg = f.create_group("particles")
        for k, v in state.items():
            write_distributed(pg, k, v, comm, off, total)
        f.create_dataset("rank_counts", data=counts)
        rg = f.create_group("replicated")
        for k, v in arrays_replicated.items():
            rg.create_dataset(k, data=np.asarray(v))
        for k, v in meta.items():
            f.attrs[k] = v
    finally:
        f.close()
    comm.Barrier() if comm.Get_size() > 1 else None
    if comm.Get_rank() == 0:
        os.replace(tmp, path)
    comm.Barrier() if comm.Get_size() > 1 else None


def read_checkpoint(path, comm):
    """Returns (particle fields for this rank or None meaning 'all, filter yourself', meta, replicated)."""
    f = open_parallel(path, "r", comm)
    try:
        counts = f["rank_counts"][...]
        meta = dict(f.attrs)
        rep = {k: f["replicated"][k][...] for k in f["replicated"]}
        pg = f["particles"]
        if len(counts) == comm.Get_size():
            r = comm.Get_rank()
            off = int(counts[:r].sum())
            n = int(counts[r])
            fields = {k: pg[k][off: off + n] for k in pg}
            same_layout = True
        else:
            fields = {k: pg[k][...] for k in pg}
            same_layout = False
    finally:
        f.close()
    return fields, same_layout, meta, rep


def read_snapshot(path, index=-1):
    """Serial reader: a snapshot's fields sorted by global id (any rank count wrote it)."""
    with h5py.File(path, "r") as f:
        names = sorted(f["snapshots"])
        g = f["snapshots"][names[index]]
        order = np.argsort(g["gid"][...], kind="stable")
        out = {k: g[k][...][order] for k in g}
        out["t"] = g.attrs["t"]
        out["step"] = g.attrs["step"]
    return out
