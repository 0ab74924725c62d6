"""The solver's element-wise host passes, each fused into one loop.

Solver.evaluate and Solver.advance work on host arrays whatever the backend (the CUDA kernels take
host arrays too). Written as numpy expressions, every operation there made a temporary of the
particle count and read its inputs again: at 100 000 particles these chains cost as much as a
third of a step. Each function below does one chain in a single pass, with the same floating-point
operations in the same order as the numpy expressions it replaces (no fastmath), so results are
bitwise those of the numpy code.
"""
import math

from numba import njit, prange

from hpc_sphdem.kernels import rows
from hpc_sphdem.kernels.rows import FLUID, WALL
from hpc_sphdem.sph import formulas as fm

tait_pressure = njit(cache=True, inline="always")(fm.tait_pressure)
wall_backstop_accel = njit(cache=True, inline="always")(fm.wall_backstop)
# the grains' law is the walls' about a plane inside the outline: one text, rebound to the build
_grain_backstop_row = njit(cache=True, inline="always")(rows.rebind(
    rows.grain_backstop_row, grain_backstop=njit(cache=True, inline="always")(
        rows.rebind(fm.grain_backstop, wall_backstop=wall_backstop_accel))))
# rows whose text the device solver's kernels share (kernels/cuda_resident.py)
_sorted_row = njit(cache=True, inline="always")(rows.sorted_row)
_half_step_row = njit(cache=True, inline="always")(rows.half_step_row)
_full_step_row = njit(cache=True, inline="always")(rows.full_step_row)


@njit(cache=True, parallel=True)
def sort_fields(perm, n_owned, x, y, vx, vy, rho, kind, mass, vol, cell, rho0, bcoeff, gamma,
                xs, ys, vxs, vys, rhos, kinds, masss, vols, owns, cells, ps):
    """Rows in cell order (row s of the outputs is combined row perm[s]), the ownership flag
    (combined rows below n_owned are this rank's) and the fluid's Tait pressure (0 on solids)."""
    for s in prange(perm.shape[0]):
        _sorted_row(s, perm, n_owned, cell, x, y, vx, vy, rho, kind, mass, vol, cells, xs, ys, vxs,
                    vys, rhos, kinds, masss, vols, owns)
        ps[s] = tait_pressure(rhos[s], rho0, bcoeff, gamma) if kinds[s] == FLUID else 0.0


@njit(cache=True, parallel=True)
def owned_rates(perm, n_owned, ax, ay, drho, gcx, gcy, vsig, kinds, masss, pe, gx, gy,
                rax, ray, rdrho, rgcx, rgcy, rvsig, fx, fy, p_solid):
    """Rates back in owned order, the solids' forces (SPH mass x acceleration by the fluid) and
    extrapolated pressure; returns max |a + g| over the owned fluid (the force dt limit)."""
    m2 = 0.0
    for s in prange(perm.shape[0]):
        i = perm[s]
        if i < n_owned:
            a_x = ax[s]
            a_y = ay[s]
            rax[i] = a_x
            ray[i] = a_y
            rdrho[i] = drho[s]
            rgcx[i] = gcx[s]
            rgcy[i] = gcy[s]
            rvsig[i] = vsig[s]
            p_solid[i] = pe[s]
            if kinds[s] == FLUID:
                fx[i] = 0.0 * a_x
                fy[i] = 0.0 * a_y
                bx = a_x + gx
                by = a_y + gy
                m2 = max(m2, bx * bx + by * by)
            else:
                fx[i] = masss[s] * a_x
                fy[i] = masss[s] * a_y
    return math.sqrt(m2)


@njit(cache=True, parallel=True)
def half_step(kind, x, y, vx, vy, rho, ax, ay, drho, gx, gy, hd, x_n, y_n, vx_n, vy_n, rho_n):
    """Keep the state at t_n in the *_n arrays and move fluid and walls to t_n + dt/2
    (kernels/rows.py: half_step_row)."""
    for i in prange(x.shape[0]):
        _half_step_row(i, kind, hd, gx, gy, ax, ay, drho, x, y, vx, vy, rho, x_n, y_n, vx_n, vy_n,
                       rho_n)


@njit(cache=True, parallel=True)
def full_step(kind, x, y, vx, vy, rho, ax, ay, drho, gx, gy, dt, x_n, y_n, vx_n, vy_n, rho_n):
    """The symplectic corrector from the half-step rates (kernels/rows.py: full_step_row); the
    solver shifts the fluid in a pass of its own, so no shift here (ax, ay stand in for the
    concentration gradient, which a zero shift coefficient never reads)."""
    for i in prange(x.shape[0]):
        _full_step_row(i, kind, dt, gx, gy, 0.0, ax, ay, drho, ax, ay, x, y, vx, vy, rho, x_n, y_n,
                       vx_n, vy_n, rho_n)


@njit(cache=True)
def solid_density(kind, pe, vol, rho0, bcoeff, gamma, rho, mass):
    """Solid rows' density from their extrapolated pressure (the Tait inverse, floored at 1e-3 of
    rho0's pressure scale) and the mass that goes with their volume; fluid rows untouched."""
    inv_gamma = 1.0 / gamma
    for s in range(kind.shape[0]):
        if kind[s] != FLUID:
            r = rho0 * max(1.0 + pe[s] / bcoeff, 1e-3) ** inv_gamma
            rho[s] = r
            mass[s] = r * vol[s]


@njit(cache=True)
def wall_backstop(kind, own, x, y, mass, planes, dp, c0sq, ax, ay, reaction):
    """Add the plane walls' backstop (sph/formulas.py: wall_backstop) to the owned fluid rows'
    ax, ay (cell order) and its reaction, the force on wall w, to reaction[w]. Serial: the
    reaction is a sum over rows, and the pass is one plane test a row."""
    for s in range(kind.shape[0]):
        if kind[s] != FLUID or own[s] == 0:
            continue
        for w in range(planes.shape[0]):
            nx = planes[w, 2]
            ny = planes[w, 3]
            acc = wall_backstop_accel((x[s] - planes[w, 0]) * nx + (y[s] - planes[w, 1]) * ny,
                                      dp, c0sq)
            if acc > 0.0:
                ax[s] += acc * nx
                ay[s] += acc * ny
                reaction[w, 0] -= mass[s] * acc * nx
                reaction[w, 1] -= mass[s] * acc * ny


@njit(cache=True)
def grain_backstop(kind, own, x, y, mass, gpos, gangle, gcentre, bound_r, outline_r, period_x, dp,
                   c0sq, ax, ay, sums):
    """Add the grains' backstop (sph/formulas.py: grain_backstop) to the owned fluid rows' ax,
    ay and its reaction to sums[b] = (Fx, Fy, torque, rx Fx, rx Fy, ry Fx, ry Fy) of grain b
    (GrainSet.partial_sums' columns: the reaction acts on the grain where the fluid particle
    is). Serial, every grain against every row by its bounding circle: a few grains a rank
    here; the paper's cells would want the cell list."""
    for s in range(kind.shape[0]):
        if kind[s] != FLUID or own[s] == 0:
            continue
        for b in range(gpos.shape[0]):
            acc, ex, ey, rx, ry = _grain_backstop_row(x[s], y[s], b, gpos, gangle, gcentre,
                                                      bound_r, outline_r, period_x, dp, c0sq)
            if acc > 0.0:
                ax[s] += acc * ex
                ay[s] += acc * ey
                fx = -mass[s] * acc * ex
                fy = -mass[s] * acc * ey
                sums[b, 0] += fx
                sums[b, 1] += fy
                sums[b, 2] += rx * fy - ry * fx
                sums[b, 3] += rx * fx
                sums[b, 4] += rx * fy
                sums[b, 5] += ry * fx
                sums[b, 6] += ry * fy


@njit(cache=True)
def wall_force_sums(kind, body, fx, fy, out):
    """out[w] += the force of the fluid on wall w's owned particles (serial: a few walls)."""
    for i in range(kind.shape[0]):
        if kind[i] == WALL:
            b = body[i]
            out[b, 0] += fx[i]
            out[b, 1] += fy[i]


@njit(cache=True, parallel=True)
def wrap_periodic(x, x0, length):
    """x <- x0 + (x - x0) mod length in place, numpy's floor modulo (np.mod), in one pass."""
    for i in prange(x.shape[0]):
        x[i] = x0 + (x[i] - x0) % length


@njit(cache=True)
def extent(x, y):
    """(min x, max x, min y, max y) in one pass; zeros for no rows."""
    if x.shape[0] == 0:
        return 0.0, 0.0, 0.0, 0.0
    x_lo = x[0]
    x_hi = x[0]
    y_lo = y[0]
    y_hi = y[0]
    for i in range(1, x.shape[0]):
        xi = x[i]
        yi = y[i]
        if xi < x_lo:
            x_lo = xi
        if xi > x_hi:
            x_hi = xi
        if yi < y_lo:
            y_lo = yi
        if yi > y_hi:
            y_hi = yi
    return x_lo, x_hi, y_lo, y_hi
