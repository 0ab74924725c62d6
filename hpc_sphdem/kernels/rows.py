"""The per-row loop bodies, written once; each backend compiles them into its own loop.

Every function here is plain Python over scalars and the cell-sorted particle arrays: what one
row ``i`` of a pass computes (its neighbour sums, and for most of them the writes of its
outputs). They call the formulas of :mod:`hpc_sphdem.sph.formulas` and the pair body of
:mod:`hpc_sphdem.sph.pair_body` by bare name, and each other through :data:`ORDER`.
:func:`build` compiles them against a backend's builds of those names:

* kernels/cpu.py with ``njit(cache=True, inline="always")``, called inside its ``prange`` loops
  (inlined, so each kernel still compiles to one function, under the caller's flags);
* kernels/cuda.py with its ``_device`` (``cuda.jit(device=True)``, force-inlined on a GPU), called
  by a kernel of one thread a row after its ``cuda.grid`` guard;
* kernels/host.py and kernels/cuda_resident.py likewise for the rows of the cell-order gather
  and of the symplectic step, which the host solver and the device-resident one share.

So a backend file keeps only its loop shell (the prange loop or the grid guard, and the launch
wrapper), and the two backends perform the same floating-point operations in the same order by
construction: on the Numba CUDA simulator each kernel equals the CPU's bit for bit when the CPU is
built without fastmath (tests/test_cuda_sim.py). The symmetric (half-shell) pair loop of the CPU
and the float32 CUDA kernel walk their neighbours in their own ways and stay in their backends;
they take a pair's terms from sph/pair_body.py all the same.

Layout: the kind codes and the params slots below are the one layout of every backend
(kernels.cpu re-exports them, kernels.cuda takes them from there).
"""
import math

from hpc_sphdem.sph.formulas import (ALPHA_2D, grain_backstop, no_slip_velocity,  # noqa: F401
                                     position_divergence_term, shear_moment_term, sps_stress,
                                     wendland_f, wendland_f_q, wendland_w)
from hpc_sphdem.particles import FLUID, GRAIN, WALL  # noqa: F401  (the kind codes, once)
from hpc_sphdem.sph.pair_body import pair_continuity, pair_momentum, rebind  # noqa: F401

# params layout (float64 array)
P_H, P_NU, P_ETA2, P_RHO0, P_C0, P_DELTA, P_GX, P_GY, P_BCOEFF, P_GAMMA, P_CS_DP2, P_CI_DP2 = range(12)
P_NU_C = 12  # nu of the central form (normalised for it); P_NU: of the Lo & Shao form if active
N_PARAMS = 13

# the names a backend supplies its own builds of
FORMULAS = ("no_slip_velocity", "position_divergence_term", "shear_moment_term", "sps_stress",
            "wendland_f", "wendland_f_q", "wendland_w", "pair_momentum", "pair_continuity")


def cell_of(x, y, i, x0, y0, inv_cs, ncx, ncy):
    """The cell of row i for cells of 1/inv_cs from (x0, y0) (row-major, x fastest), clamped
    to the grid."""
    cx = int((x[i] - x0) * inv_cs)
    cy = int((y[i] - y0) * inv_cs)
    cx = min(max(cx, 0), ncx - 1)
    cy = min(max(cy, 0), ncy - 1)
    return cy * ncx + cx


def kernel_scalars(params):
    """The pair loops' kernel scalars: (h, 1/h, the F constant fk of wendland_f_q, eta^2, the
    squared support radius (2h)^2)."""
    h = params[P_H]
    return h, 1.0 / h, -5.0 * ALPHA_2D / (h * h * h * h), params[P_ETA2], 4.0 * h * h


def cell_block(c, ncx, ncy):
    """The cells within one cell of cell c, clipped to the grid, as (row0, row1, width): rows of
    width cells that begin at the cells row in range(row0, row1, ncx), each row's particles one
    contiguous range start[row] <= j < start[row + width] of the sorted arrays (cells are
    row-major, x fastest)."""
    cx = c % ncx
    cy = c // ncx
    kx0 = max(cx - 1, 0)
    return (max(cy - 1, 0) * ncx + kx0, min(cy + 2, ncy) * ncx + kx0,
            min(cx + 1, ncx - 1) - kx0 + 1)


def separation(x, y, i, j):
    """x_ij, y_ij and r_ij^2."""
    dx = x[i] - x[j]
    dy = y[i] - y[j]
    return dx, dy, dx * dx + dy * dy


def extrapolate_solid_row(i, x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell, start,
                          ncx, ncy, params, p_out, vex_out, vey_out):
    """Adami, Hu & Adams (2012) wall/solid values of row i from the surrounding fluid.

    p_s = [sum_f p_f W + (g - a_s) . sum_f rho_f (x_s - x_f) W] / sum_f W. No-slip velocity: the
    fluid's velocity relative to the body, mirrored through the solid particle. Adami's 2 v_s - v~
    (v~ the Shepard average of the fluid velocity) assumes a translating wall; for a body turning
    at omega the body velocity at the fluid's mean position differs from v_s by omega x (x~ - x_s),
    so v_e = 2 v_s - v~ - omega x (x_s - x~). Without it a free disk in shear over-spins
    (Omega* = 0.9 instead of 0.5). Fluid and halo rows keep p, v.
    """
    if kind[i] == FLUID or own[i] == 0:
        p_out[i] = p[i]
        vex_out[i] = vx[i]
        vey_out[i] = vy[i]
        return
    h = params[P_H]
    support2 = 4.0 * h * h
    sw = 0.0
    sp = 0.0
    srx = 0.0
    sry = 0.0
    svx = 0.0
    svy = 0.0
    sdx = 0.0
    sdy = 0.0
    row0, row1, width = cell_block(cell[i], ncx, ncy)
    for row in range(row0, row1, ncx):
        for j in range(start[row], start[row + width]):
            if kind[j] != FLUID:
                continue
            dx, dy, r2 = separation(x, y, i, j)
            if r2 >= support2:
                continue
            wij = wendland_w(math.sqrt(r2), h)
            sw += wij
            sp += p[j] * wij
            srx += rho[j] * dx * wij
            sry += rho[j] * dy * wij
            svx += vx[j] * wij
            svy += vy[j] * wij
            sdx += dx * wij
            sdy += dy * wij
    if sw > 0.0:
        p_out[i] = (sp + (params[P_GX] - acc_x[i]) * srx + (params[P_GY] - acc_y[i]) * sry) / sw
        vex_out[i], vey_out[i] = no_slip_velocity(vx[i], vy[i], svx, svy, sdx, sdy, sw, omega[i])
    else:
        p_out[i] = 0.0
        vex_out[i] = vx[i]
        vey_out[i] = vy[i]


def extrapolate_spin_row(i, x, y, spin, kind, own, cell, start, ncx, ncy, params, slip, out):
    """Row i's spin for the spin viscous form: a fluid (or halo) row's own; a solid's the Shepard
    mean of the fluid spins around it, minus that mean on a free-slip wall's row (slip[i] != 0;
    slip may be empty), 0 with no fluid in reach.

    A solid's no-slip velocity continues the fluid's relative velocity field through the surface
    by Adami's mirror (2 v_s - v~, v~ the Shepard mean of the fluid around it), and a mirrored
    shear keeps its vorticity: the solid's spin is the same Shepard mean of the fluid's spins. (A
    linear least-squares continuation of the spins instead, read at the solid particle, moved the
    drag of cylinder_array at a/dp = 40 from +2.0 % to +2.2 %: not the spin's error.) At a
    free-slip wall the tangential velocity is mirrored the other way and the vorticity is odd
    about the wall: the solid's spin is minus that mean.
    """
    if kind[i] == FLUID or own[i] == 0:
        out[i] = spin[i]
        return
    mirror = slip.shape[0] > 0 and slip[i] != 0
    h = params[P_H]
    support2 = 4.0 * h * h
    sw = 0.0
    ss = 0.0
    row0, row1, width = cell_block(cell[i], ncx, ncy)
    for row in range(row0, row1, ncx):
        for j in range(start[row], start[row + width]):
            if kind[j] != FLUID:
                continue
            r2 = separation(x, y, i, j)[2]
            if r2 >= support2:
                continue
            w = wendland_w(math.sqrt(r2), h)
            sw += w
            ss += w * spin[j]
    if sw <= 0.0:
        out[i] = 0.0
    else:
        out[i] = -ss / sw if mirror else ss / sw


def sps_row(i, x, y, vx, vy, rho, mass, kind, own, cell, start, ncx, ncy, params, txx, txy, tyy):
    """SPS stress of row i from its SPH velocity gradient (owned fluid rows; 0 on the others)."""
    txx[i] = 0.0
    txy[i] = 0.0
    tyy[i] = 0.0
    if kind[i] != FLUID or own[i] == 0:
        return
    h = params[P_H]
    support2 = 4.0 * h * h
    dudx = 0.0
    dudy = 0.0
    dvdx = 0.0
    dvdy = 0.0
    row0, row1, width = cell_block(cell[i], ncx, ncy)
    for row in range(row0, row1, ncx):
        for j in range(start[row], start[row + width]):
            if j == i:
                continue
            dx, dy, r2 = separation(x, y, i, j)
            if r2 >= support2:
                continue
            f = wendland_f(math.sqrt(r2), h)
            vol = mass[j] / rho[j]
            # grad v_i ~ sum_j V_j (v_j - v_i) (x) grad_i W_ij
            du = vx[j] - vx[i]
            dv = vy[j] - vy[i]
            dudx += vol * du * f * dx
            dudy += vol * du * f * dy
            dvdx += vol * dv * f * dx
            dvdy += vol * dv * f * dy
    sxx = dudx
    syy = dvdy
    sxy = 0.5 * (dudy + dvdx)
    a, b, d = sps_stress(sxx, sxy, syy, rho[i], params[P_CS_DP2], params[P_CI_DP2])
    txx[i] = a
    txy[i] = b
    tyy[i] = d


def surface_divergence_row(i, x, y, vol, kind, own, cell, start, ncx, ncy, params, divr):
    """div r of row i over every neighbour (walls and grains included, so a particle next to a
    solid is not taken for a surface one) for owned fluid rows; 2 on the others."""
    if kind[i] != FLUID or own[i] == 0:
        divr[i] = 2.0
        return
    h, inv_h, fk, _, support2 = kernel_scalars(params)
    s = 0.0
    row0, row1, width = cell_block(cell[i], ncx, ncy)
    for row in range(row0, row1, ncx):
        for j in range(start[row], start[row + width]):
            r2 = separation(x, y, i, j)[2]
            if r2 >= support2 or j == i:
                continue
            s += position_divergence_term(vol[j], wendland_f_q(math.sqrt(r2) * inv_h, fk), r2)
    divr[i] = s


def shear_moment_row(i, x, y, vol, own, cell, start, ncx, ncy, params, out):
    """M_i of row i over all its neighbours, fluid and solid (the full support, so a row next to
    a wall or a grain sees the same kind of lattice sum as one inside the fluid); 0 on halo rows.

    No test in the inner loop: j = i adds 0 (x_ij = 0) and so does a j outside the support
    (F = 0), so each neighbour row is one plain sum that LLVM can vectorise.
    """
    if own[i] == 0:
        out[i] = 0.0
        return
    h, inv_h, fk, eta2, _ = kernel_scalars(params)
    s = 0.0
    row0, row1, width = cell_block(cell[i], ncx, ncy)
    for row in range(row0, row1, ncx):
        for j in range(start[row], start[row + width]):
            dx, dy, r2 = separation(x, y, i, j)
            s += shear_moment_term(vol[j], wendland_f_q(math.sqrt(r2) * inv_h, fk), dx, dy,
                                   1.0 / (r2 + eta2))
    out[i] = s


def surface_geometry(params, k, local):
    """Row k's (depth under its surface, outward normal x, y, signed curvature there) for the
    pairwise continuation: params carries them as four blocks of one value per (sorted) row
    after its N_PARAMS scalars and, with the central form's local normalisation, after its
    block of factors."""
    nt = (params.shape[0] - N_PARAMS) // (5 if local else 4)
    base = N_PARAMS + nt if local else N_PARAMS
    return (params[base + k], params[base + nt + k], params[base + 2 * nt + k],
            params[base + 3 * nt + k])


def pair_consts(params):
    """pair_body's run constants: (nu, nu_c, h, delta h c0, gx, gy, 1/c0^2)."""
    h = params[P_H]
    c0 = params[P_C0]
    return (params[P_NU], params[P_NU_C], h, params[P_DELTA] * h * c0, params[P_GX],
            params[P_GY], 1.0 / (c0 * c0))


def add_pair(terms, consts, geom, me, other, sums):
    """sums = (ax, ay, drho, gcx, gcy, vsig, spin rate) of me with the pair's shares added
    (sph/pair_body.py): the gather loops' step, one pair at a time in neighbour order."""
    ax, ay, dr, gx, gy, vs, sr = sums
    a0, a1, a5, a6 = pair_momentum(terms, consts, geom, me, other)
    a2, a3, a4 = pair_continuity(terms, consts, geom, me, other)
    if a5 > vs:
        vs = a5
    return ax + a0, ay + a1, dr + a2, gx + a3, gy + a4, vs, sr + a6


def fold_sums(total, part):
    """A gather loop's running sums with a chunk's sums added (the CPU folds them every NB_CAP
    neighbours, and the CUDA loop at the same counts, so both add in the same order); vsig is
    the chunk's, a running maximum."""
    return (total[0] + part[0], total[1] + part[1], total[2] + part[2], total[3] + part[3],
            total[4] + part[4], part[5], total[6] + part[6])


def halo_rates(i, own, ax, ay, drho, gcx, gcy, vsig, dspin, use_spin):
    """Whether row i is a halo copy, whose rates are not kept: then they are stored as 0."""
    if own[i] != 0:
        return False
    store_rates(i, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), ax, ay, drho, gcx, gcy, vsig, dspin,
                use_spin)
    return True


def store_rates(i, sums, ax, ay, drho, gcx, gcy, vsig, dspin, use_spin):
    """Row i's (ax, ay, drho, gcx, gcy, vsig, spin rate) into the output arrays; the spin rate
    only with use_spin and a dspin (the CPU passes None without the spin form, the GPU a
    placeholder array)."""
    ax[i] = sums[0]
    ay[i] = sums[1]
    drho[i] = sums[2]
    gcx[i] = sums[3]
    gcy[i] = sums[4]
    vsig[i] = sums[5]
    if use_spin and dspin is not None:
        dspin[i] = sums[6]


def moment_row(i, x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell, start, ncx,
               ncy, params, lo_shao, mixed, local, use_spin, pairwise, mxx, mxy, myx, myy):
    """An owned row's share of its pair forces' moments, [xx, xy, yx, yy] like the stresslet's
    r_a f_b: -1/2 sum_j x_ij (x) m_i a_ij, with a_ij fluid_rates' pair acceleration of row i
    (sph/pair_body.py: the pressure and viscous terms; SPS and diffusion are left out: no
    suspension cell runs SPS, and diffusion moves no momentum). A grain row sums over its fluid
    neighbours, a fluid row over every neighbour (fluid, grain, wall), a wall row is 0. spin:
    the sorted spins (extrapolated on solids), read only with use_spin.

    Why the moments: a pair force acts along the bond between x_k and x_j; the Irving-Kirkwood
    (virial) split gives half of each bond's moment to either partner, i.e. it acts at the pair's
    midpoint. The stresslet sum r_k (x) f_k puts all of it at the grain particle, up to 2h deep
    in the grain: the fluid's share of those bonds then belongs neither to the fluid's
    mu_f gamma_dot nor to the grain, and a single free disk's 1 + stresslet falls 21 % (of
    mu_r - 1) below its wall stress at D/6 (12 % at D/12). Adding the moments
    m_k = -1/2 sum_j x_kj (x) f_kj to r_k (x) f_k closes that balance to 2 % at D/6 and 0.4 % at
    D/8-D/12 (benchmarks/stresslet_balance.py). The fluid rows' moments, summed, are the fluid's
    own share of the volume-averaged stress (its bonds with each other, and its halves of those
    with grains and walls): Eq. 20 takes it to be mu_f gamma_dot L H, which the discrete fluid
    only approaches with resolution (diagnostics/rheology.py).
    """
    sxx = 0.0
    sxy = 0.0
    syx = 0.0
    syy = 0.0
    grain_i = kind[i] == GRAIN
    if own[i] != 0 and (grain_i or kind[i] == FLUID):
        h, inv_h, fk, eta2, support2 = kernel_scalars(params)
        c0 = params[P_C0]
        # no diffusion, SPS or shifting; mixed is the central form at a grain
        terms = (False, False, False, False, lo_shao, mixed, local, use_spin, pairwise)
        consts = (params[P_NU], params[P_NU_C], h, 0.0, 0.0, 0.0, 1.0 / (c0 * c0))
        c_i = params[N_PARAMS + i] if local else 1.0
        sp_i = spin[i] if use_spin else 0.0
        if grain_i:
            wd_i, wnx_i, wny_i, wk_i = 0.0, 0.0, 0.0, 0.0
            if pairwise:
                wd_i, wnx_i, wny_i, wk_i = surface_geometry(params, i, local)
            me = (mass[i], vol[i], rho[i], 1.0 / rho[i], rho[i], p[i], vex[i], vey[i], vx[i],
                  vy[i], 0.0, 1.0, c_i, sp_i, 0.0, 0.0, 0.0, wd_i, wnx_i, wny_i, wk_i)
        else:
            me = (mass[i], vol[i], rho[i], 1.0 / rho[i], rho[i], p[i], vx[i], vy[i], vx[i],
                  vy[i], 1.0, 0.0, c_i, sp_i, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        hm = -0.5 * mass[i]
        row0, row1, width = cell_block(cell[i], ncx, ncy)
        for row in range(row0, row1, ncx):
            for j in range(start[row], start[row + width]):
                fluid_j = kind[j] == FLUID
                if j == i or (grain_i and not fluid_j):
                    continue
                dx, dy, r2 = separation(x, y, i, j)
                if r2 >= support2:
                    continue
                f = wendland_f_q(math.sqrt(r2) * inv_h, fk)
                c_j = params[N_PARAMS + j] if local else 1.0
                sp_j = spin[j] if use_spin else 0.0
                if fluid_j:
                    other = (mass[j], vol[j], rho[j], 1.0 / rho[j], rho[j], p[j], vx[j], vy[j],
                             vx[j], vy[j], 1.0, 0.0, c_j, sp_j, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                else:  # a solid: its no-slip (mirrored) velocity, as in fluid_rates
                    wd_j, wnx_j, wny_j, wk_j = 0.0, 0.0, 0.0, 0.0
                    if pairwise:
                        wd_j, wnx_j, wny_j, wk_j = surface_geometry(params, j, local)
                    other = (mass[j], vol[j], rho[j], 1.0 / rho[j], rho[j], p[j], vex[j], vey[j],
                             vx[j], vy[j], 0.0, 1.0 if kind[j] == GRAIN else 0.0, c_j, sp_j,
                             0.0, 0.0, 0.0, wd_j, wnx_j, wny_j, wk_j)
                ax, ay, _, _ = pair_momentum(terms, consts, (dx, dy, r2, f, 1.0 / (r2 + eta2)), me,
                                             other)
                sxx += hm * dx * ax
                sxy += hm * dx * ay
                syx += hm * dy * ax
                syy += hm * dy * ay
    mxx[i] = sxx
    mxy[i] = sxy
    myx[i] = syx
    myy[i] = syy


def sorted_row(s, perm, n_owned, cell, x, y, vx, vy, rho, kind, mass, vol, scell, sx, sy, svx,
               svy, srho, skind, smass, svol, sown):
    """Row s of the cell-ordered fields: combined row r = perm[s], owned when r < n_owned; r."""
    r = perm[s]
    scell[s] = cell[r]
    sx[s] = x[r]
    sy[s] = y[r]
    svx[s] = vx[r]
    svy[s] = vy[r]
    srho[s] = rho[r]
    skind[s] = kind[r]
    smass[s] = mass[r]
    svol[s] = vol[r]
    sown[s] = 1 if r < n_owned else 0
    return r


def half_step_row(i, kind, hd, gx, gy, ax, ay, drho, x, y, vx, vy, rho, x_n, y_n, vx_n, vy_n,
                  rho_n):
    """Keep row i's state at t_n in the *_n arrays and move it to t_n + dt/2 (fluid: density,
    position and velocity; walls: position at their prescribed velocity; grain rows: untouched,
    their bodies move them)."""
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


def full_step_row(i, kind, dt, gx, gy, shift_coef, ax, ay, drho, gcx, gcy, x, y, vx, vy, rho,
                  x_n, y_n, vx_n, vy_n, rho_n):
    """The symplectic corrector of row i from the half-step rates (EQUATIONS.md 'Time
    stepping'): fluid density rho_n (2 - eps)/(2 + eps), velocity from t_n, position by the new
    velocity over the second half, then shifted by -shift_coef |v| dt gc (shift_coef = shifting_A
    h; 0: no shift, gcx and gcy are not read); walls to t_n + dt at their prescribed velocity."""
    hd = 0.5 * dt
    k = kind[i]
    if k == FLUID:
        rh = rho[i]
        eps = -(drho[i] / (rh if rh != 0.0 else 1.0)) * dt
        rho[i] = rho_n[i] * (2.0 - eps) / (2.0 + eps)
        vxi = vx_n[i] + dt * (ax[i] + gx)
        vyi = vy_n[i] + dt * (ay[i] + gy)
        vx[i] = vxi
        vy[i] = vyi
        xi = x[i] + hd * vxi
        yi = y[i] + hd * vyi
        if shift_coef != 0.0:
            coef = -shift_coef * math.hypot(vxi, vyi) * dt
            xi = xi + coef * gcx[i]
            yi = yi + coef * gcy[i]
        x[i] = xi
        y[i] = yi
    elif k == WALL:
        x[i] = x_n[i] + dt * vx_n[i]
        y[i] = y_n[i] + dt * vy_n[i]


def grain_backstop_row(px, py, b, gpos, gangle, gcentre, bound_r, outline_r, period_x, dp, c0sq):
    """The push of grain b on a fluid particle at (px, py) (sph/formulas.py: grain_backstop):
    (acceleration, its world direction ex, ey, the branch vector rx, ry from the grain's
    centroid, nearest periodic image). The depth is taken along the ray from the outline's
    centre, outline_r[b] being the outline's distance from it at NT angles from -pi (see
    geometry.shapes.radial_outline), and the push along that ray: for a disk the normal, for
    other shapes outward, which is what a backstop needs."""
    rx = px - gpos[b, 0]
    if period_x > 0.0:
        rx -= period_x * math.floor(rx / period_x + 0.5)
    ry = py - gpos[b, 1]
    rb = bound_r[b]
    if rx * rx + ry * ry > rb * rb:
        return 0.0, 0.0, 0.0, rx, ry
    c = math.cos(gangle[b])
    s = math.sin(gangle[b])
    bx = c * rx + s * ry - gcentre[b, 0]
    by = -s * rx + c * ry - gcentre[b, 1]
    rr = math.sqrt(bx * bx + by * by)
    if rr < 1e-9 * rb:
        return 0.0, 0.0, 0.0, rx, ry
    nt = outline_r.shape[1]
    u = (math.atan2(by, bx) + math.pi) * (nt / (2.0 * math.pi))
    k = int(math.floor(u))
    f = u - k
    r_out = (1.0 - f) * outline_r[b, k % nt] + f * outline_r[b, (k + 1) % nt]
    acc = grain_backstop(r_out - rr, dp, c0sq)
    if acc == 0.0:
        return 0.0, 0.0, 0.0, rx, ry
    ux = bx / rr
    uy = by / rr
    return acc, c * ux - s * uy, s * ux + c * uy, rx, ry


# callees first: each is compiled against the builds of those before it
ORDER = ("cell_of", "kernel_scalars", "cell_block", "separation", "surface_geometry",
         "extrapolate_solid_row",
         "extrapolate_spin_row", "sps_row", "surface_divergence_row", "shear_moment_row",
         "pair_consts", "add_pair", "fold_sums", "store_rates", "halo_rates", "moment_row",
         "half_step_row", "full_step_row")


def build(compile_fn, **formulas):
    """Every row of :data:`ORDER` compiled by ``compile_fn`` (``njit`` or a device jit) against
    the backend's ``formulas`` (builds of the names in :data:`FORMULAS`) and the builds of the
    rows before it: {name: build}."""
    missing = set(FORMULAS) - set(formulas)
    if missing:
        raise ValueError(f"rows.build: no build of {sorted(missing)}")
    built = dict(formulas)
    for name in ORDER:
        built[name] = compile_fn(rebind(globals()[name], **built))
    return built
