"""Element-wise, compaction, reduction and rigid-body kernels of the device-resident CUDA solver.

hpc_sphdem.device_solver.DeviceSolver keeps the particle arrays on the GPU for the whole run and
calls these next to the neighbour kernels of kernels.cuda. Each kernel repeats the numpy
statement of Solver / GrainSet it replaces, operation for operation, so that a device run stays
at round-off distance from a CPU run (tests/test_cuda_sim.py). Sums are taken in a fixed order
(one thread a segment, rows in ascending index, as np.bincount / np.add.at add them), never with
float atomics, so results do not depend on scheduling; float atomics are used only for min/max,
which are order-independent.

Every transfer between host and device goes through ``Transfers`` so that a run can report how
many copies and bytes cross per step, by purpose (halo, reduction, grain, migration, output).
"""
from __future__ import annotations

import math

import numpy as np
from numba import cuda

from hpc_sphdem.kernels import rows
from hpc_sphdem.sph import formulas as fm
from hpc_sphdem.kernels.cuda import (FLUID, GRAIN, SIMULATOR, TPB, _blocks, _copy_k, _device,
                                     _ker_opts, tait_density, tait_pressure)

__all__ = ["Transfers"]

# rows whose text the host solver's passes share (kernels/host.py)
_sorted_row = _device(rows.sorted_row)
_half_step_row = _device(rows.half_step_row)
_full_step_row = _device(rows.full_step_row)
_wall_backstop = _device(fm.wall_backstop)
_grain_backstop_row = _device(rows.rebind(rows.grain_backstop_row, grain_backstop=_device(
    rows.rebind(fm.grain_backstop, wall_backstop=_wall_backstop))))


class Transfers:
    """Host<->device copies by purpose: count and bytes, since the start and per step."""

    CATEGORIES = ("halo", "reduction", "grain", "migration", "output", "setup")

    def __init__(self):
        self.count = dict.fromkeys(self.CATEGORIES, 0)
        self.bytes = dict.fromkeys(self.CATEGORIES, 0)

    def up(self, host, cat):
        host = np.ascontiguousarray(host)
        self.count[cat] += 1
        self.bytes[cat] += host.nbytes
        return cuda.to_device(host)

    def up_into(self, dev, host, cat):
        """Copy host rows into an existing device array (or a slice of one)."""
        host = np.ascontiguousarray(host)
        if host.size == 0:
            return
        self.count[cat] += 1
        self.bytes[cat] += host.nbytes
        dev.copy_to_device(host)

    def down(self, dev, cat):
        self.count[cat] += 1
        self.bytes[cat] += dev.size * dev.dtype.itemsize
        return dev.copy_to_host()

    def snapshot(self):
        return dict(self.count), dict(self.bytes)


# -- element-wise ----------------------------------------------------------------------------
@cuda.jit(device=True)
def _branch(x, y, gpos, b, period):
    """Branch vector from grain b's centroid to (x, y), nearest periodic image (GrainSet.branch;
    floor(v + 1/2) for np.round: they differ only at exact halves of a period)."""
    rx = x - gpos[b, 0]
    ry = y - gpos[b, 1]
    if period > 0.0:
        rx -= period * math.floor(rx / period + 0.5)
    return rx, ry


@cuda.jit(**_ker_opts)
def gather_off_k(src, idx, dst, off):
    k = cuda.grid(1)
    if k < idx.shape[0]:
        dst[off + k] = src[idx[k]]


@cuda.jit(**_ker_opts)
def tait_pressure_k(rho, kind, rho0, bcoeff, gamma, p):
    """Solver: p_s = where(fluid, bcoeff ((rho / rho0)^gamma - 1), 0)."""
    i = cuda.grid(1)
    if i < rho.shape[0]:
        p[i] = tait_pressure(rho[i], rho0, bcoeff, gamma) if kind[i] == FLUID else 0.0


@cuda.jit(**_ker_opts)
def density_volume_k(pe, kind, vol, rho0, bcoeff, gamma, solids, rho, mass, vol_s):
    """With ``solids``: solids take the density of their extrapolated pressure (inverse Tait)
    and m = rho V; then every row's vol_s = m / rho (the rates' volume)."""
    i = cuda.grid(1)
    if i >= rho.shape[0]:
        return
    if solids and kind[i] != FLUID:
        r = tait_density(pe[i], rho0, bcoeff, gamma)
        rho[i] = r
        mass[i] = r * vol[i]
    vol_s[i] = mass[i] / rho[i]


@cuda.jit(**_ker_opts)
def wrap_k(x, x0, length):
    """np.mod(x - x0, L) + x0, numpy's floored modulo (fmod, then the divisor's sign)."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        v = x[i] - x0
        m = math.fmod(v, length)
        if m != 0.0 and (m < 0.0) != (length < 0.0):
            m += length
        x[i] = x0 + m


# -- compaction (ordered, so halos and migration keep the CPU's row order) --------------------
@cuda.jit(**_ker_opts)
def below_above_k(x, lo_w, hi_w, use_lo, use_hi, f_lo, f_hi):
    """Halo strips: f_lo = x < lo + w (to the left), f_hi = x >= hi - w (to the right)."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        f_lo[i] = 1 if (use_lo and x[i] < lo_w) else 0
        f_hi[i] = 1 if (use_hi and x[i] >= hi_w) else 0


@cuda.jit(**_ker_opts)
def leaving_k(x, lo, hi, use_lo, use_hi, f_lo, f_hi, f_keep):
    i = cuda.grid(1)
    if i < x.shape[0]:
        gl = use_lo and x[i] < lo
        gr = use_hi and x[i] >= hi
        f_lo[i] = 1 if gl else 0
        f_hi[i] = 1 if gr else 0
        f_keep[i] = 0 if (gl or gr) else 1


# One thread a chunk of CHUNK consecutive rows: count, one thread scans the chunk counts, then
# each chunk writes its indices in order. Three launches and no barriers. On a GPU the chunks are
# long (n / CHUNK threads still fill the device at millions of rows, and the one-thread scan over
# n / CHUNK counts stays short); on the simulator every thread and every syncthreads is a Python
# thread switch, so few threads of any length are what is cheap.
CHUNK = 64 if SIMULATOR else 2048


@cuda.jit(**_ker_opts)
def chunk_count_k(flag, chunk, counts):
    c = cuda.grid(1)
    if c >= counts.shape[0] - 1:
        return
    a = c * chunk
    b = min(a + chunk, flag.shape[0])
    m = 0
    for i in range(a, b):
        if flag[i] != 0:
            m += 1
    counts[c + 1] = m


@cuda.jit(**_ker_opts)
def serial_scan_k(counts):
    """counts[0] = 0, counts[c + 1] = rows before chunk c + 1 (in place, one thread)."""
    if cuda.grid(1) == 0:
        counts[0] = 0
        for c in range(1, counts.shape[0]):
            counts[c] += counts[c - 1]


@cuda.jit(**_ker_opts)
def chunk_write_k(flag, chunk, counts, idx):
    c = cuda.grid(1)
    if c >= counts.shape[0] - 1:
        return
    a = c * chunk
    b = min(a + chunk, flag.shape[0])
    k = counts[c]
    for i in range(a, b):
        if flag[i] != 0:
            idx[k] = i
            k += 1


def compact(flag, xfer, cat):
    """Ascending indices i with flag[i] != 0 (np.flatnonzero on the device); one int comes back."""
    n = flag.shape[0]
    if n == 0:
        return cuda.device_array(0, np.int64), 0
    nch = (n + CHUNK - 1) // CHUNK
    counts = cuda.device_array(nch + 1, np.int64)
    chunk_count_k[_blocks(nch), TPB](flag, CHUNK, counts)
    serial_scan_k[1, 1](counts)
    count = int(xfer.down(counts[nch:nch + 1], cat)[0])
    idx = cuda.device_array(count, np.int64)
    if count:
        chunk_write_k[_blocks(nch), TPB](flag, CHUNK, counts, idx)
    return idx, count


# -- reductions ------------------------------------------------------------------------------
@cuda.jit(**_ker_opts)
def bbox_init_k(out):
    out[0] = math.inf
    out[1] = -math.inf
    out[2] = math.inf
    out[3] = -math.inf
    out[4] = 0.0


@cuda.jit(**_ker_opts)
def bbox_k(x, y, kind, out):
    """out = (min x, max x, min y, max y, solid count) by atomics: min/max are order-free and
    a float count of ones is exact."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        cuda.atomic.min(out, 0, x[i])
        cuda.atomic.max(out, 1, x[i])
        cuda.atomic.min(out, 2, y[i])
        cuda.atomic.max(out, 3, y[i])
        if kind[i] != FLUID:
            cuda.atomic.add(out, 4, 1.0)


@cuda.jit(**_ker_opts)
def kind_flag_k(kind, want, flag):
    i = cuda.grid(1)
    if i < kind.shape[0]:
        flag[i] = 1 if kind[i] == want else 0


@cuda.jit(**_ker_opts)
def segment_key_k(body, idx, key, zero):
    """Sort key of row idx[k] for per-body sums: its body id (cell_sort with unit cells)."""
    k = cuda.grid(1)
    if k < idx.shape[0]:
        key[k] = body[idx[k]] + 0.5
        zero[k] = 0.0


@cuda.jit(**_ker_opts)
def wall_backstop_k(kind, own, x, y, mass, planes, dp, c0sq, ax, ay, reaction):
    """kernels/host.py: wall_backstop, one thread a row; the reaction by atomic adds (it is
    non-zero only on the few rows the backstop pushes)."""
    s = cuda.grid(1)
    if s >= kind.shape[0] or kind[s] != FLUID or own[s] == 0:
        return
    for w in range(planes.shape[0]):
        nx = planes[w, 2]
        ny = planes[w, 3]
        acc = _wall_backstop((x[s] - planes[w, 0]) * nx + (y[s] - planes[w, 1]) * ny, dp, c0sq)
        if acc > 0.0:
            ax[s] += acc * nx
            ay[s] += acc * ny
            cuda.atomic.add(reaction, (w, 0), -mass[s] * acc * nx)
            cuda.atomic.add(reaction, (w, 1), -mass[s] * acc * ny)


@cuda.jit(**_ker_opts)
def grain_backstop_k(kind, own, x, y, mass, gpos, gangle, gcentre, bound_r, outline_r, period_x,
                     dp, c0sq, ax, ay, sums):
    """kernels/host.py: grain_backstop, one thread a row; the reaction by atomic adds."""
    s = cuda.grid(1)
    if s >= kind.shape[0] or kind[s] != FLUID or own[s] == 0:
        return
    for b in range(gpos.shape[0]):
        acc, ex, ey, rx, ry = _grain_backstop_row(x[s], y[s], b, gpos, gangle, gcentre, bound_r,
                                                  outline_r, period_x, dp, c0sq)
        if acc > 0.0:
            ax[s] += acc * ex
            ay[s] += acc * ey
            fx = -mass[s] * acc * ex
            fy = -mass[s] * acc * ey
            cuda.atomic.add(sums, (b, 0), fx)
            cuda.atomic.add(sums, (b, 1), fy)
            cuda.atomic.add(sums, (b, 2), rx * fy - ry * fx)
            cuda.atomic.add(sums, (b, 3), rx * fx)
            cuda.atomic.add(sums, (b, 4), rx * fy)
            cuda.atomic.add(sums, (b, 5), ry * fx)
            cuda.atomic.add(sums, (b, 6), ry * fy)


@cuda.jit(**_ker_opts)
def wall_sums_k(fx, fy, perm, start, out):
    """out[w] += the sum of the wall's rows in ascending index (np.add.at's order)."""
    w = cuda.grid(1)
    if w < out.shape[0]:
        sx = 0.0
        sy = 0.0
        for k in range(start[w], start[w + 1]):
            i = perm[k]
            sx += fx[i]
            sy += fy[i]
        out[w, 0] += sx
        out[w, 1] += sy


@cuda.jit(**_ker_opts)
def grain_sums_k(fx, fy, x, y, perm, start, gpos, period, out):
    """GrainSet.absorb's partial sums per grain: force, torque, the four stresslet moments."""
    b = cuda.grid(1)
    if b >= out.shape[0]:
        return
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    s4 = 0.0
    s5 = 0.0
    s6 = 0.0
    for k in range(start[b], start[b + 1]):
        i = perm[k]
        rx, ry = _branch(x[i], y[i], gpos, b, period)
        a = fx[i]
        c = fy[i]
        s0 += a
        s1 += c
        s2 += rx * c - ry * a
        s3 += rx * a
        s4 += rx * c
        s5 += ry * a
        s6 += ry * c
    out[b, 0] = s0
    out[b, 1] = s1
    out[b, 2] = s2
    out[b, 3] = s3
    out[b, 4] = s4
    out[b, 5] = s5
    out[b, 6] = s6


@cuda.jit(**_ker_opts)
def grain_moment_sums_k(mxx, mxy, myx, myy, perm, start, out):
    """Adds each grain's midpoint moments (kernels.cuda.pair_moments, owned order) to the
    stresslet columns of grain_sums_k's out, as GrainSet.partial_sums does on the host."""
    b = cuda.grid(1)
    if b >= out.shape[0]:
        return
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for k in range(start[b], start[b + 1]):
        i = perm[k]
        s0 += mxx[i]
        s1 += mxy[i]
        s2 += myx[i]
        s3 += myy[i]
    out[b, 3] += s0
    out[b, 4] += s1
    out[b, 5] += s2
    out[b, 6] += s3


@cuda.jit(**_ker_opts)
def strided_sums_k(a0, a1, a2, a3, rows, part):
    """part[b] = the sums of a0..a3 over rows[b], rows[b + nb], ... (nb = part's rows): the first
    stage of a four-column sum over the listed rows, in a fixed order."""
    b = cuda.grid(1)
    nb = part.shape[0]
    if b >= nb:
        return
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for k in range(b, rows.shape[0], nb):
        i = rows[k]
        s0 += a0[i]
        s1 += a1[i]
        s2 += a2[i]
        s3 += a3[i]
    part[b, 0] = s0
    part[b, 1] = s1
    part[b, 2] = s2
    part[b, 3] = s3


@cuda.jit(**_ker_opts)
def column_sums_k(part, out):
    """out[c] = sum_b part[b, c], one thread: the second stage of strided_sums_k."""
    if cuda.grid(1) != 0:
        return
    for c in range(out.shape[0]):
        s = 0.0
        for b in range(part.shape[0]):
            s += part[b, c]
        out[c] = s


# -- grains ----------------------------------------------------------------------------------
@cuda.jit(**_ker_opts)
def solid_acc_k(kind, body, x, y, gpos, gacc, galpha, gomega, period, ax, ay, om):
    """Acceleration (and spin) of each solid row for the Adami extrapolation; walls: 0."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    if kind[i] != GRAIN:
        ax[i] = 0.0
        ay[i] = 0.0
        om[i] = 0.0
        return
    b = body[i]
    rx, ry = _branch(x[i], y[i], gpos, b, period)
    w = gomega[b]
    al = galpha[b]
    ax[i] = gacc[b, 0] - al * ry - w * w * rx
    ay[i] = gacc[b, 1] + al * rx - w * w * ry
    om[i] = w


@cuda.jit(**_ker_opts)
def place_grains_k(kind, body, bx, by, gpos, gangle, gvel, gomega, period, x, y, vx, vy):
    """GrainSet.place_particles: member rows from the rigid-body state (nearest periodic image
    of the row's current place, not wrapped: see there)."""
    i = cuda.grid(1)
    if i >= x.shape[0] or kind[i] != GRAIN:
        return
    b = body[i]
    c = math.cos(gangle[b])
    s = math.sin(gangle[b])
    rx = c * bx[i] - s * by[i]
    ry = s * bx[i] + c * by[i]
    xg = gpos[b, 0] + rx
    if period > 0.0:
        xg -= period * math.floor((xg - x[i]) / period + 0.5)
    x[i] = xg
    y[i] = gpos[b, 1] + ry
    vx[i] = gvel[b, 0] - gomega[b] * ry
    vy[i] = gvel[b, 1] + gomega[b] * rx


# -- the symplectic step (Solver.advance) ----------------------------------------------------
@cuda.jit(**_ker_opts)
def half_step_k(kind, hd, gx, gy, ax, ay, drho, x, y, vx, vy, rho, x_n, y_n, vx_n, vy_n, rho_n):
    """The first half of Solver.advance (kernels.host.half_step's row)."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        _half_step_row(i, kind, hd, gx, gy, ax, ay, drho, x, y, vx, vy, rho, x_n, y_n, vx_n, vy_n,
                       rho_n)


@cuda.jit(**_ker_opts)
def full_step_k(kind, dt, gx, gy, shift_coef, ax, ay, drho, gcx, gcy, x, y, vx, vy, rho, x_n, y_n,
                vx_n, vy_n, rho_n):
    """The second half of Solver.advance; shift_coef = shifting_A h (0: shifting off)."""
    i = cuda.grid(1)
    if i < x.shape[0]:
        _full_step_row(i, kind, dt, gx, gy, shift_coef, ax, ay, drho, gcx, gcy, x, y, vx, vy, rho,
                       x_n, y_n, vx_n, vy_n, rho_n)


# -- fused passes of one evaluation (one launch instead of one per field: the GPU saves launch
#    latency, the simulator, which runs every thread as a Python thread, saves most of its time)
@cuda.jit(**_ker_opts)
def combine_k(n, local, ia, sa, ib, sb, x, y, vx, vy, rho, kind, mass, vol, body,
              cx, cy, cvx, cvy, crho, ckind, cmass, cvol, cbody):
    """Combined [owned, ghosts from left, ghosts from right] rows (Halo.combine). With
    ``local`` (one rank, periodic) the ghosts are this rank's own strips: from the left come the
    rows sent to the right (ia, shifted by sa), from the right those sent to the left (ib, sb)."""
    i = cuda.grid(1)
    if i >= cx.shape[0]:
        return
    j = i
    sh = 0.0
    if i >= n:
        if not local:
            return
        k = i - n
        if k < ia.shape[0]:
            j = ia[k]
            sh = sa
        else:
            j = ib[k - ia.shape[0]]
            sh = sb
    cx[i] = x[j] + sh
    cy[i] = y[j]
    cvx[i] = vx[j]
    cvy[i] = vy[j]
    crho[i] = rho[j]
    ckind[i] = kind[j]
    cmass[i] = mass[j]
    cvol[i] = vol[j]
    cbody[i] = body[j]


@cuda.jit(**_ker_opts)
def gather_sorted_k(perm, n, cell, x, y, vx, vy, rho, kind, mass, vol, body,
                    scell, sx, sy, svx, svy, srho, skind, smass, svol, sbody, sown, inv):
    """All fields into cell order (the solver's arr[perm]), the owned flag and the inverse
    permutation, in one pass."""
    s = cuda.grid(1)
    if s < perm.shape[0]:
        r = _sorted_row(s, perm, n, cell, x, y, vx, vy, rho, kind, mass, vol, scell, sx, sy, svx,
                        svy, srho, skind, smass, svol, sown)
        inv[r] = s
        sbody[s] = body[r]


@cuda.jit(**_ker_opts)
def refresh_local_k(inv, n, ia, ib, a1, a2, a3):
    """Halo.refresh of three sorted-order fields when the ghosts are this rank's own strips."""
    k = cuda.grid(1)
    na = ia.shape[0]
    if k >= na + ib.shape[0]:
        return
    src = ia[k] if k < na else ib[k - na]
    d = inv[n + k]
    s = inv[src]
    a1[d] = a1[s]
    a2[d] = a2[s]
    a3[d] = a3[s]


@cuda.jit(**_ker_opts)
def to_owned_k(perm, n, kind, mass, ax, ay, drho, gcx, gcy, vsig, pe, gx, gy,
               oax, oay, odrho, ogcx, ogcy, ovsig, op, ofx, ofy, mx):
    """Sorted rows back to owned order, with the solids' force m a (fluid on solid) and p, and
    the dt maxima over owned rows: mx[0] = max over fluid of |a + g|, mx[1] = max vsig (float
    atomics, order-free)."""
    s = cuda.grid(1)
    if s >= perm.shape[0]:
        return
    r = perm[s]
    if r >= n:
        return
    if kind[s] == FLUID:
        axg = ax[s] + gx
        ayg = ay[s] + gy
        cuda.atomic.max(mx, 0, math.sqrt(axg * axg + ayg * ayg))
    cuda.atomic.max(mx, 1, vsig[s])
    oax[r] = ax[s]
    oay[r] = ay[s]
    odrho[r] = drho[s]
    ogcx[r] = gcx[s]
    ogcy[r] = gcy[s]
    ovsig[r] = vsig[s]
    op[r] = pe[s]
    sm = mass[s] if kind[s] != FLUID else 0.0
    ofx[r] = sm * ax[s]
    ofy[r] = sm * ay[s]


@cuda.jit(**_ker_opts)
def zero2_k(out):
    out[0] = 0.0
    out[1] = 0.0


@cuda.jit(**_ker_opts)
def pack_k(idx, shift, x, y, vx, vy, rho, kind, mass, vol, body,
           bx, by, bvx, bvy, brho, bkind, bmass, bvol, bbody):
    """A halo strip of the nine fields the rates read (x with the periodic shift), for MPI."""
    k = cuda.grid(1)
    if k >= idx.shape[0]:
        return
    j = idx[k]
    bx[k] = x[j] + shift
    by[k] = y[j]
    bvx[k] = vx[j]
    bvy[k] = vy[j]
    brho[k] = rho[j]
    bkind[k] = kind[j]
    bmass[k] = mass[j]
    bvol[k] = vol[j]
    bbody[k] = body[j]


@cuda.jit(**_ker_opts)
def pack3_sorted_k(inv, idx, a1, a2, a3, b1, b2, b3):
    """The strip rows of three sorted-order fields (Halo.refresh's send buffers)."""
    k = cuda.grid(1)
    if k < idx.shape[0]:
        s = inv[idx[k]]
        b1[k] = a1[s]
        b2[k] = a2[s]
        b3[k] = a3[s]


@cuda.jit(**_ker_opts)
def put3_sorted_k(inv, row0, b1, b2, b3, a1, a2, a3):
    k = cuda.grid(1)
    if k < b1.shape[0]:
        d = inv[row0 + k]
        a1[d] = b1[k]
        a2[d] = b2[k]
        a3[d] = b3[k]


@cuda.jit(**_ker_opts)
def visc_factors_k(m4, s0, n_params, params, ext):
    """ext = [params, c_0 .. c_nt-1], c = clip(S0 / M, 0.8, 1.25) where M > 0, else 1
    (Solver.local_viscosity_factors, per sorted row)."""
    i = cuda.grid(1)
    if i < n_params:
        ext[i] = params[i]
    if i < m4.shape[0]:
        c = 1.0
        m = m4[i]
        if m > 0.0:
            c = min(max(s0 / m, 0.8), 1.25)
        ext[n_params + i] = c


@cuda.jit(**_ker_opts)
def surface_rows_k(gid, kind, body, depth, nbx, nby, curv, angle, n_params, params, ext):
    """ext = [params, depth, nx, ny, curvature (nt each)] of the sorted rows for the pairwise
    continuation (Solver.surface_rows): the tables by global id, a grain row's normal turned
    from its body frame by the grain's angle."""
    i = cuda.grid(1)
    nt = gid.shape[0]
    if i < n_params:
        ext[i] = params[i]
    if i < nt:
        g = gid[i]
        nx = nbx[g]
        ny = nby[g]
        if kind[i] == GRAIN:
            a = angle[body[i]]
            c = math.cos(a)
            s = math.sin(a)
            nx, ny = c * nx - s * ny, s * nx + c * ny
        ext[n_params + i] = depth[g]
        ext[n_params + nt + i] = nx
        ext[n_params + 2 * nt + i] = ny
        ext[n_params + 3 * nt + i] = curv[g]


# -- the spin form's particle spins -------------------------------------------------------------
@cuda.jit(**_ker_opts)
def combine1_k(n, local, ia, ib, a, ca):
    """combine_k for one unshifted field (the spins)."""
    i = cuda.grid(1)
    if i >= ca.shape[0]:
        return
    j = i
    if i >= n:
        if not local:
            return
        k = i - n
        j = ia[k] if k < ia.shape[0] else ib[k - ia.shape[0]]
    ca[i] = a[j]


@cuda.jit(**_ker_opts)
def spin_torque_k(kind, mass, dspin, out):
    """A solid row's spin torque (its SPH mass x spin rate), 0 on fluid rows (sorted order)."""
    s = cuda.grid(1)
    if s >= out.shape[0]:
        return
    out[s] = mass[s] * dspin[s] if kind[s] != FLUID else 0.0


@cuda.jit(**_ker_opts)
def grain_torque_sums_k(tq, perm, start, out):
    """Adds each grain's rows' spin torques to its torque column (GrainSet.partial_sums)."""
    b = cuda.grid(1)
    if b >= out.shape[0]:
        return
    s = 0.0
    for k in range(start[b], start[b + 1]):
        s += tq[perm[k]]
    out[b, 2] += s


@cuda.jit(**_ker_opts)
def spin_step_k(kind, coef, rate, base, spin):
    """Fluid spins: spin = base + coef rate (the symplectic stages; solids' spins are derived)."""
    i = cuda.grid(1)
    if i >= spin.shape[0]:
        return
    if kind[i] == FLUID:
        spin[i] = base[i] + coef * rate[i]
