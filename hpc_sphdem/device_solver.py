"""DeviceSolver: the Solver with its particles resident on the GPU for the whole run.

The particle arrays of the rank's slab live on the device from ``distribute`` on. One step runs
there end to end: halo strips are picked by an ordered compaction, cell lists are built by the
device counting sort of kernels.cuda, the fields are gathered into cell order, the Tait pressure,
the Adami extrapolation, the SPS stress and the rates run as kernels, the rates go back to
owned order, wall and grain force sums are per-body reductions in a fixed order, the two
symplectic stages and shifting are element-wise kernels, grain member rows are placed from the
rigid-body state by a kernel, and the periodic wrap / migration happen on the device.

What crosses to the host (counted by ``Transfers``, reported at the end of a run):
  * halo:      2 strip counts per evaluation; with several ranks the packed strips (the rows
               within the halo width of the slab ends) go down, through MPI, and up again;
               one rank copies its periodic strips on the device.
  * reduction: bounding box + solid count (5 doubles), dt maxima (2), wall forces (2 a wall),
               grain sums (7 a grain) per evaluation.
  * grain:     the rigid bodies, the DEM contacts and their history are on the device too
               (hpc_sphdem.device_grains); per evaluation the per-grain hydrodynamic sums go
               down for the Allreduce and their totals come back (``reduction``); the host's
               grain arrays are copied down only when host code reads them (output schedule).
  * migration: leaving counts per pass; with several ranks the leaving rows.
  * output:    the whole particle state, only when the host reads ``solver.p`` (timeseries,
               snapshots, checkpoints, diagnostics), once per step at most.
"""
from __future__ import annotations

import math

import numpy as np
from mpi4py import MPI
from numba import cuda

from hpc_sphdem.config.schema import ConfigError
from hpc_sphdem.kernels import cuda as kc
from hpc_sphdem.kernels import cuda_resident as kr
from hpc_sphdem.particles import FIELDS, FLUID, GRAIN, WALL, ParticleSet
from hpc_sphdem.grains import no_stresslet_unless_due
from hpc_sphdem.solver import Rates, Solver

TPB = kc.TPB
_blocks = kc._blocks
STATE = tuple(FIELDS) + ("p_solid",)


class DeviceHalo:
    """Device twin of parallel.slabs.Halo: send index arrays live on the device."""

    def __init__(self, send_idx, n_send, n_owned, n_recv):
        self.send_idx = send_idx
        self.n_send = n_send
        self.n_owned = n_owned
        self.n_recv = n_recv
        self.n_ghost = int(n_recv[0] + n_recv[1])

    @property
    def n_total(self):
        return self.n_owned + self.n_ghost


class DeviceSolver(Solver):
    def __init__(self, cfg, scene, arch, timers=None):
        super().__init__(cfg, scene, arch, timers)
        unsupported = [what for what, on in (
            ("free-surface scenes", getattr(self.phys, "free_surface", False)),
            ("free-slip walls", getattr(self, "slip_walls", None) is not None)) if on]
        if unsupported:
            raise ConfigError(f"backend.arch=cuda: {' and '.join(unsupported)} run on the CPU "
                              f"backend only for now; use backend.arch=cpu")
        self.xfer = kr.Transfers()
        self.d = {}
        self.n = 0
        self._host = None
        self._host_stale = False
        self._segments = {}
        self.d_params = self.xfer.up(self.params, "setup")
        self.d_wall_planes = self.xfer.up(self.wall_planes, "setup")
        self._dummy = self.xfer.up(np.zeros(1), "setup")
        self._dummy2 = self.xfer.up(np.zeros((1, 2)), "setup")
        self._no_rows = cuda.device_array(0, np.int8)
        self._grain_outline_d = None
        self._surface_d = None  # the pairwise continuation's tables (Solver.surface), on the device
        if self.grains is not None:
            # rigid bodies, contacts and their history on the device from here on
            from hpc_sphdem.device_grains import DeviceGrainSet

            DeviceGrainSet.adopt(self.grains, self.xfer)

    # -- the host mirror ----------------------------------------------------------------------
    @property
    def p(self):
        """The particles on the host (copied down when the device has moved on: output)."""
        if self._host_stale:
            self._host = ParticleSet({k: self.xfer.down(self.d[k], "output") for k in FIELDS})
            self._host_stale = False
        return self._host

    @p.setter
    def p(self, ps):
        self._host = ps
        self._host_stale = False
        if ps is None:
            self.d = {}
            self.n = 0
            return
        n = len(ps)
        self.n = n
        keep = self.d.get("p_solid")
        self.d = {k: self._up(ps.a[k], "setup") for k in FIELDS}
        ps_solid = np.zeros(n) if keep is None or keep.shape[0] != n else None
        self.d["p_solid"] = self._up(ps_solid, "setup") if ps_solid is not None else keep
        self._order_changed()

    @property
    def p_solid(self):
        return self.xfer.down(self.d["p_solid"], "output") if self.n else np.zeros(0)

    @p_solid.setter
    def p_solid(self, v):
        self.d["p_solid"] = self._up(np.asarray(v, float), "setup")

    def _up(self, a, cat):
        a = np.ascontiguousarray(a)
        if a.size == 0:
            return cuda.device_array(a.shape, a.dtype)
        return self.xfer.up(a, cat)

    def distribute(self, particles: ParticleSet):
        super().distribute(particles)
        self.p = self._host  # the base class wrapped x on the host copy: upload it again

    def _order_changed(self):
        self._segments = {}

    def transfer_report(self, steps):
        c, b = self.xfer.snapshot()
        s = max(int(steps), 1)
        parts = [f"{k} {c[k] / s:.1f} copies {b[k] / s:.0f} B" for k in kr.Transfers.CATEGORIES
                 if k != "setup" and c[k]]
        where = ("; rigid bodies and DEM contacts on the device" if self.grains is not None
                 and hasattr(self.grains, "device_array") else "")
        return (f"cuda device-resident: host<->device per step over {steps} steps: "
                + ("; ".join(parts) if parts else "none")
                + f" (set-up {c['setup']} copies, {b['setup']} B){where}")

    # -- building blocks ------------------------------------------------------------------------
    def _empty(self, n, dtype=np.float64):
        return cuda.device_array(max(int(n), 0), dtype)

    def _compact(self, flag, cat):
        return kr.compact(flag, self.xfer, cat)

    def _make_halo(self):
        dom = self.domain
        n = self.n
        w = dom.halo_width
        use_lo = dom.left != MPI.PROC_NULL
        use_hi = dom.right != MPI.PROC_NULL
        f_lo = self._empty(n, np.int8)
        f_hi = self._empty(n, np.int8)
        if n:
            kr.below_above_k[_blocks(n), TPB](self.d["x"], dom.lo + w, dom.hi - w, use_lo, use_hi,
                                              f_lo, f_hi)
        to_left, nl = self._compact(f_lo, "halo")
        to_right, nr = self._compact(f_hi, "halo")
        got = dom.exchange_counts(nl, nr)
        return DeviceHalo([to_left, to_right], [nl, nr], n, list(got))

    def _exchange(self, halo, bufs, dtype, on_host=False):
        """bufs = device [to_left, to_right] strips -> [from_left, from_right]: device arrays,
        or host arrays with ``on_host`` (the caller copies them where they belong)."""
        dom = self.domain
        nl, nr = halo.n_recv
        if dom.size == 1:
            # to_left goes to myself and arrives as "from right", and vice versa (slabs.exchange)
            if not dom.periodic:
                return (np.empty(0, dtype),) * 2 if on_host else (self._empty(0, dtype),) * 2
            if on_host:
                return bufs[1].copy_to_host(), bufs[0].copy_to_host()
            return bufs[1], bufs[0]
        send = [self.xfer.down(b, "halo") if b.shape[0] else np.empty(0, dtype) for b in bufs]
        recv = [np.empty(nl, dtype), np.empty(nr, dtype)]
        dom.exchange(send, recv)
        if on_host:
            return recv
        out = []
        for r in recv:
            d = self._empty(len(r), dtype)
            self.xfer.up_into(d, r, "halo")
            out.append(d)
        return out

    def _rows_of(self, want):
        """Rows of kind ``want`` in ascending index and their count (device), kept with the
        segments until the rows change."""
        key = ("rows", want)
        got = self._segments.get(key)
        if got is None:
            flag = self._empty(self.n, np.int8)
            if self.n:
                kr.kind_flag_k[_blocks(self.n), TPB](self.d["kind"], want, flag)
            got = self._compact(flag, "reduction")
            self._segments[key] = got
        return got

    def _segments_of(self, want, nseg):
        """Rows of kind ``want`` grouped by body, ascending index within a body (device)."""
        key = (want, nseg)
        seg = self._segments.get(key)
        if seg is not None:
            return seg
        idx, m = self._rows_of(want)
        start = self._empty(nseg + 1, np.int64)
        rows = self._empty(m, np.int64)
        if m:
            keyf = self._empty(m)
            zeros = self._empty(m)
            kr.segment_key_k[_blocks(m), TPB](self.d["body"], idx, keyf, zeros)
            cell = self._empty(m, np.int64)
            perm = self._empty(m, np.int64)
            kc.cell_sort(keyf, zeros, 0.0, 0.0, 1.0, nseg, 1, cell, start, perm)
            kc.gather(idx, perm, rows)
        else:
            kc._fill_k[_blocks(nseg + 1), TPB](start, 0)
        seg = (rows, start)
        self._segments[key] = seg
        return seg

    def _grain_state(self, g, *names):
        if hasattr(g, "device_array"):  # a DeviceGrainSet: the state is already there
            return [g.device_array(nm) for nm in names]
        return [self.xfer.up(np.ascontiguousarray(getattr(g, nm), float), "grain") for nm in names]

    # -- one evaluation -------------------------------------------------------------------------
    def _combined(self, halo):
        """The nine fields the rates read, as combined [owned, ghosts] device arrays."""
        dom = self.domain
        d = self.d
        n, nt = halo.n_owned, halo.n_total
        names = ("x", "y", "vx", "vy", "rho", "kind", "mass", "vol", "body")
        C = {nm: self._empty(nt, d[nm].dtype) for nm in names}
        local = dom.size == 1
        to_left, to_right = halo.send_idx
        if nt:
            kr.combine_k[_blocks(nt if local else n), TPB](
                n, local, to_right, dom.shift_to_right, to_left, dom.shift_to_left,
                *(d[nm] for nm in names), *(C[nm] for nm in names))
        if not local:
            # MPI: pack each strip of all nine fields in one launch; only the strips cross
            packed = []
            for k, sh in enumerate((dom.shift_to_left, dom.shift_to_right)):
                idx = halo.send_idx[k]
                bufs = {nm: self._empty(idx.shape[0], d[nm].dtype) for nm in names}
                if idx.shape[0]:
                    kr.pack_k[_blocks(idx.shape[0]), TPB](idx, sh, *(d[nm] for nm in names),
                                                          *(bufs[nm] for nm in names))
                packed.append(bufs)
            nl = halo.n_recv[0]
            for nm in names:
                recv = self._exchange(halo, [packed[0][nm], packed[1][nm]], d[nm].dtype,
                                      on_host=True)
                self.xfer.up_into(C[nm][n:n + nl], recv[0], "halo")
                self.xfer.up_into(C[nm][n + nl:nt], recv[1], "halo")
        return C

    def _combined1(self, halo, name):
        """One more field as a combined [owned, ghosts] device array (an unshifted one)."""
        dom = self.domain
        a = self.d[name]
        n, nt = halo.n_owned, halo.n_total
        out = self._empty(nt, a.dtype)
        local = dom.size == 1
        to_left, to_right = halo.send_idx
        if nt:
            kr.combine1_k[_blocks(nt if local else n), TPB](n, local, to_right, to_left, a, out)
        if not local:
            strips = []
            for idx in halo.send_idx:
                b = self._empty(idx.shape[0], a.dtype)
                if idx.shape[0]:
                    kr.gather_off_k[_blocks(idx.shape[0]), TPB](a, idx, b, 0)
                strips.append(b)
            recv = self._exchange(halo, strips, a.dtype, on_host=True)
            nl = halo.n_recv[0]
            self.xfer.up_into(out[n:n + nl], recv[0], "halo")
            self.xfer.up_into(out[n + nl:nt], recv[1], "halo")
        return out

    def _refresh3(self, halo, inv, a1, a2, a3):
        """Ghost rows of three sorted-order fields from their owners (Halo.refresh via perm)."""
        n = halo.n_owned
        if self.domain.size == 1:
            ng = halo.n_ghost
            if ng:
                kr.refresh_local_k[_blocks(ng), TPB](inv, n, halo.send_idx[1], halo.send_idx[0],
                                                     a1, a2, a3)
            return
        packed = []
        for idx in halo.send_idx:
            bufs = [self._empty(idx.shape[0]) for _ in range(3)]
            if idx.shape[0]:
                kr.pack3_sorted_k[_blocks(idx.shape[0]), TPB](inv, idx, a1, a2, a3, *bufs)
            packed.append(bufs)
        got = [self._exchange(halo, [packed[0][c], packed[1][c]], np.float64) for c in range(3)]
        row = n
        for side in range(2):
            m = got[0][side].shape[0]
            if m:
                kr.put3_sorted_k[_blocks(m), TPB](inv, row, got[0][side], got[1][side],
                                                  got[2][side], a1, a2, a3)
            row += m

    def evaluate(self, t, half_step=False):
        k = self.k
        ph = self.phys
        d = self.d
        n = self.n
        halo = self._make_halo()
        nt = halo.n_total
        C = self._combined(halo)
        spin_c = self._combined1(halo, "spin") if ph.spin else None
        # cell lists over the combined box: bounds and the solid count in one reduction
        box = self._empty(5)
        kr.bbox_init_k[1, 1](box)
        if nt:
            kr.bbox_k[_blocks(nt), TPB](C["x"], C["y"], C["kind"], box)
        xmin, xmax, ymin, ymax, nsolid = self.xfer.down(box, "reduction")
        cs = 2.0 * ph.h
        x0 = xmin - 1e-9 * cs if nt else 0.0
        y0 = ymin - 1e-9 * cs if nt else 0.0
        ncx = max(1, int((xmax - x0) / cs) + 1) if nt else 1
        ncy = max(1, int((ymax - y0) / cs) + 1) if nt else 1
        if ncx * ncy > 8 * max(nt, 1) + 1024:
            # a few particles spread far apart (grains with no fluid): coarser cells are enough
            cs = max(cs, math.sqrt((xmax - x0 + cs) * (ymax - y0 + cs) / max(nt, 1)))
            ncx = max(1, int((xmax - x0) / cs) + 1)
            ncy = max(1, int((ymax - y0) / cs) + 1)
        cell = self._empty(nt, np.int64)
        start = self._empty(ncx * ncy + 1, np.int64)
        perm = self._empty(nt, np.int64)
        k.cell_sort(C["x"], C["y"], x0, y0, 1.0 / cs, ncx, ncy, cell, start, perm)
        inv = self._empty(nt, np.int64)
        names = ("cell", "x", "y", "vx", "vy", "rho", "kind", "mass", "vol", "body", "own")
        S = {nm: self._empty(nt, (cell if nm == "cell" else np.zeros(0, np.int8) if nm == "own"
                                  else C[nm]).dtype) for nm in names}
        acc_sx, acc_sy, omega_s = self._empty(nt), self._empty(nt), self._empty(nt)
        if nt:
            kr.gather_sorted_k[_blocks(nt), TPB](perm, n, cell, *(C[nm] for nm in names[1:-1]),
                                                 *(S[nm] for nm in names), inv)
            if self.grains is not None:
                gpos, gacc, galpha, gom = self._grain_state(self.grains, "pos", "acc", "alpha",
                                                            "omega")
                period = float(self.grains.period_x)
            else:
                gpos, gacc, galpha, gom = self._dummy2, self._dummy2, self._dummy, self._dummy
                period = 0.0
            kr.solid_acc_k[_blocks(nt), TPB](S["kind"], S["body"], S["x"], S["y"], gpos, gacc,
                                             galpha, gom, period, acc_sx, acc_sy, omega_s)
        del C
        p_s = self._empty(nt)
        if nt:
            kr.tait_pressure_k[_blocks(nt), TPB](S["rho"], S["kind"], ph.rho0, ph.bcoeff, ph.gamma,
                                                 p_s)
        if nsolid > 0:
            pe, vex, vey = self._empty(nt), self._empty(nt), self._empty(nt)
            k.extrapolate_solids(S["x"], S["y"], S["vx"], S["vy"], S["rho"], p_s, S["kind"],
                                 S["own"], acc_sx, acc_sy, omega_s, S["cell"], start,
                                 ncx, ncy, self.d_params, pe, vex, vey)
            self._refresh3(halo, inv, pe, vex, vey)
        else:
            pe, vex, vey = p_s, S["vx"], S["vy"]
        # solids' density and mass before the SPS pass reads them (as Solver.evaluate)
        vol_s = self._empty(nt)
        if nt:
            kr.density_volume_k[_blocks(nt), TPB](pe, S["kind"], S["vol"], ph.rho0, ph.bcoeff,
                                                  ph.gamma, nsolid > 0, S["rho"], S["mass"], vol_s)
        txx = txy = tyy = self._dummy
        if ph.sps:
            txx, txy, tyy = self._empty(nt), self._empty(nt), self._empty(nt)
            k.velocity_gradient_sps(S["x"], S["y"], S["vx"], S["vy"], S["rho"], S["mass"],
                                    S["kind"], S["own"], S["cell"], start, ncx, ncy,
                                    self.d_params, txx, txy, tyy)
            self._refresh3(halo, inv, txx, txy, tyy)
        params = self.d_params
        if getattr(ph, "local_norm", False) and nt:
            # per sorted row after the params (Solver.local_viscosity_factors), ghosts refreshed
            # at the half step, this step's t_n values (Solver.local_viscosity_factors)
            m4 = self._empty(nt)
            if half_step and self.moments_tn is not None and self.moments_tn.shape[0] == n:
                kc.gather_owned(self.moments_tn, perm, n, m4)
            else:
                k.shear_moment(S["x"], S["y"], vol_s, S["own"], S["cell"], start, ncx, ncy,
                               self.d_params, m4)
                self.moments_tn = kc.scatter_rows(m4, perm, n, self._empty(n))
            self._refresh3(halo, inv, m4, m4, m4)
            npar = self.d_params.shape[0]
            params = self._empty(npar + nt)
            kr.visc_factors_k[_blocks(max(nt, npar)), TPB](m4, float(ph.shear_moment0), npar,
                                                           self.d_params, params)
        if ph.pairwise and nt:
            # the solids' depths and surface normals after the params (Solver.surface_rows)
            if self._surface_d is None:
                self._surface_d = [self.xfer.up(np.ascontiguousarray(t), "setup")
                                   for t in self.surface]
            gang = (self._grain_state(self.grains, "angle")[0] if self.grains is not None
                    else self._dummy)
            npar = params.shape[0]
            ext = self._empty(npar + 4 * nt)
            kr.surface_rows_k[_blocks(max(nt, npar)), TPB](
                kc.gather(self._combined1(halo, "gid"), perm), S["kind"], S["body"],
                *self._surface_d, gang, npar, params, ext)
            params = ext
        outs = [self._empty(nt) for _ in range(6)]  # ax, ay, drho, gcx, gcy, vsig
        spin_s = dspin = None
        spin_args = ()
        if ph.spin:
            # the solids' spins continued from the fluid's (Solver.evaluate), ghosts refreshed
            spin_s, dspin = self._empty(nt), self._empty(nt)
            if nt:
                # no free-slip walls here (refused by __init__)
                k.extrapolate_spin(S["x"], S["y"], kc.gather(spin_c, perm), S["kind"], S["own"],
                                   S["cell"], start, ncx, ncy, self.d_params, self._no_rows,
                                   spin_s)
            if nsolid > 0:
                self._refresh3(halo, inv, spin_s, spin_s, spin_s)
            spin_args = (spin_s, dspin)
        k.fluid_rates(S["x"], S["y"], S["vx"], S["vy"], vex, vey, S["rho"], pe, S["mass"], vol_s,
                      S["kind"], S["own"], S["cell"], start, ncx, ncy, params, self.flags,
                      txx, txy, tyy, *outs, *spin_args)
        if self.n_walls:
            # the fluid's force on each wall: the backstop's reaction first, then the wall rows'
            wf_flat = cuda.device_array(2 * self.n_walls, np.float64)
            kc._fill_k[_blocks(2 * self.n_walls), TPB](wf_flat, 0.0)
            wf = wf_flat.reshape(self.n_walls, 2)
            if self.has_fluid and nt and ph.wall_backstop:
                kr.wall_backstop_k[_blocks(nt), TPB](S["kind"], S["own"], S["x"], S["y"],
                                                     S["mass"], self.d_wall_planes,
                                                     float(self.scene.dp), float(ph.c0 * ph.c0),
                                                     outs[0], outs[1], wf)
        self.grain_backstop_d = None
        g = self.grains
        outlined = getattr(g, "outline_r", None) is not None
        if ph.grain_backstop and self.has_fluid and nt and outlined:
            # the grains' fluid backstop (kernels/host.py: grain_backstop), its reaction by grain
            if self._grain_outline_d is None:
                self._grain_outline_d = [self.xfer.up(np.ascontiguousarray(v, float), "setup")
                                         for v in (g.shape_centre, g.bound_radius, g.outline_r)]
            gpos, gang = self._grain_state(g, "pos", "angle")
            self.grain_backstop_d = cuda.device_array((g.n, 7), np.float64)
            kc._fill_k[_blocks(7 * g.n), TPB](self.grain_backstop_d.reshape(7 * g.n), 0.0)
            kr.grain_backstop_k[_blocks(nt), TPB](S["kind"], S["own"], S["x"], S["y"], S["mass"],
                                                  gpos, gang, *self._grain_outline_d,
                                                  float(g.period_x), float(self.scene.dp),
                                                  float(ph.c0 * ph.c0), outs[0], outs[1],
                                                  self.grain_backstop_d)
        self.pair_moment_d = None
        self.fluid_virial = None
        if self.flags & kc._cpu.PAIR_MOMENTS and self.stresslet_due and nt:
            # the pair forces' moments (Solver.pair_moments), owned order
            mom = [self._empty(nt) for _ in range(4)]
            k.pair_moments(S["x"], S["y"], S["vx"], S["vy"], vex, vey,
                           spin_s if spin_s is not None else vex, S["rho"], pe, S["mass"], vol_s,
                           S["kind"], S["own"], S["cell"], start, ncx, ncy, params, self.flags,
                           *mom)
            self.pair_moment_d = [self._empty(n) for _ in range(4)]
            for src, dst in zip(mom, self.pair_moment_d):
                kc.scatter_rows(src, perm, n, dst)
            self.fluid_virial = self._fluid_moment_sums()
        elif self.flags & kc._cpu.PAIR_MOMENTS and self.stresslet_due:
            self.fluid_virial = np.zeros(4)  # no rows here: every rank reduces the same shape
        # back to owned order, with the solids' force (SPH mass x acceleration from the fluid)
        r = Rates()
        owned = [self._empty(n) for _ in range(6)]
        self.solid_fx_d, self.solid_fy_d = self._empty(n), self._empty(n)
        mx = self._empty(2)
        kr.zero2_k[1, 1](mx)
        if nt:
            kr.to_owned_k[_blocks(nt), TPB](perm, n, S["kind"], S["mass"], *outs, pe,
                                            float(ph.g[0]), float(ph.g[1]), *owned, d["p_solid"],
                                            self.solid_fx_d, self.solid_fy_d, mx)
        r.ax, r.ay, r.drho, r.gcx, r.gcy = owned[:5]  # owned[5]: vsig, reduced above
        r.dspin = None
        self.solid_torque_d = None
        if ph.spin:
            r.dspin = kc.scatter_rows(dspin, perm, n, self._empty(n))
            if nt:
                tq = self._empty(nt)
                kr.spin_torque_k[_blocks(nt), TPB](S["kind"], S["mass"], dspin, tq)
                self.solid_torque_d = kc.scatter_rows(tq, perm, n, self._empty(n))
        if "divr" in Rates.__slots__:
            r.divr = None  # the free-surface term: refused by __init__
        if self.n_walls:
            rows, wstart = self._segments_of(WALL, self.n_walls)
            kr.wall_sums_k[_blocks(self.n_walls), TPB](self.solid_fx_d, self.solid_fy_d, rows,
                                                        wstart, wf)
            r.wall_force = self.xfer.down(wf, "reduction")
        else:
            r.wall_force = np.zeros((1, 2))
        fmax, vsmax = self.xfer.down(mx, "reduction")
        r.fmax = float(fmax)
        r.vsig = np.array([vsmax])
        self.rates = r
        return r

    def _fluid_moment_sums(self):
        """Solver.fluid_virial on the device: the fluid rows' moments summed in two stages (up to
        1024 strided partial sums, then their total) with four numbers coming back; the host
        sums the same terms in another order (round-off apart)."""
        rows, _ = self._rows_of(FLUID)
        nb = max(1, min(1024, len(rows)))
        part = cuda.device_array((nb, 4), np.float64)
        out = cuda.device_array(4, np.float64)
        kr.strided_sums_k[_blocks(nb), TPB](*self.pair_moment_d, rows, part)
        kr.column_sums_k[1, 1](part, out)
        return self.xfer.down(out, "reduction")

    # -- grain hooks (GrainSet calls them when the solver has them) ------------------------------
    def grain_partial_sums(self, g):
        """Per-grain force, torque and stresslet moments of this rank's rows (n_grains x 7)."""
        rows, gstart = self._segments_of(GRAIN, g.n)
        out = cuda.device_array((g.n, 7), np.float64)
        (gpos,) = self._grain_state(g, "pos")
        kr.grain_sums_k[_blocks(g.n), TPB](self.solid_fx_d, self.solid_fy_d, self.d["x"],
                                           self.d["y"], rows, gstart, gpos, float(g.period_x), out)
        if getattr(self, "pair_moment_d", None) is not None:
            kr.grain_moment_sums_k[_blocks(g.n), TPB](*self.pair_moment_d, rows, gstart, out)
        if getattr(self, "solid_torque_d", None) is not None:
            # the spin form's torques on the grain rows' spins belong to the grain (Solver)
            kr.grain_torque_sums_k[_blocks(g.n), TPB](self.solid_torque_d, rows, gstart, out)
        out = self.xfer.down(out, "reduction")
        if getattr(self, "grain_backstop_d", None) is not None:
            out += self.xfer.down(self.grain_backstop_d, "reduction")
        return no_stresslet_unless_due(self, out)

    def place_grain_particles(self, g):
        if not self.n:
            return
        gpos, gang, gvel, gom = self._grain_state(g, "pos", "angle", "vel", "omega")
        d = self.d
        kr.place_grains_k[_blocks(self.n), TPB](d["kind"], d["body"], d["bx"], d["by"], gpos, gang,
                                                gvel, gom, float(g.period_x), d["x"], d["y"],
                                                d["vx"], d["vy"])

    # -- the symplectic step --------------------------------------------------------------------
    def advance(self):
        """Solver.advance with every particle update on the device."""
        d = self.d
        n = self.n
        r0, dt = self.start_step()
        n_sub = self.n_sub
        g = self.phys.g
        hd = 0.5 * dt
        prev = [self._empty(n) for _ in range(5)]  # x, y, vx, vy, rho at t^n
        if n:
            kr.half_step_k[_blocks(n), TPB](d["kind"], hd, float(g[0]), float(g[1]), r0.ax, r0.ay,
                                            r0.drho, d["x"], d["y"], d["vx"], d["vy"], d["rho"],
                                            *prev)
        self._host_stale = True
        if self.grains is not None:
            self.grains.half_step(self, hd)
        spin_n = None
        if self.phys.spin and n:
            spin_n = self._empty(n)
            kc._copy_k[_blocks(n), TPB](d["spin"], spin_n, n)
            kr.spin_step_k[_blocks(n), TPB](d["kind"], hd / self.phys.spin_l2, r0.dspin, spin_n,
                                            d["spin"])
        r = self.evaluate(self.t + hd, half_step=True)
        self.half_rates = r
        if self.grains is not None:
            if n_sub == 1:
                self.grains.absorb(self, r, commit=True, dt_hist=dt)
            else:  # dem.substeps: full_step sub-cycles the rigid bodies and contacts
                self.grains.absorb(self, r, commit=True, dt_hist=dt, contacts=False)
        if spin_n is not None:
            kr.spin_step_k[_blocks(n), TPB](d["kind"], dt / self.phys.spin_l2, r.dspin, spin_n,
                                            d["spin"])
        shift = self.phys.shifting_A * self.phys.h if self.phys.shifting else 0.0
        if n:
            kr.full_step_k[_blocks(n), TPB](d["kind"], dt, float(g[0]), float(g[1]), shift, r.ax,
                                            r.ay, r.drho, r.gcx, r.gcy, d["x"], d["y"], d["vx"],
                                            d["vy"], d["rho"], *prev)
        if self.grains is not None:
            if n_sub == 1:
                self.grains.full_step(self, dt)
            else:
                self.grains.full_step(self, dt, n_sub, r)
        self.t += dt
        self.step += 1
        self.rates = None
        self._migrate()
        rb = self.cfg["backend"]["rebalance_every"]
        if rb and self.step % rb == 0 and self.domain.size > 1:
            x = self.xfer.down(self.d["x"], "migration") if self.n else np.zeros(0)
            if self.domain.rebalance(x):
                self._migrate()
        self._host_stale = True
        return dt

    # -- migration ------------------------------------------------------------------------------
    def _migrate(self):
        """SlabDomain.migrate on the device: wrap, then move leaving rows (in repeated passes)."""
        dom = self.domain
        for _ in range(dom.size + 1):
            n = self.n
            if dom.periodic and n:
                kr.wrap_k[_blocks(n), TPB](self.d["x"], dom.x0, dom.length)
            if dom.size == 1:
                return
            f_lo, f_hi, f_keep = (self._empty(n, np.int8) for _ in range(3))
            if n:
                kr.leaving_k[_blocks(n), TPB](self.d["x"], dom.lo, dom.hi,
                                              dom.left != MPI.PROC_NULL,
                                              dom.right != MPI.PROC_NULL, f_lo, f_hi, f_keep)
            il, nl = self._compact(f_lo, "migration")
            ir, nr = self._compact(f_hi, "migration")
            total = dom.comm.allreduce(nl + nr, op=MPI.SUM)
            if total == 0:
                return
            keep, nk = self._compact(f_keep, "migration")
            gl, gr = dom.exchange_counts(nl, nr)
            new = {}
            for name in STATE:
                a = self.d[name]
                send = []
                for idx in (il, ir):
                    b = self._empty(idx.shape[0], a.dtype)
                    if idx.shape[0]:
                        kr.gather_off_k[_blocks(idx.shape[0]), TPB](a, idx, b, 0)
                    send.append(self.xfer.down(b, "migration") if idx.shape[0]
                                else np.empty(0, a.dtype))
                recv = [np.empty(gl, a.dtype), np.empty(gr, a.dtype)]
                dom.exchange(send, recv)
                out = self._empty(nk + gl + gr, a.dtype)
                if nk:
                    kr.gather_off_k[_blocks(nk), TPB](a, keep, out, 0)
                self.xfer.up_into(out[nk:nk + gl], recv[0], "migration")
                self.xfer.up_into(out[nk + gl:], recv[1], "migration")
                new[name] = out
            self.d = new
            self.n = nk + gl + gr
            self._order_changed()
        from hpc_sphdem.parallel.slabs import SlabError

        raise SlabError("migration did not settle: a particle moved further than the slabs allow")
