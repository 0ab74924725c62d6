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

from hpc_sphdem.sph import formulas as fm

FLUID = 0
WALL = 1

tait_pressure = njit(cache=True, inline="always")(fm.tait_pressure)


@njit(cache=True, parallel=True)
def sort_fields(perm, n_owned, x, y, vx, vy, rho, kind, mass, vol, cell, rho0, bcoeff, gamma,
                xs, ys, vxs, vys, rhos, kinds, masss, vols, owns, cells, ps):
    """Rows in cell order (row s of the outputs is combined row perm[s]), the ownership flag
    (combined rows below n_owned are this rank's) and the fluid's Tait pressure (0 on solids)."""
    for s in prange(perm.shape[0]):
        i = perm[s]
        xs[s] = x[i]
        ys[s] = y[i]
        vxs[s] = vx[i]
        vys[s] = vy[i]
        r = rho[i]
        rhos[s] = r
        k = kind[i]
        kinds[s] = k
        masss[s] = mass[i]
        vols[s] = vol[i]
        owns[s] = 1 if i < n_owned else 0
        cells[s] = cell[i]
        ps[s] = tait_pressure(r, rho0, bcoeff, gamma) if k == FLUID else 0.0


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
    """Keep the state at t_n in the *_n arrays and move fluid and walls to t_n + dt/2 (fluid:
    density, position and velocity; walls: position at their prescribed velocity)."""
    for i in prange(x.shape[0]):
        x_n[i] = x[i]
        y_n[i] = y[i]
        vx_n[i] = vx[i]
        vy_n[i] = vy[i]
        rho_n[i] = rho[i]
        k = kind[i]
        if k == FLUID:
            rho[i] = rho[i] + hd * drho[i]
            vx[i] = vx_n[i] + hd * (ax[i] + gx)
            vy[i] = vy_n[i] + hd * (ay[i] + gy)
        if k == FLUID or k == WALL:
            x[i] = x[i] + hd * vx_n[i]
            y[i] = y[i] + hd * vy_n[i]


@njit(cache=True, parallel=True)
def full_step(kind, x, y, vx, vy, rho, ax, ay, drho, gx, gy, dt, x_n, y_n, vx_n, vy_n, rho_n):
    """The symplectic corrector from the half-step rates (EQUATIONS.md 'Time stepping'): fluid
    density rho_n (2 - eps)/(2 + eps), velocity from t_n, position by the new velocity over the
    second half; walls to t_n + dt at their prescribed velocity."""
    hd = 0.5 * dt
    for i in prange(x.shape[0]):
        k = kind[i]
        if k == FLUID:
            rh = rho[i]
            eps = -(drho[i] / (rh if rh != 0 else 1.0)) * dt
            rho[i] = rho_n[i] * (2.0 - eps) / (2.0 + eps)
            vx[i] = vx_n[i] + dt * (ax[i] + gx)
            vy[i] = vy_n[i] + dt * (ay[i] + gy)
            x[i] = x[i] + hd * vx[i]
            y[i] = y[i] + hd * vy[i]
        elif k == WALL:
            x[i] = x_n[i] + dt * vx_n[i]
            y[i] = y_n[i] + dt * vy_n[i]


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
