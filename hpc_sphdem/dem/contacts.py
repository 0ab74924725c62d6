"""Contact detection and DEM contact forces for rigid clump-of-spheres grains (2-D, Numba).

One call, :func:`dem_forces`, gives the contact force, torque and stresslet of every grain, the
force on every wall plane, and the tangential history to pass to the next call.

Geometry
--------
Grain I (centroid ``pos[I]``, angle ``angle[I]``) is a clump of discs of radius ``r_s`` whose centres
are ``sphere_offsets[sphere_start[I]:sphere_start[I+1]]`` in the body frame (rotated by the angle,
counter-clockwise). ``bound_radius[I]`` must enclose the whole clump: ``max |offset| + r_s``.
A plane p is ``planes[p] = [px, py, nx, ny, vx, vy]``: a point on the wall, the unit normal pointing
INTO the domain, the wall velocity; a disc of the clump overlaps it by ``r_s - (x_s - p) . n``.
With ``period_x > 0`` the domain is periodic in x (grain pairs use the nearest image; positions need
not be wrapped); it must exceed twice the largest bounding diameter.

One contact per (grain pair) and per (grain, plane)
---------------------------------------------------
The discs of a clump only describe its outline; they are not separate bodies. A pair of grains
(or a grain and a plane) in contact gets ONE contact: its overlap delta, its unit normal n from J
to I (plane: the wall normal) and its contact point midway through the overlap. Where a grain has
an analytic outline (``shape_kind``, ``shape_par``: disk, ellipse, sunflower) they come from the
outlines, not from the clump (:mod:`.contact_geometry`): disk-disk takes the centre line and
delta = R_I + R_J - d, disk / ellipse pairs the exact common normal and penetration depth of the
two outlines, a disk or ellipse on a wall the outline's deepest point; a sunflower contact is
located by the closest clump disc pair and refined onto the outlines. A grain with no analytic
outline (``CLUMP``: polygons, or no ``shape_kind`` given) uses its deepest overlapping disc pair:
delta = 2 r_s - |x_a - x_b| (plane: r_s - distance), n = (x_a - x_b)/|x_a - x_b| from J's disc to
I's, the contact point ``x_b + (r_s - delta/2) n``. The Hertz constants use the GRAINS'
equivalent radii (Eq. 12: R* = R_I R_J/(R_I + R_J), the wall: R* = R_I) and whole-grain masses
(M* = M_I M_J/(M_I + M_J); a wall or a fixed grain, ``mobile = 0``, has infinite mass: M* = M_I),
so a clump behaves like the grain it represents. Summing every overlapping disc pair instead would multiply the stiffness by
the (varying) number of overlapping pairs, make the contact stiffer the finer the clump, and
destroy the speed-independent restitution of the calibrated Hertz law (:mod:`.damping`).

Limitation (concave grains, e.g. sunflowers): two grains that touch at two separate places (a
petal in a notch) get only the deepest of them (the one the clump locates); the other is resisted only once it becomes the
deepest. A per-patch rule (one contact per connected set of overlapping disc pairs) would fix it at
the price of a patch index in the history key; it is not needed for the convex grains and for the
moderate concavity of the paper, and is left as a documented refinement.

Forces (law in :mod:`.law`, compiled by :mod:`.cpu`; one contact: :mod:`.contact_force`)
---------------------------------------------------------------------------------------
Relative velocity at the contact point ``v = v_I + w_I x r_I - v_J - w_J x r_J`` (r = branch vector
from a centroid to the contact point), ``v_n = v . n`` (< 0 approaching), ``t = (-n_y, n_x)``,
``v_t = v . t``. Normal force on I: F_n n, ``F_n = max(0, k_n delta^1.5 - c_n delta^0.25 v_n)``,
tangential force on I: f_t t with the history law of :func:`law.tangential_force`. J receives
exactly minus the same force vector (Newton's third law to the last bit); torques ``r x f``.
The stresslet of a grain is ``sum r (x) f`` over its contacts, stored ``[xx, xy, yx, yy]`` with
``(r (x) f)_ab = r_a f_b``.

Tangential history
------------------
``hist_keys`` (K, 2) int64 rows ``[I, J]`` with I < J for a grain pair and ``J = -1 - p`` for plane
p, sorted lexicographically (the output always is), and ``hist_fs`` (K, 2) float64: the stored spring
force on I as a world-frame vector (along the tangent of the step that stored it). Each call
projects it onto the current tangent (2-D rotation into the new tangent plane), advances it by
``-k_t v_t dt`` and returns the history of the contacts open NOW: a contact that opened is dropped,
a new one starts from zero. ``dt`` is only the spring increment: with the symplectic scheme call
the predictor with dt/2 and discard its history, and the corrector (mid-step state) with dt.

Broad phase: a cell grid on grain centroids with cell >= the largest bounding diameter, counting
sort by cell, 3 x 3 neighbour cells (x wrapped when periodic): O(N). Narrow phase per candidate
pair: only the discs of I inside J's bounding circle (grown by r_s) are tested against the discs of
J inside I's, so a pair costs O(m_I + m_J + overlapping discs^2), not O(m_I m_J).
"""

import math

import numba
import numpy as np

from . import contact_geometry as cg
from . import cpu
from .contact_force import contact_force, plane_height
from .law import DEFAULT_FRICTION_SPEED

_jit = numba.njit(cache=True)
_contact_force = _jit(contact_force)
_plane_height = _jit(plane_height)
_pair_geometry, _wall_geometry, _needs_discs, _seed_reach, _wall_needs_discs = cg.loop_calls(_jit)


@_jit
def _hist_lookup(keys, I, J):
    """Row of (I, J) in the lexicographically sorted (K, 2) keys, or -1."""
    lo = 0
    hi = keys.shape[0] - 1
    while lo <= hi:
        mid = (lo + hi) // 2
        a = keys[mid, 0]
        b = keys[mid, 1]
        if a == I and b == J:
            return mid
        if a < I or (a == I and b < J):
            lo = mid + 1
        else:
            hi = mid - 1
    return -1


@_jit
def _grow(keys, fs):
    k2 = np.empty((2 * keys.shape[0] + 16, 2), dtype=np.int64)
    f2 = np.empty((2 * keys.shape[0] + 16, 2), dtype=np.float64)
    k2[: keys.shape[0]] = keys
    f2[: keys.shape[0]] = fs
    return k2, f2


@_jit
def _record(keys, fs, n, I, J, fsx, fsy):
    """The new history with contact (I, J)'s spring appended as row n (grown when full)."""
    if n == keys.shape[0]:
        keys, fs = _grow(keys, fs)
    keys[n, 0] = I
    keys[n, 1] = J
    fs[n, 0] = fsx
    fs[n, 1] = fsy
    return keys, fs, n + 1


@_jit
def _place_discs(I, pos, angle, sphere_offsets, sphere_start, sp):
    c = math.cos(angle[I])
    s = math.sin(angle[I])
    for k in range(sphere_start[I], sphere_start[I + 1]):
        ox = sphere_offsets[k, 0]
        oy = sphere_offsets[k, 1]
        sp[k, 0] = pos[I, 0] + c * ox - s * oy
        sp[k, 1] = pos[I, 1] + s * ox + c * oy


@_jit
def _deepest_disc_pair(I, J, xJ, yJ, sx, pos, sp, sphere_start, bound_radius, r_s, reach,
                       cand_a, cand_b):
    """(ka, kb, d2min): the closest disc pair of I and J's image (shifted by sx) closer than
    reach, or ka = -1. Only the discs of I inside J's bounding circle (grown by reach - r_s)
    are tested against the discs of J inside I's."""
    rA = bound_radius[J] + reach - r_s
    rB = bound_radius[I] + reach - r_s
    na = 0
    for k in range(sphere_start[I], sphere_start[I + 1]):
        ex = sp[k, 0] - xJ
        ey = sp[k, 1] - yJ
        if ex * ex + ey * ey < rA * rA:
            cand_a[na] = k
            na += 1
    nb = 0
    for k in range(sphere_start[J], sphere_start[J + 1]):
        ex = sp[k, 0] + sx - pos[I, 0]
        ey = sp[k, 1] - pos[I, 1]
        if ex * ex + ey * ey < rB * rB:
            cand_b[nb] = k
            nb += 1
    d2min = reach * reach
    ka = -1
    kb = -1
    for a in range(na):
        xa = sp[cand_a[a], 0]
        ya = sp[cand_a[a], 1]
        for b in range(nb):
            ex = xa - (sp[cand_b[b], 0] + sx)
            ey = ya - sp[cand_b[b], 1]
            d2 = ex * ex + ey * ey
            if d2 < d2min:
                d2min = d2
                ka = cand_a[a]
                kb = cand_b[b]
    return ka, kb, d2min


@_jit
def _apply_contact(I, J, p_idx, delta, nx, ny, cx, cy, sx,
                   pos, vel, omega, mass, radius_eq, mobile, planes,
                   E_star, mu, v_f, alpha, dt, hist_keys, hist_fs,
                   force, torque, stresslet, plane_force):
    """Contact force of one contact; accumulates on I and on J (grain J >= 0, or plane p_idx).

    (cx, cy) the contact point in I's frame of positions; sx the x shift of J's image."""
    key_j = J if J >= 0 else -1 - p_idx
    row = _hist_lookup(hist_keys, I, key_j)
    hsx = hist_fs[row, 0] if row >= 0 else 0.0
    hsy = hist_fs[row, 1] if row >= 0 else 0.0
    fx, fy, rIx, rIy, rJx, rJy, fs_x, fs_y = _contact_force(
        I, J, p_idx, delta, nx, ny, cx, cy, sx, pos, vel, omega, mass, radius_eq, mobile, planes,
        E_star, mu, v_f, alpha, dt, row >= 0, hsx, hsy)
    force[I, 0] += fx
    force[I, 1] += fy
    torque[I] += rIx * fy - rIy * fx
    stresslet[I, 0] += rIx * fx
    stresslet[I, 1] += rIx * fy
    stresslet[I, 2] += rIy * fx
    stresslet[I, 3] += rIy * fy
    if J >= 0:
        force[J, 0] -= fx
        force[J, 1] -= fy
        torque[J] -= rJx * fy - rJy * fx
        stresslet[J, 0] -= rJx * fx
        stresslet[J, 1] -= rJx * fy
        stresslet[J, 2] -= rJy * fx
        stresslet[J, 3] -= rJy * fy
    else:
        plane_force[p_idx, 0] -= fx
        plane_force[p_idx, 1] -= fy
    return key_j, fs_x, fs_y


@_jit
def dem_forces_nb(pos, angle, vel, omega, mass, radius_eq, bound_radius, mobile,
                  sphere_offsets, sphere_start, r_s, planes, period_x,
                  E, poisson, mu, alpha, dt, hist_keys, hist_fs, shape_kind, shape_par,
                  friction_speed):
    """Numba kernel behind :func:`dem_forces` (same arguments, exact dtypes required)."""
    n = pos.shape[0]
    n_planes = planes.shape[0]
    force = np.zeros((n, 2))
    torque = np.zeros(n)
    stresslet = np.zeros((n, 4))
    plane_force = np.zeros((n_planes, 2))
    E_star = cpu.effective_modulus(E, poisson, E, poisson)
    periodic = period_x > 0.0

    # world positions of the clump discs (unwrapped, each in its grain's own image), computed only
    # for grains that are near a plane or in a candidate pair
    n_sph = sphere_offsets.shape[0]
    sp = np.empty((max(n_sph, 1), 2))
    done = np.zeros(n, dtype=np.bool_)
    max_m = 0
    for I in range(n):
        if sphere_start[I + 1] - sphere_start[I] > max_m:
            max_m = sphere_start[I + 1] - sphere_start[I]

    cap = 8 * n + 16
    out_keys = np.empty((cap, 2), dtype=np.int64)
    out_fs = np.empty((cap, 2))
    n_out = 0

    # ---------------- grain-plane contacts ----------------
    for I in range(n):
        if mobile[I] == 0:
            continue
        for p in range(n_planes):
            px, py, nx, ny, height = _plane_height(planes, p, pos, I)
            if height >= bound_radius[I]:
                continue
            kind = shape_kind[I]
            best = 0.0
            kb = -1
            if _wall_needs_discs(kind):
                if not done[I]:
                    _place_discs(I, pos, angle, sphere_offsets, sphere_start, sp)
                    done[I] = True
                for k in range(sphere_start[I], sphere_start[I + 1]):
                    d = (sp[k, 0] - px) * nx + (sp[k, 1] - py) * ny
                    dl = r_s - d
                    if dl > best:
                        best = dl
                        kb = k
            xs = sp[kb, 0] if kb >= 0 else 0.0
            ys = sp[kb, 1] if kb >= 0 else 0.0
            found, delta, cx, cy = _wall_geometry(
                kind, shape_par[I, 0], shape_par[I, 1], shape_par[I, 2], shape_par[I, 3],
                shape_par[I, 4], pos[I, 0], pos[I, 1], angle[I], px, py, nx, ny, kb >= 0, xs, ys,
                best, r_s)
            if not found:
                continue
            kj, fsx, fsy = _apply_contact(I, -1, p, delta, nx, ny, cx, cy, 0.0,
                                          pos, vel, omega, mass, radius_eq, mobile, planes,
                                          E_star, mu, friction_speed, alpha, dt,
                                          hist_keys, hist_fs,
                                          force, torque, stresslet, plane_force)
            out_keys, out_fs, n_out = _record(out_keys, out_fs, n_out, I, kj, fsx, fsy)

    # ---------------- broad phase: cell grid on centroids ----------------
    if n > 1:
        bmax = 0.0
        for I in range(n):
            if bound_radius[I] > bmax:
                bmax = bound_radius[I]
        cell = 2.0 * bmax * (1.0 + 1e-12) + 1e-300
        ymin = pos[0, 1]
        ymax = pos[0, 1]
        xmin = pos[0, 0]
        xmax = pos[0, 0]
        for I in range(n):
            ymin = min(ymin, pos[I, 1])
            ymax = max(ymax, pos[I, 1])
            xmin = min(xmin, pos[I, 0])
            xmax = max(xmax, pos[I, 0])
        if periodic:
            xmin = 0.0
            xmax = period_x
        # keep the grid no larger than a few cells per grain (sparse, far-flung systems)
        limit = 4.0 * n + 64.0
        while ((xmax - xmin) / cell + 1.0) * ((ymax - ymin) / cell + 1.0) > limit:
            cell *= 2.0
        if periodic:
            ncx = max(1, int(period_x / cell))
            cwx = period_x / ncx
        else:
            ncx = int((xmax - xmin) / cell) + 1
            cwx = cell
        ncy = int((ymax - ymin) / cell) + 1
        n_cells = ncx * ncy
        cell_of = np.empty(n, dtype=np.int64)
        counts = np.zeros(n_cells + 1, dtype=np.int64)
        for I in range(n):
            x = pos[I, 0]
            if periodic:
                x = x - period_x * math.floor(x / period_x)
            ix = int((x - xmin) / cwx)
            if ix >= ncx:
                ix = ncx - 1
            if ix < 0:
                ix = 0
            iy = int((pos[I, 1] - ymin) / cell)
            if iy >= ncy:
                iy = ncy - 1
            c = iy * ncx + ix
            cell_of[I] = c
            counts[c + 1] += 1
        for c in range(n_cells):
            counts[c + 1] += counts[c]
        order = np.empty(n, dtype=np.int64)
        fill = counts[:n_cells].copy()
        for I in range(n):
            c = cell_of[I]
            order[fill[c]] = I
            fill[c] += 1

        cand_a = np.empty(max_m, dtype=np.int64)
        cand_b = np.empty(max_m, dtype=np.int64)
        xcells = np.empty(3, dtype=np.int64)
        for I in range(n):
            cI = cell_of[I]
            ix = cI % ncx
            iy = cI // ncx
            nxc = 0
            for dx in range(-1, 2):
                jx = ix + dx
                if periodic:
                    jx = jx % ncx
                elif jx < 0 or jx >= ncx:
                    continue
                dup = False
                for q in range(nxc):
                    if xcells[q] == jx:
                        dup = True
                if not dup:
                    xcells[nxc] = jx
                    nxc += 1
            for dy in range(-1, 2):
                jy = iy + dy
                if jy < 0 or jy >= ncy:
                    continue
                for q in range(nxc):
                    c = jy * ncx + xcells[q]
                    for slot in range(counts[c], counts[c + 1]):
                        J = order[slot]
                        if J <= I:
                            continue
                        if mobile[I] == 0 and mobile[J] == 0:
                            continue
                        ddx = pos[I, 0] - pos[J, 0]
                        sx = 0.0
                        if periodic:
                            sx = period_x * math.floor(ddx / period_x + 0.5)
                            ddx -= sx
                        ddy = pos[I, 1] - pos[J, 1]
                        reach = bound_radius[I] + bound_radius[J]
                        if ddx * ddx + ddy * ddy >= reach * reach:
                            continue
                        # J's image sits at pos[J] + (sx, 0)
                        xJ = pos[J, 0] + sx
                        yJ = pos[J, 1]
                        ka = -1
                        kb = -1
                        d2min = 4.0 * r_s * r_s
                        if _needs_discs(shape_kind[I], shape_kind[J]):
                            if not done[I]:
                                _place_discs(I, pos, angle, sphere_offsets, sphere_start, sp)
                                done[I] = True
                            if not done[J]:
                                _place_discs(J, pos, angle, sphere_offsets, sphere_start, sp)
                                done[J] = True
                            ka, kb, d2min = _deepest_disc_pair(
                                I, J, xJ, yJ, sx, pos, sp, sphere_start, bound_radius, r_s,
                                _seed_reach(shape_kind[I], shape_kind[J], r_s), cand_a, cand_b)
                        found, delta, nx, ny, cx, cy = _pair_geometry(
                            shape_kind[I], shape_par[I, 0], shape_par[I, 1], shape_par[I, 2],
                            shape_par[I, 3], shape_par[I, 4], pos[I, 0], pos[I, 1], angle[I],
                            shape_kind[J], shape_par[J, 0], shape_par[J, 1], shape_par[J, 2],
                            shape_par[J, 3], shape_par[J, 4], xJ, yJ, angle[J], ka >= 0, sp[max(ka, 0), 0], sp[max(ka, 0), 1],
                            sp[max(kb, 0), 0], sp[max(kb, 0), 1], sx, d2min, r_s)
                        if not found:
                            continue
                        kj, fsx, fsy = _apply_contact(I, J, -1, delta, nx, ny, cx, cy, sx,
                                                      pos, vel, omega, mass, radius_eq, mobile,
                                                      planes, E_star, mu, friction_speed,
                                                      alpha, dt, hist_keys, hist_fs,
                                                      force, torque, stresslet, plane_force)
                        out_keys, out_fs, n_out = _record(out_keys, out_fs, n_out, I, kj, fsx,
                                                          fsy)

    # sort the new history lexicographically by (I, J)
    stride = n + n_planes + 1
    comb = np.empty(n_out, dtype=np.int64)
    for q in range(n_out):
        comb[q] = out_keys[q, 0] * stride + (out_keys[q, 1] + n_planes)
    perm = np.argsort(comb)
    new_keys = np.empty((n_out, 2), dtype=np.int64)
    new_fs = np.empty((n_out, 2))
    for q in range(n_out):
        new_keys[q, 0] = out_keys[perm[q], 0]
        new_keys[q, 1] = out_keys[perm[q], 1]
        new_fs[q, 0] = out_fs[perm[q], 0]
        new_fs[q, 1] = out_fs[perm[q], 1]
    return force, torque, stresslet, plane_force, new_keys, new_fs


def empty_history():
    """An empty tangential history: (keys (0, 2) int64, fs (0, 2) float64)."""
    return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 2), dtype=np.float64)


def _f64(a, shape=None):
    a = np.ascontiguousarray(a, dtype=np.float64)
    if shape is not None:
        a = a.reshape(shape)
    return a


def dem_forces(pos, angle, vel, omega, mass, radius_eq, bound_radius, mobile,
               sphere_offsets, sphere_start, r_s, planes, period_x,
               E, poisson, mu, alpha, dt, hist_keys=None, hist_fs=None, shape_kind=None,
               shape_par=None, friction_speed=DEFAULT_FRICTION_SPEED):
    """Contact forces on a set of rigid clump grains (see the module docstring).

    Arguments (n grains, M clump discs, P planes, K stored contacts):
      pos (n, 2), angle (n,), vel (n, 2), omega (n,), mass (n,) [rho_s * area],
      radius_eq (n,) [sqrt(area/pi)], bound_radius (n,) [max |offset| + r_s],
      mobile (n,) int8 [1 free, 0 fixed or prescribed: infinite mass],
      sphere_offsets (M, 2) body frame, sphere_start (n+1,) int64 CSR, r_s float,
      planes (P, 6) [px, py, nx, ny, vx, vy] (normal into the domain), period_x (0: not periodic),
      E [Pa], poisson, mu, alpha [c_n = alpha sqrt(M* k_n), see damping.alpha_from_restitution],
      dt [tangential spring increment], hist_keys (K, 2) int64, hist_fs (K, 2) float64,
      shape_kind (n,) int8 and shape_par (n, 5) (or (n, 3): no offset): each grain's analytic
      outline (:mod:`.contact_geometry`; None: every grain is a clump), friction_speed v_f [m/s] of the
      friction cap mu |F_n| tanh(|v_t| / v_f).
    Returns (force (n, 2), torque (n,), stresslet (n, 4) [xx, xy, yx, yy] = sum r (x) f,
      plane_force (P, 2) [force of the grains on each plane], hist_keys_out, hist_fs_out).
    """
    if hist_keys is None or hist_fs is None:
        hist_keys, hist_fs = empty_history()
    n = np.shape(pos)[0]
    planes = np.zeros((0, 6)) if planes is None else planes
    if shape_kind is None:
        shape_kind = np.full(n, cg.CLUMP, np.int8)
        shape_par = np.zeros((n, 5))
    shape_par = np.asarray(shape_par, float).reshape(n, -1)
    if shape_par.shape[1] == 3:
        shape_par = np.hstack([shape_par, np.zeros((n, 2))])
    return dem_forces_nb(
        _f64(pos, (n, 2)), _f64(angle, (n,)), _f64(vel, (n, 2)), _f64(omega, (n,)),
        _f64(mass, (n,)), _f64(radius_eq, (n,)), _f64(bound_radius, (n,)),
        np.ascontiguousarray(mobile, dtype=np.int8).reshape(n),
        _f64(sphere_offsets, (-1, 2)), np.ascontiguousarray(sphere_start, dtype=np.int64),
        float(r_s), _f64(planes, (-1, 6)), float(period_x),
        float(E), float(poisson), float(mu), float(alpha), float(dt),
        np.ascontiguousarray(hist_keys, dtype=np.int64).reshape(-1, 2), _f64(hist_fs, (-1, 2)),
        np.ascontiguousarray(shape_kind, dtype=np.int8).reshape(n), _f64(shape_par, (n, 5)),
        float(friction_speed))
