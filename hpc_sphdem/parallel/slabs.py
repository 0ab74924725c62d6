"""x-slab domain decomposition: halo exchange, migration, periodic wrap and rebalancing.

One rank is just the case N = 1: its left and right neighbours are itself, with a shift of +-Lx
when x is periodic, so a serial run goes through exactly the code path of a parallel one.
Exchanges use mpi4py's buffer API (non-blocking, no pickling); a message to oneself is a copy.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI


class SlabError(RuntimeError):
    pass


class Halo:
    """Which owned particles were sent where, so that later fields follow the same route."""

    def __init__(self, domain, send_idx, n_owned, n_recv):
        self.domain = domain
        self.send_idx = send_idx  # [to_left, to_right] index arrays into the owned arrays
        self.n_owned = n_owned
        self.n_recv = n_recv  # [from_left, from_right]
        self.n_ghost = int(n_recv[0] + n_recv[1])

    @property
    def n_total(self):
        return self.n_owned + self.n_ghost

    def combine(self, owned, shift=False):
        """owned field (n_owned, ...) -> combined [owned, ghosts from left, ghosts from right]."""
        d = self.domain
        out = np.empty((self.n_total,) + owned.shape[1:], dtype=owned.dtype)
        out[: self.n_owned] = owned[: self.n_owned]
        bufs = [owned[self.send_idx[0]], owned[self.send_idx[1]]]
        if shift:
            bufs[0] = bufs[0] + d.shift_to_left
            bufs[1] = bufs[1] + d.shift_to_right
        recv = [out[self.n_owned: self.n_owned + self.n_recv[0]],
                out[self.n_owned + self.n_recv[0]:]]
        d.exchange(bufs, recv)
        return out

    def refresh(self, combined):
        """Refresh the ghost rows of a combined field from the owners' current values."""
        d = self.domain
        bufs = [np.ascontiguousarray(combined[self.send_idx[0]]),
                np.ascontiguousarray(combined[self.send_idx[1]])]
        no = self.n_owned
        recv = [combined[no: no + self.n_recv[0]], combined[no + self.n_recv[0]:]]
        d.exchange(bufs, recv)
        return combined


class SlabDomain:
    def __init__(self, comm, x0, x1, periodic, halo_width):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.x0 = float(x0)
        self.x1 = float(x1)
        self.length = self.x1 - self.x0
        self.periodic = bool(periodic)
        self.halo_width = float(halo_width)
        self.bounds = np.linspace(self.x0, self.x1, self.size + 1)
        self._neighbours()
        self.check_widths()

    # -- topology ---------------------------------------------------------------------------
    def _neighbours(self):
        r, n = self.rank, self.size
        self.left = r - 1 if r > 0 else (n - 1 if self.periodic else MPI.PROC_NULL)
        self.right = r + 1 if r < n - 1 else (0 if self.periodic else MPI.PROC_NULL)
        # a ghost sent to the left neighbour is seen there shifted by +Lx if it crosses the seam
        self.shift_to_left = self.length if (self.periodic and r == 0) else 0.0
        self.shift_to_right = -self.length if (self.periodic and r == n - 1) else 0.0

    def check_widths(self):
        widths = np.diff(self.bounds)
        if widths.min() < self.halo_width * (1.0 + 1e-9):
            raise SlabError(
                f"backend.ranks: a slab of {widths.min():.4g} is narrower than the halo width "
                f"{self.halo_width:.4g}; use fewer ranks (at most {int(self.length // self.halo_width)})")

    @property
    def lo(self):
        return self.bounds[self.rank]

    @property
    def hi(self):
        return self.bounds[self.rank + 1]

    # -- point-to-point ---------------------------------------------------------------------
    def exchange(self, send, recv):
        """send = [to_left, to_right] arrays, recv = [from_left, from_right] pre-sized views."""
        comm = self.comm
        if self.size == 1:
            # to_left goes to myself and arrives as "from right", and vice versa
            if self.periodic:
                recv[1][...] = send[0]
                recv[0][...] = send[1]
            return
        reqs = []
        tmp = []
        for k, (src, dst) in enumerate(((self.left, self.right), (self.right, self.left))):
            # k = 0: receive from left what left sent to its right; k = 1: from right
            buf = np.empty_like(recv[k]) if not recv[k].flags.c_contiguous else recv[k]
            tmp.append(buf)
            if src != MPI.PROC_NULL and buf.size:
                reqs.append(comm.Irecv(buf, source=src, tag=10 + k))
        for k, dst in enumerate((self.left, self.right)):
            s = np.ascontiguousarray(send[k])
            if dst != MPI.PROC_NULL and s.size:
                reqs.append(comm.Isend(s, dest=dst, tag=10 + (1 - k)))
        MPI.Request.Waitall(reqs)
        for k in range(2):
            if tmp[k] is not recv[k]:
                recv[k][...] = tmp[k]

    def exchange_counts(self, n_left, n_right):
        if self.size == 1:
            return (n_right, n_left) if self.periodic else (0, 0)
        send = np.array([n_left, n_right], dtype=np.int64)
        got = np.zeros(2, dtype=np.int64)
        reqs = []
        if self.left != MPI.PROC_NULL:
            reqs.append(self.comm.Irecv(got[0:1], source=self.left, tag=1))
            reqs.append(self.comm.Isend(send[0:1], dest=self.left, tag=2))
        if self.right != MPI.PROC_NULL:
            reqs.append(self.comm.Irecv(got[1:2], source=self.right, tag=2))
            reqs.append(self.comm.Isend(send[1:2], dest=self.right, tag=1))
        MPI.Request.Waitall(reqs)
        return int(got[0]), int(got[1])

    # -- halos ------------------------------------------------------------------------------
    def make_halo(self, x):
        w = self.halo_width
        to_left = np.flatnonzero(x < self.lo + w) if self.left != MPI.PROC_NULL else np.empty(0, np.int64)
        to_right = np.flatnonzero(x >= self.hi - w) if self.right != MPI.PROC_NULL else np.empty(0, np.int64)
        n_from_left, n_from_right = self.exchange_counts(len(to_left), len(to_right))
        return Halo(self, [to_left, to_right], len(x), [n_from_left, n_from_right])

    # -- migration --------------------------------------------------------------------------
    def wrap(self, x):
        if self.periodic:
            if x.ndim == 1 and x.dtype == np.float64 and x.flags.c_contiguous:
                from hpc_sphdem.kernels.host import wrap_periodic

                wrap_periodic(x, self.x0, self.length)  # one pass, the same floor modulo
            else:
                x[...] = self.x0 + np.mod(x - self.x0, self.length)
        return x

    def migrate(self, fields, xkey="x"):
        """Move particles that left [lo, hi) to their neighbours; repeats until all are home.

        fields: dict name -> owned array (first axis particles); returns the new dict.
        """
        if self.size == 1:  # nowhere to go: the periodic wrap is all
            self.wrap(fields[xkey])
            return fields
        for _ in range(self.size + 1):
            x = self.wrap(fields[xkey])
            go_left = (x < self.lo) if self.left != MPI.PROC_NULL else np.zeros(len(x), bool)
            go_right = (x >= self.hi) if self.right != MPI.PROC_NULL else np.zeros(len(x), bool)
            if self.size == 1:
                go_left[:] = False
                go_right[:] = False
            moving = int(go_left.sum() + go_right.sum())
            total = self.comm.allreduce(moving, op=MPI.SUM) if self.size > 1 else moving
            if total == 0:
                return fields
            il = np.flatnonzero(go_left)
            ir = np.flatnonzero(go_right)
            keep = ~(go_left | go_right)
            nl, nr = self.exchange_counts(len(il), len(ir))
            new = {}
            for k, a in fields.items():
                recv = [np.empty((nl,) + a.shape[1:], a.dtype), np.empty((nr,) + a.shape[1:], a.dtype)]
                self.exchange([a[il], a[ir]], recv)
                new[k] = np.concatenate([a[keep], recv[0], recv[1]])
            fields = new
        raise SlabError("migration did not settle: a particle moved further than the slabs allow")

    # -- rebalancing ------------------------------------------------------------------------
    def rebalance(self, x, bins=4096):
        """New slab bounds from the global particle count along x (equal counts per rank)."""
        if self.size == 1:
            return False
        hist, edges = np.histogram(x, bins=bins, range=(self.x0, self.x1))
        hist = hist.astype(np.int64)
        self.comm.Allreduce(MPI.IN_PLACE, hist, op=MPI.SUM)
        cum = np.concatenate([[0], np.cumsum(hist)])
        total = cum[-1]
        new = np.empty(self.size + 1)
        new[0], new[-1] = self.x0, self.x1
        for r in range(1, self.size):
            k = np.searchsorted(cum, total * r / self.size)
            new[r] = edges[min(k, bins)]
        # keep every slab at least one halo wide
        minw = self.halo_width * 1.001
        for r in range(1, self.size + 1):
            new[r] = max(new[r], new[r - 1] + minw) if r < self.size else new[r]
        for r in range(self.size - 1, 0, -1):
            new[r] = min(new[r], new[r + 1] - minw)
        if np.allclose(new, self.bounds, rtol=0, atol=1e-12 * self.length):
            return False
        self.bounds = new
        self.check_widths()
        return True
