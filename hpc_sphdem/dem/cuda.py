"""DEM contacts on the device: the contact pass of :mod:`.contacts` as CUDA kernels.

The contact law of :mod:`.law` and the one-contact force of :mod:`.contact_force` are compiled
here with ``cuda.jit(device=True)`` as :mod:`.cpu` / :mod:`.contacts` compile them with ``njit``:
one text for both backends.

One thread a grain (gather, no float atomics): thread I finds every contact of grain I and sums
their force, torque and stresslet into row I only. A pair (I, J) is always evaluated in its
canonical orientation (lower id first, as :func:`.contacts.dem_forces_nb` does), so the two
threads of a pair compute the same force vector bit for bit and apply it with opposite signs:
Newton's third law holds to the last bit, as on the CPU. Each thread adds, in this order, its
plane contacts (ascending plane), then its grain contacts in ascending partner id; the CPU adds
the partners above I in the order of its cell traversal instead, so the two backends can differ
by round-off when a grain has several higher-id partners (a contact's own numbers are identical).

Candidates: all grains for few grains (``ALL_PAIRS_MAX``), else a cell grid on the centroids built
on the device (cell >= the largest bounding diameter, x wrapped when periodic; grid size computed
by one thread so that nothing crosses to the host), visited in ascending id.

Tangential history: a fixed-capacity per-grain table, row I holding the contacts that grain I owns
(planes, and partners J > I: the keys of the CPU's history, ``J = -1 - p`` for plane p), each with
its world-frame spring vector. A pass reads one table and writes another (the caller decides
which one is kept: the CPU's commit). A grain with more than ``CAPACITY`` owned contacts sets an
overflow flag that :class:`hpc_sphdem.device_grains.DeviceGrainSet` checks every step.
"""
from __future__ import annotations

import math

import numpy as np
from numba import cuda

from hpc_sphdem.dem import contact_force as _cf
from hpc_sphdem.dem import contact_geometry as _cg
from hpc_sphdem.dem import cpu as _cpu
from hpc_sphdem.dem import law
from hpc_sphdem.kernels.cuda import SIMULATOR, TPB, _device, _fill_k, _ker_opts, chunk_scan

#: owned contacts per grain (planes + higher-id partners); 2-D packings of similar grains give <= 6
CAPACITY = 24
#: up to this many grains every pair is a candidate (no grid to build)
ALL_PAIRS_MAX = 256

def dims(n):
    """(blocks, threads) for n threads; on the simulator no padding threads (each one is a
    Python thread, and a grain kernel often has a handful of rows)."""
    t = min(TPB, max(int(n), 1)) if SIMULATOR else TPB
    return (int(n) + t - 1) // t, t


# the law and the one-contact force of the CPU path, compiled for the device
contact_force = _device(_cf.rebind(_cf.contact_force,
                                   **{k: _device(getattr(law, k)) for k in _cf.LAW}))
plane_height = _device(_cf.plane_height)
pair_geometry, wall_geometry, needs_discs, seed_reach, wall_needs_discs = _cg.loop_calls(_device)


class History:
    """One device table: keys (n, CAPACITY) int64, fs (n, CAPACITY, 2), count (n,) int64."""

    def __init__(self, n):
        self.keys = cuda.device_array((max(n, 1), CAPACITY), np.int64)
        self.fs = cuda.device_array((max(n, 1), CAPACITY, 2), np.float64)
        self.count = cuda.to_device(np.zeros(max(n, 1), np.int64))

    @classmethod
    def from_host(cls, n, keys, fs):
        """The CPU's sorted (K, 2) keys and (K, 2) spring vectors, by owner row."""
        h = cls(n)
        k = np.full((max(n, 1), CAPACITY), -(1 << 62), np.int64)
        f = np.zeros((max(n, 1), CAPACITY, 2))
        c = np.zeros(max(n, 1), np.int64)
        for (i, j), v in zip(np.asarray(keys, np.int64).reshape(-1, 2),
                             np.asarray(fs, float).reshape(-1, 2)):
            if c[i] == CAPACITY:
                raise ValueError(f"grain {i} has more than {CAPACITY} stored contacts")
            k[i, c[i]] = j
            f[i, c[i]] = v
            c[i] += 1
        h.keys.copy_to_device(k)
        h.fs.copy_to_device(f)
        h.count.copy_to_device(c)
        return h

    def to_host(self):
        """(keys (K, 2), fs (K, 2)) sorted by (I, J), the layout of dem_forces' history."""
        c = self.count.copy_to_host()
        k = self.keys.copy_to_host()
        f = self.fs.copy_to_host()
        rows = np.repeat(np.arange(len(c)), c)
        cols = np.concatenate([np.arange(m) for m in c]) if len(c) else np.zeros(0, np.int64)
        keys = np.stack([rows, k[rows, cols]], 1).astype(np.int64).reshape(-1, 2)
        fs = f[rows, cols].reshape(-1, 2)
        order = np.lexsort((keys[:, 1], keys[:, 0]))
        return np.ascontiguousarray(keys[order]), np.ascontiguousarray(fs[order])


# -- one contact -----------------------------------------------------------------------------
@cuda.jit(device=True)
def _lookup(keys, count, I, key):
    for s in range(count[I]):
        if keys[I, s] == key:
            return s
    return -1


@cuda.jit(device=True)
def _contact(I, J, p_idx, delta, nx, ny, cx, cy, sx, pos, vel, omega, mass, radius_eq, mobile,
             planes, E_star, mu, v_f, alpha, dt, hk, hf, hn):
    """contacts._apply_contact's force for I (the pair's lower id, or a grain at plane p_idx),
    its history from I's row of the table: (fx, fy, rIx, rIy, rJx, rJy, fs_x, fs_y)."""
    row = _lookup(hk, hn, I, J if J >= 0 else -1 - p_idx)
    hsx = hf[I, row, 0] if row >= 0 else 0.0
    hsy = hf[I, row, 1] if row >= 0 else 0.0
    return contact_force(I, J, p_idx, delta, nx, ny, cx, cy, sx, pos, vel, omega, mass,
                         radius_eq, mobile, planes, E_star, mu, v_f, alpha, dt, row >= 0, hsx,
                         hsy)


@cuda.jit(device=True)
def _disc(pos, I, c, s, sph_off, k):
    """World position of disc k of grain I (contacts._place_discs, c, s = cos, sin of its angle)."""
    ox = sph_off[k, 0]
    oy = sph_off[k, 1]
    return pos[I, 0] + c * ox - s * oy, pos[I, 1] + s * ox + c * oy


@cuda.jit(device=True)
def _pair(I, J, pos, angle, sph_off, sph_start, r_s, bound_radius, period_x, kind, par):
    """Narrow phase of the pair I < J (the CPU's loop body): (found, delta, nx, ny, cx, cy, sx)."""
    ddx = pos[I, 0] - pos[J, 0]
    sx = 0.0
    if period_x > 0.0:
        sx = period_x * math.floor(ddx / period_x + 0.5)
        ddx -= sx
    ddy = pos[I, 1] - pos[J, 1]
    reach = bound_radius[I] + bound_radius[J]
    if ddx * ddx + ddy * ddy >= reach * reach:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    xJ = pos[J, 0] + sx
    yJ = pos[J, 1]
    reach = seed_reach(kind[I], kind[J], r_s)
    d2min = reach * reach
    ax_ = 0.0
    ay_ = 0.0
    bx_ = 0.0
    by_ = 0.0
    seed = False
    if needs_discs(kind[I], kind[J]):
        cI = math.cos(angle[I])
        sI = math.sin(angle[I])
        cJ = math.cos(angle[J])
        sJ = math.sin(angle[J])
        rA = bound_radius[J] + reach - r_s
        rB = bound_radius[I] + reach - r_s
        for ka in range(sph_start[I], sph_start[I + 1]):
            xa, ya = _disc(pos, I, cI, sI, sph_off, ka)
            ex = xa - xJ
            ey = ya - yJ
            if not ex * ex + ey * ey < rA * rA:
                continue
            for kb in range(sph_start[J], sph_start[J + 1]):
                xb, yb = _disc(pos, J, cJ, sJ, sph_off, kb)
                ex = xb + sx - pos[I, 0]
                ey = yb - pos[I, 1]
                if not ex * ex + ey * ey < rB * rB:
                    continue
                ex = xa - (xb + sx)
                ey = ya - yb
                d2 = ex * ex + ey * ey
                if d2 < d2min:
                    d2min = d2
                    ax_ = xa
                    ay_ = ya
                    bx_ = xb
                    by_ = yb
                    seed = True
    found, delta, nx, ny, cx, cy = pair_geometry(
        kind[I], par[I, 0], par[I, 1], par[I, 2], par[I, 3], par[I, 4], pos[I, 0], pos[I, 1],
        angle[I], kind[J], par[J, 0], par[J, 1], par[J, 2], par[J, 3], par[J, 4], xJ, yJ,
        angle[J], seed, ax_, ay_, bx_, by_, sx, d2min, r_s)
    return found, delta, nx, ny, cx, cy, sx


@cuda.jit(device=True)
def _with_partner(I, J, pos, angle, vel, omega, mass, radius_eq, bound_radius, mobile, sph_off,
                  sph_start, r_s, kind, par, planes, period_x, E_star, mu, v_f, alpha, dt,
                  hk, hf, hn, ok, ofs, on, acc, overflow):
    """Contact of grain I with grain J (either order), added to acc = [fx, fy, t, s0..s3]; the
    lower id of the pair also stores the new history in its row of the out table."""
    if mobile[I] == 0 and mobile[J] == 0:
        return
    lo = min(I, J)
    hi = max(I, J)
    found, delta, nx, ny, cx, cy, sx = _pair(lo, hi, pos, angle, sph_off, sph_start, r_s,
                                             bound_radius, period_x, kind, par)
    if not found:
        return
    fx, fy, rlx, rly, rhx, rhy, fsx, fsy = _contact(lo, hi, -1, delta, nx, ny, cx, cy, sx, pos,
                                                    vel, omega, mass, radius_eq, mobile, planes,
                                                    E_star, mu, v_f, alpha, dt, hk, hf, hn)
    if I == lo:
        _add(acc, rlx, rly, fx, fy, False)
        _store(I, hi, fsx, fsy, ok, ofs, on, overflow)
    else:
        _add(acc, rhx, rhy, fx, fy, True)


@cuda.jit(device=True)
def _add(acc, rx, ry, fx, fy, minus):
    """acc (force, torque, stresslet xx xy yx yy) += or -= the contact's (as the CPU's += / -=)."""
    t = rx * fy - ry * fx
    if minus:
        acc[0] -= fx
        acc[1] -= fy
        acc[2] -= t
        acc[3] -= rx * fx
        acc[4] -= rx * fy
        acc[5] -= ry * fx
        acc[6] -= ry * fy
    else:
        acc[0] += fx
        acc[1] += fy
        acc[2] += t
        acc[3] += rx * fx
        acc[4] += rx * fy
        acc[5] += ry * fx
        acc[6] += ry * fy


@cuda.jit(device=True)
def _store(I, key, fsx, fsy, ok, ofs, on, overflow):
    s = on[I]
    if s < ok.shape[1]:
        ok[I, s] = key
        ofs[I, s, 0] = fsx
        ofs[I, s, 1] = fsy
        on[I] = s + 1
    else:
        overflow[0] = 1


@cuda.jit(**_ker_opts)
def contacts_k(pos, angle, vel, omega, mass, radius_eq, bound_radius, mobile, sph_off, sph_start,
               r_s, kind, par, planes, period_x, E_star, mu, v_f, alpha, dt, use_grid, grid,
               counts, order,
               hk, hf, hn, ok, ofs, on, force, torque, stresslet, pf_grain, overflow):
    I = cuda.grid(1)
    n = pos.shape[0]
    if I >= n:
        return
    on[I] = 0
    acc = cuda.local.array(7, np.float64)
    for q in range(7):
        acc[q] = 0.0
    n_planes = planes.shape[0]
    for p in range(n_planes):
        pf_grain[I, p, 0] = 0.0
        pf_grain[I, p, 1] = 0.0
    # ---- planes (the CPU's first loop) ----
    if mobile[I] != 0:
        c = math.cos(angle[I])
        s = math.sin(angle[I])
        for p in range(n_planes):
            px, py, nx, ny, height = plane_height(planes, p, pos, I)
            if height >= bound_radius[I]:
                continue
            best = 0.0
            bx = 0.0
            by = 0.0
            hit = False
            if wall_needs_discs(kind[I]):
                for k in range(sph_start[I], sph_start[I + 1]):
                    xk, yk = _disc(pos, I, c, s, sph_off, k)
                    d = (xk - px) * nx + (yk - py) * ny
                    dl = r_s - d
                    if dl > best:
                        best = dl
                        bx = xk
                        by = yk
                        hit = True
            found, delta, cx, cy = wall_geometry(kind[I], par[I, 0], par[I, 1], par[I, 2],
                                                 par[I, 3], par[I, 4], pos[I, 0], pos[I, 1],
                                                 angle[I], px, py, nx, ny, hit, bx, by, best, r_s)
            if not found:
                continue
            fx, fy, rIx, rIy, rJx, rJy, fsx, fsy = _contact(
                I, -1, p, delta, nx, ny, cx, cy, 0.0, pos, vel, omega, mass, radius_eq, mobile,
                planes, E_star, mu, v_f, alpha, dt, hk, hf, hn)
            _add(acc, rIx, rIy, fx, fy, False)
            pf_grain[I, p, 0] = fx
            pf_grain[I, p, 1] = fy
            _store(I, -1 - p, fsx, fsy, ok, ofs, on, overflow)
    # ---- grains, ascending partner id ----
    if n > 1:
        if not use_grid:
            for J in range(n):
                if J != I:
                    _with_partner(I, J, pos, angle, vel, omega, mass, radius_eq, bound_radius,
                                  mobile, sph_off, sph_start, r_s, kind, par, planes, period_x,
                                  E_star, mu, v_f, alpha, dt, hk, hf, hn, ok, ofs, on, acc,
                                  overflow)
        else:
            ncx = int(grid[4])
            ncy = int(grid[5])
            ix, iy = _cell_xy(pos[I, 0], pos[I, 1], grid, period_x)
            last = -1
            while True:
                nxt = n
                for dy in range(-1, 2):
                    jy = iy + dy
                    if jy < 0 or jy >= ncy:
                        continue
                    for dx in range(-1, 2):
                        jx = ix + dx
                        if period_x > 0.0:
                            jx = jx % ncx
                            # a grid one or two columns wide visits a column once
                            if dx == 0 and jx == (ix - 1) % ncx:
                                continue
                            if dx == 1 and (jx == (ix - 1) % ncx or jx == ix):
                                continue
                        elif jx < 0 or jx >= ncx:
                            continue
                        cc = jy * ncx + jx
                        for slot in range(counts[cc], counts[cc + 1]):
                            J = order[slot]
                            if J > last and J < nxt and J != I:
                                nxt = J
                if nxt == n:
                    break
                last = nxt
                _with_partner(I, nxt, pos, angle, vel, omega, mass, radius_eq, bound_radius,
                              mobile, sph_off, sph_start, r_s, kind, par, planes, period_x,
                              E_star, mu, v_f, alpha, dt, hk, hf, hn, ok, ofs, on, acc,
                              overflow)
    force[I, 0] = acc[0]
    force[I, 1] = acc[1]
    torque[I] = acc[2]
    for q in range(4):
        stresslet[I, q] = acc[3 + q]


@cuda.jit(**_ker_opts)
def plane_sums_k(pf_grain, plane_force):
    """Force of the grains on each plane: minus their contact forces, in ascending grain id."""
    p = cuda.grid(1)
    if p >= plane_force.shape[0]:
        return
    sx = 0.0
    sy = 0.0
    for i in range(pf_grain.shape[0]):
        sx -= pf_grain[i, p, 0]
        sy -= pf_grain[i, p, 1]
    plane_force[p, 0] = sx
    plane_force[p, 1] = sy


# -- the centroid grid (dem_forces_nb's broad phase, sized on the device) --------------------
@cuda.jit(device=True)
def _cell_xy(x, y, grid, period_x):
    ncx = int(grid[4])
    ncy = int(grid[5])
    if period_x > 0.0:
        x = x - period_x * math.floor(x / period_x)
    ix = int((x - grid[0]) / grid[2])
    if ix >= ncx:
        ix = ncx - 1
    if ix < 0:
        ix = 0
    iy = int((y - grid[1]) / grid[3])
    if iy >= ncy:
        iy = ncy - 1
    if iy < 0:
        iy = 0
    return ix, iy


@cuda.jit(**_ker_opts)
def grid_k(pos, bound_radius, period_x, grid):
    """grid = [xmin, ymin, cell width x, cell, ncx, ncy] (the CPU's sizing rule, one thread)."""
    if cuda.grid(1) != 0:
        return
    n = pos.shape[0]
    bmax = 0.0
    xmin = pos[0, 0]
    xmax = pos[0, 0]
    ymin = pos[0, 1]
    ymax = pos[0, 1]
    for I in range(n):
        bmax = max(bmax, bound_radius[I])
        xmin = min(xmin, pos[I, 0])
        xmax = max(xmax, pos[I, 0])
        ymin = min(ymin, pos[I, 1])
        ymax = max(ymax, pos[I, 1])
    cell = 2.0 * bmax * (1.0 + 1e-12) + 1e-300
    if period_x > 0.0:
        xmin = 0.0
        xmax = period_x
    limit = 4.0 * n + 64.0
    while ((xmax - xmin) / cell + 1.0) * ((ymax - ymin) / cell + 1.0) > limit:
        cell *= 2.0
    if period_x > 0.0:
        ncx = max(1, int(period_x / cell))
        cwx = period_x / ncx
    else:
        ncx = int((xmax - xmin) / cell) + 1
        cwx = cell
    grid[0] = xmin
    grid[1] = ymin
    grid[2] = cwx
    grid[3] = cell
    grid[4] = ncx
    grid[5] = int((ymax - ymin) / cell) + 1


@cuda.jit(**_ker_opts)
def grid_count_k(pos, grid, period_x, cell_of, counts):
    I = cuda.grid(1)
    if I < pos.shape[0]:
        ix, iy = _cell_xy(pos[I, 0], pos[I, 1], grid, period_x)
        c = iy * int(grid[4]) + ix
        cell_of[I] = c
        cuda.atomic.add(counts, c + 1, 1)


@cuda.jit(**_ker_opts)
def grid_fill_k(cell_of, counts, fill, order):
    """Slots in any order: the contact pass visits a cell's grains by ascending id anyway."""
    I = cuda.grid(1)
    if I < cell_of.shape[0]:
        c = cell_of[I]
        order[counts[c] + cuda.atomic.add(fill, c, 1)] = I


class ContactPass:
    """Device buffers and launches of one grain set's contact pass."""

    def __init__(self, g, dev):
        """g: the GrainSet (constants); dev: dict of its device arrays (pos, angle, ...)."""
        n = g.n
        self.n = n
        self.dev = dev
        self.r_s = float(g.r_s)
        self.period_x = float(g.period_x)
        d = g.dem
        self.E_star = float(_cpu.effective_modulus(d["E"], d["poisson"], d["E"], d["poisson"]))
        self.mu = float(d["mu"])
        self.v_f = float(d.get("friction_speed", law.DEFAULT_FRICTION_SPEED))
        self.alpha = float(d["alpha"])
        P = len(g.planes)
        self.pf_grain = cuda.device_array((max(n, 1), max(P, 1), 2), np.float64)
        self.overflow = cuda.to_device(np.zeros(1, np.int64))
        self.use_grid = n > ALL_PAIRS_MAX
        self.max_cells = 4 * n + 64
        self.grid = cuda.device_array(6, np.float64)
        self.counts = cuda.device_array(self.max_cells + 1, np.int64)
        self.fill = cuda.device_array(self.max_cells, np.int64)
        self.cell_of = cuda.device_array(max(n, 1), np.int64)
        self.order = cuda.device_array(max(n, 1), np.int64)

    def run(self, dt, h_in, h_out, force, torque, stresslet, plane_force):
        n = self.n
        d = self.dev
        if self.use_grid:
            grid_k[1, 1](d["pos"], d["bound_radius"], self.period_x, self.grid)
            _fill_k[dims(self.max_cells + 1)](self.counts, 0)
            _fill_k[dims(self.max_cells)](self.fill, 0)
            grid_count_k[dims(n)](d["pos"], self.grid, self.period_x, self.cell_of, self.counts)
            chunk_scan(self.counts, 1, self.max_cells)
            grid_fill_k[dims(n)](self.cell_of, self.counts, self.fill, self.order)
        contacts_k[dims(n)](
            d["pos"], d["angle"], d["vel"], d["omega"], d["mass"], d["radius_eq"],
            d["bound_radius"], d["mobile"], d["sphere_offsets"], d["sphere_start"], self.r_s,
            d["shape_kind"], d["shape_par"], d["planes"], self.period_x, self.E_star, self.mu,
            self.v_f, self.alpha, float(dt),
            self.use_grid, self.grid, self.counts, self.order, h_in.keys, h_in.fs, h_in.count,
            h_out.keys, h_out.fs, h_out.count, force, torque, stresslet, self.pf_grain,
            self.overflow)
        if plane_force.shape[0]:
            plane_sums_k[dims(plane_force.shape[0])](self.pf_grain, plane_force)

    def overflowed(self):
        return bool(self.overflow.copy_to_host()[0])
