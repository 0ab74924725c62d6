"""CPU kernels: thin prange loops around the row bodies of kernels/rows.py and the shared formulas.

Each pass but the symmetric pair loops is a ``prange`` over rows that calls its row body from
kernels/rows.py (compiled here with ``njit(inline="always")``; kernels/cuda.py compiles the same
text for the device), so this file holds loop shells, the flag bits and the pair loops.

Gather, not scatter (DESIGN.md), except in the two loops that dominate a step: each particle
sums over its neighbours and writes only itself, so the loops need no atomics. ``fluid_rates``
and ``shear_moment`` instead visit every pair once (a half-shell of cells, each pair's geometry,
kernel and loads shared by its two ends: 1.5-1.7x faster at 100 000 particles) and scatter j's
share; they still need no atomics because a thread working on cell row cy writes rows cy and
cy + 1 only, and rows of one parity run at a time. The gather forms (``fluid_rates_general``,
``shear_moment_gather``) stay as the reference the tests compare with and the loops
kernels/cuda.py mirrors (on a GPU, gather is the right form). Every loop takes a pair's terms
from the one pair body, sph/pair_body.py (the symmetric loop calls it twice, ends swapped). All arrays are in cell-sorted order (see neighbours.py); a particle whose
``own`` flag is 0 is a halo copy and is only read.

Active terms are compile-time constants. ``Physics.flags`` (solver.py) is the one description of
which terms a run uses: an int of the bits below (GRAINS, DEM and GRAVITY steer only the solver's
passes; FREE_SURFACE its surface pass; the rest the pair loop). ``_make_fluid_rates(bits)``
compiles the code of ``fluid_rates_general`` with ``bits`` bound as a constant, so numba/LLVM
fold the branches of every term that is off out of the compiled loop. The public function keeps
the signature the solver and kernels/cuda.py share: it masks ``flags`` with the bits the pair
loop reads (``FLUID_RATES_BITS``) and calls that variant, so a run compiles only what it uses
and scenes that differ in a bit the kernel ignores share a variant. Each variant is cached on
disk like any ``cache=True`` function, under its own name; ``variants_built()`` lists the ones
this process has compiled or loaded.

``fluid_rates_general`` itself takes its terms from the runtime flags: it is the loop that
kernels/cuda.py mirrors operation for operation, and the reference of the tests;
``fluid_rates_sym_general`` is the symmetric loop the variants are built from.

Adding a term (say X):
  1. a new bit here (the next free power of two) and in Physics.flags when the scene turns X on;
  2. its formula in hpc_sphdem/sph/formulas.py (scalars and math only: CUDA compiles it too);
  3. a pair-loop term: an ``if use_x:`` block in sph/pair_body.py's ``pair_momentum`` or
     ``pair_continuity`` (the one pair body of every loop, CPU and CUDA), its switch in ``_terms`` here and in kernels/cuda.py
     (a constant in a variant), and any new particle field in both ``_row`` loaders; a bit the
     pair loop ignores goes into SOLVER_ONLY_BITS instead, so that it does not build a second,
     identical variant;
  4. work outside the pair loop (an extra pass, a halo refresh) under ``if flags & X`` in
     Solver.evaluate / advance, so a scene without X never runs it;
  5. X in tests/test_term_specialisation.py, which checks every variant against the general
     kernel to round-off and that a bit that is off compiles no extra variant.
"""
import math
import types

import numpy as np
from numba import njit, prange

from hpc_sphdem.kernels import rows
# re-exported: the one layout of every backend
from hpc_sphdem.kernels.rows import (  # noqa: F401
    FLUID, GRAIN, N_PARAMS, P_BCOEFF, P_C0, P_CI_DP2, P_CS_DP2, P_DELTA, P_ETA2, P_GAMMA, P_GX, P_GY,
    P_H, P_NU, P_NU_C, P_RHO0, WALL)
from hpc_sphdem.sph import formulas as fm
from hpc_sphdem.sph import pair_body as pb

# LLVM's fast-math flags without reassociation ('reassoc'): with it, a kernel compiled in the
# running process and the same kernel loaded from numba's on-disk cache sum in different orders
# (the JIT and the object code that the cache stores are optimised separately), so a run's
# numbers depended on whether its kernels were compiled or cached (issue 16, item 7; measured:
# 1 ulp on a prange sum with 'reassoc' alone, none with every other flag). The rest ('contract'
# fuses multiply-adds, 'arcp', 'afn', no NaN/Inf/signed zero) rounds the same in both builds.
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}

_inline = dict(cache=True, inline="always")
w_kernel = njit(**_inline)(fm.wendland_w)
f_kernel = njit(**_inline)(fm.wendland_f)
tait_pressure = njit(**_inline)(fm.tait_pressure)
tait_density = njit(**_inline)(fm.tait_density)
pressure_term = njit(**_inline)(fm.pressure_term)
laminar_term = njit(**_inline)(fm.laminar_term)
diffusion_term = njit(**_inline)(fm.diffusion_term)
wendland_f_q = njit(**_inline)(fm.wendland_f_q)
central_viscous_term = njit(**_inline)(fm.central_viscous_term)
sps_stress = njit(**_inline)(fm.sps_stress)
position_divergence_term = njit(**_inline)(fm.position_divergence_term)
shear_moment_term = njit(**_inline)(fm.shear_moment_term)
spin_relative_velocity = njit(**_inline)(fm.spin_relative_velocity)
no_slip_velocity = njit(**_inline)(fm.no_slip_velocity)
spin_torque_term = njit(**_inline)(fm.spin_torque_term)

_builds = {nm: globals()[nm] for nm in pb.FORMULAS}
_pair_momentum = njit(**_inline)(pb.rebind(pb.pair_momentum, **_builds))
_pair_continuity = njit(**_inline)(pb.rebind(pb.pair_continuity, **_builds))
# the row bodies of every loop below (kernels/rows.py), inlined into their prange loops
_rows = rows.build(njit(**_inline), no_slip_velocity=no_slip_velocity,
                   position_divergence_term=position_divergence_term,
                   shear_moment_term=shear_moment_term, sps_stress=sps_stress, wendland_f=f_kernel,
                   wendland_f_q=wendland_f_q, wendland_w=w_kernel, pair_momentum=_pair_momentum,
                   pair_continuity=_pair_continuity)
(_cell_of, _kernel_scalars, _cell_block, _separation, _surface_geometry, _extrapolate_solid_row,
 _extrapolate_spin_row, _sps_row, _surface_divergence_row, _shear_moment_row, _moment_row,
 _consts, _add_pair, _fold_sums, _store_rates, _halo_rates) = (_rows[k] for k in (
    "cell_of", "kernel_scalars", "cell_block", "separation", "surface_geometry",
    "extrapolate_solid_row",
    "extrapolate_spin_row", "sps_row", "surface_divergence_row", "shear_moment_row",
    "moment_row", "pair_consts", "add_pair", "fold_sums", "store_rates", "halo_rates"))
_ZERO_SUMS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (ax, ay, drho, gcx, gcy, vsig, spin rate)

# flag bits
DENSITY_DIFFUSION = 1
SPS = 2
SHIFTING = 4
HYDROSTATIC_DIFFUSION = 8  # subtract the hydrostatic density difference in the delta-SPH term
LO_SHAO = 16  # Lo & Shao laminar term instead of the central (angular-momentum-conserving) one
# open top: read by Solver (drop fluid that leaves the box; with shifting, one surface_divergence
# pass so shifting stays tangential at the surface); the pair loop itself has no free-surface term
FREE_SURFACE = 32
# Lo & Shao between fluid particles and with walls, central for pairs with a grain particle: the
# central form's shear stress is a lattice sum carrying cos(4 theta), which the square lattice
# aliases, so it drifts by 0..+4.4 % as particle rows slide over each other (the Lo & Shao sum by
# < 0.03 %); grains keep the torque-free central form (issue 9)
MIXED_VISCOSITY = 64
# central form with a per-particle normalisation (sph.local_viscosity_normalisation): params then
# carries one factor c_i per (sorted) row after its N_PARAMS scalars, and a pair uses
# nu_c (c_i + c_j) / 2 (issue 9: exact for plane shear whatever the row offset)
LOCAL_VISC_NORM = 128
# the spin form (sph.viscosity: spin): Lo & Shao's pair force on the relative velocity less the
# pair's mean particle spin, at twice its coefficient (P_NU carries 2 nu), and the pair's torque
# handed to the two spins (spin in, spin rate out): isotropic like Lo & Shao, symmetric stress
# and exact angular momentum like the central form, for fluid, walls and grains alike
SPIN_VISCOSITY = 256
# the no-slip continuation pairwise (sph.wall_continuation: pairwise; Morris et al. 1997): a
# solid's viscous velocity continues each fluid neighbour's relative velocity linearly through
# the surface, from the two depths (params carries each row's depth and surface normal,
# kernels/rows.py: surface_geometry), instead of Adami's one mirror of the Shepard mean
PAIRWISE_WALL = 512


@njit(cache=True)
def cell_sort(x, y, x0, y0, inv_cs, ncx, ncy, cell, start, perm):
    """Counting sort of particles by cell (row-major, x fastest); fills cell, start, perm."""
    n = x.shape[0]
    ncell = ncx * ncy
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        c = _cell_of(x, y, i, x0, y0, inv_cs, ncx, ncy)
        cell[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:ncell].copy()
    for i in range(n):
        c = cell[i]
        perm[fill[c]] = i
        fill[c] += 1


@njit(cache=True, parallel=True)
def extrapolate_solids(x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell, start, ncx,
                       ncy, params, p_out, vex_out, vey_out):
    """Adami, Hu & Adams (2012) wall/solid pressure and no-slip velocity of every owned solid row
    from the surrounding fluid (kernels/rows.py: extrapolate_solid_row); fluid rows keep p, v."""
    for i in prange(x.shape[0]):
        _extrapolate_solid_row(i, x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell,
                               start, ncx, ncy, params, p_out, vex_out, vey_out)


@njit(cache=True, parallel=True)
def extrapolate_spin(x, y, spin, kind, own, cell, start, ncx, ncy, params, slip, out):
    """Spin of every owned row for the spin form: a fluid row's own, a solid's continued from
    the fluid around it (kernels/rows.py: extrapolate_spin_row); slip: 1 on the rows of
    free-slip walls (or empty)."""
    for i in prange(x.shape[0]):
        _extrapolate_spin_row(i, x, y, spin, kind, own, cell, start, ncx, ncy, params, slip, out)


@njit(cache=True, parallel=True)
def velocity_gradient_sps(x, y, vx, vy, rho, mass, kind, own, cell, start, ncx, ncy, params,
                          txx, txy, tyy):
    """SPS stress of each owned fluid particle from its SPH velocity gradient (kernels/rows.py:
    sps_row)."""
    for i in prange(x.shape[0]):
        _sps_row(i, x, y, vx, vy, rho, mass, kind, own, cell, start, ncx, ncy, params, txx, txy,
                 tyy)


@njit(cache=True, parallel=True)
def surface_divergence(x, y, vol, kind, own, cell, start, ncx, ncy, params, divr):
    """div r of each owned fluid particle over every neighbour (walls and grains included, so a
    particle next to a solid is not taken for a surface one); solids and halo rows get 2
    (kernels/rows.py: surface_divergence_row)."""
    for i in prange(x.shape[0]):
        _surface_divergence_row(i, x, y, vol, kind, own, cell, start, ncx, ncy, params, divr)


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def shear_moment_gather(x, y, vol, own, cell, start, ncx, ncy, params, out):
    """M_i of every owned row over all its neighbours, fluid and solid (kernels/rows.py:
    shear_moment_row).

    The row's inner loop has no test, so each neighbour row is one plain sum that LLVM vectorises
    (error_model="numpy": no ZeroDivisionError branch; r^2 + eta^2 > 0).
    """
    for i in prange(x.shape[0]):
        _shear_moment_row(i, x, y, vol, own, cell, start, ncx, ncy, params, out)


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def shear_moment(x, y, vol, own, cell, start, ncx, ncy, params, out):
    """shear_moment_gather's M_i (same arguments and results to round-off) from the half-shell loop of
    fluid_rates_sym_general: each pair once, j's share scattered to rows of the same parity
    (see there why that needs no atomics); x_ij (x) x_ij is even, so both ends add the same term
    with the other's volume."""
    _, inv_h, fk, eta2, _ = _kernel_scalars(params)
    n = x.shape[0]
    acc = np.zeros(n)
    for parity in range(2):
        for ry in prange((ncy - parity + 1) // 2):
            cy = parity + 2 * ry
            row = cy * ncx
            for cx in range(ncx):
                c = row + cx
                e0, b1, e1 = _half_shell(start, cx, cy, ncx, ncy)
                for i in range(start[c], start[c + 1]):
                    xi = x[i]
                    yi = y[i]
                    voli = vol[i]
                    s = 0.0
                    for seg in range(2):
                        for j in range(i + 1 if seg == 0 else b1, e0 if seg == 0 else e1):
                            # no test: a j outside the support adds 0 (F = 0), and a
                            # halo-halo pair only feeds halo rows, which are not kept; a plain
                            # sum over a contiguous j range that LLVM can vectorise
                            dx = xi - x[j]
                            dy = yi - y[j]
                            r2 = dx * dx + dy * dy
                            w = wendland_f_q(math.sqrt(r2) * inv_h, fk) / (r2 + eta2)
                            s += shear_moment_term(vol[j], w, dx, dy, 1.0)
                            acc[j] += shear_moment_term(voli, w, dx, dy, 1.0)
                    acc[i] += s
    for i in prange(n):
        out[i] = acc[i] if own[i] != 0 else 0.0


NB_CAP = 128  # neighbour buffer per particle; a fuller neighbourhood is processed in chunks


@njit(cache=True, inline="always")
def _terms(flags, params):
    """pair_body's term switches from the flag bits (constants in a variant)."""
    local = (flags & LOCAL_VISC_NORM) != 0 and params.shape[0] > N_PARAMS
    return ((flags & DENSITY_DIFFUSION) != 0, (flags & HYDROSTATIC_DIFFUSION) != 0,
            (flags & SPS) != 0, (flags & SHIFTING) != 0, (flags & LO_SHAO) != 0,
            (flags & MIXED_VISCOSITY) != 0, local, (flags & SPIN_VISCOSITY) != 0,
            (flags & PAIRWISE_WALL) != 0)


@njit(cache=True, inline="always")
def _row(k, mass, vol, rho, inv_rho_k, p, vvx, vvy, vx, vy, fl, kind, params, spin, txx, txy, tyy,
         terms):
    """Row k as pair_body's particle tuple; fields of terms that are off are not read (their
    arrays may be placeholders), spin None compiles its reads out."""
    local = terms[6]
    c = params[N_PARAMS + k] if local else 1.0
    sp = 0.0
    if spin is not None:
        sp = spin[k]
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    if terms[2]:
        t0 = txx[k]
        t1 = txy[k]
        t2 = tyy[k]
    wd = 0.0
    wnx = 0.0
    wny = 0.0
    wk = 0.0
    if terms[8] and kind[k] != FLUID:
        wd, wnx, wny, wk = _surface_geometry(params, k, local)
    return (mass[k], vol[k], rho[k], inv_rho_k, rho[k], p[k], vvx[k], vvy[k], vx[k], vy[k], fl[k],
            1.0 if kind[k] == GRAIN else 0.0, c, sp, t0, t1, t2, wd, wnx, wny, wk)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _pair_sums(i, nb, m, x, y, vx, vy, vvx, vvy, rho, p, mass, vol, fl, txx, txy, tyy,
               inv_h, fk, eta2, flags, vs, kind, params, spin):
    """Interactions of particle i with the m neighbours in nb (sph/pair_body.py):
    (ax, ay, drho, gcx, gcy, vsig, spin rate)."""
    terms = _terms(flags, params)
    consts = _consts(params)
    me = _row(i, mass, vol, rho, 1.0 / rho[i], p, vvx, vvy, vx, vy, fl, kind, params, spin, txx,
              txy, tyy, terms)
    sums = (0.0, 0.0, 0.0, 0.0, 0.0, vs, 0.0)
    for q in range(m):
        j = nb[q]
        dx, dy, r2 = _separation(x, y, i, j)
        geom = (dx, dy, r2, wendland_f_q(math.sqrt(r2) * inv_h, fk), 1.0 / (r2 + eta2))
        other = _row(j, mass, vol, rho, 1.0 / rho[j], p, vvx, vvy, vx, vy, fl, kind, params, spin,
                     txx, txy, tyy, terms)
        sums = _add_pair(terms, consts, geom, me, other, sums)
    return sums


# flags the pair loop does not read: they switch the solver's own passes on and off (high bits,
# clear of the pair-loop bits above, which take the next free low power of two)
GRAINS = 1 << 20  # grain particles: body accelerations and spin in the extrapolation, body sums
DEM = 1 << 21  # contacts between grains (and grain-wall planes)
GRAVITY = 1 << 22  # a body force (gravity or a driving acceleration)
# the pair forces' moments of the grain and fluid rows (pair_moments): the grain stresslets at
# the pair midpoint and the fluid's share of the stress; only scenes whose diagnostics read them
# (couette_suspension) pay for the extra pass
PAIR_MOMENTS = 1 << 23
SOLVER_ONLY_BITS = FREE_SURFACE | GRAINS | DEM | GRAVITY | PAIR_MOMENTS
# every other bit selects the fluid_rates variant: a new pair-loop bit needs no entry here
FLUID_RATES_BITS = ~SOLVER_ONLY_BITS

_fluid_rates_variants = {}


def variants_built():
    """The bit sets of the fluid_rates variants this process has compiled or loaded."""
    return sorted(_fluid_rates_variants)


_BITS = -1  # the general kernel: terms from the runtime flags


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def fluid_rates_general(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx,
                        ncy, params, flags, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig,
                        spin=None, dspin=None):
    """Momentum and continuity rates of owned particles.

    Fluid rows get accelerations (without gravity) and density rates. Solid rows (walls, grain
    particles) get the accelerations the fluid exerts on them (multiply by their mass for the
    force); solids do not interact with each other here (that is DEM's job).
    vsig is max_j |h v_ij . x_ij / (r^2 + eta^2)| for the sound/viscous dt limit; gc is the
    concentration gradient for particle shifting. vol = mass / rho (precomputed: one division
    less per pair; the symmetric loop's antisymmetry rests on it). spin / dspin (the spin form only; None without it, which compiles them out):
    the particle spins (solids: their extrapolated ones) and each owned row's spin rate times its
    moment of inertia over its mass.

    Two passes per particle: gather the neighbours inside the support (cells are row-major with
    x fastest, so the three cells of a neighbour row are one contiguous range), then a
    branch-light loop over them; measured 2x faster than one fused loop.
    """
    # a constant in a variant (see _make_fluid_rates): _pair_sums is inlined, so LLVM drops the
    # terms that are off
    flags = flags if _BITS < 0 else _BITS
    _, inv_h, fk, eta2, support2 = _kernel_scalars(params)
    n = x.shape[0]
    fl = np.empty(n)
    vvx = np.empty(n)
    vvy = np.empty(n)
    for i in prange(n):
        f_ = kind[i] == FLUID
        fl[i] = 1.0 if f_ else 0.0
        vvx[i] = vx[i] if f_ else vex[i]
        vvy[i] = vy[i] if f_ else vey[i]
    for i in prange(n):
        if _halo_rates(i, own, ax, ay, drho, gcx, gcy, vsig, dspin, True):
            continue
        nb = np.empty(NB_CAP, np.int64)
        total = _ZERO_SUMS
        m = 0
        fluid_i = kind[i] == FLUID
        row0, row1, width = _cell_block(cell[i], ncx, ncy)
        for row in range(row0, row1, ncx):
            for j in range(start[row], start[row + width]):
                if _separation(x, y, i, j)[2] >= support2 or j == i:
                    continue
                if not fluid_i and kind[j] != FLUID:
                    continue
                nb[m] = j
                m += 1
                if m == NB_CAP:
                    total = _fold_sums(total, _pair_sums(
                        i, nb, m, x, y, vx, vy, vvx, vvy, rho, p, mass, vol, fl, txx, txy, tyy,
                        inv_h, fk, eta2, flags, total[5], kind, params, spin))
                    m = 0
        total = _fold_sums(total, _pair_sums(
            i, nb, m, x, y, vx, vy, vvx, vvy, rho, p, mass, vol, fl, txx, txy, tyy,
            inv_h, fk, eta2, flags, total[5], kind, params, spin))
        _store_rates(i, total, ax, ay, drho, gcx, gcy, vsig, dspin, True)


# -- the symmetric (half-shell) pair loop: what fluid_rates runs on the CPU -------------------
#
# Every pair once instead of twice: particle i in cell (cx, cy) meets the later rows of its own
# cell, cell (cx + 1, cy) and the three cells of row cy + 1; each pair's geometry, kernel
# gradient and loads are shared by both ends, and each end's terms come from the same formula
# functions as the gather kernel's (arguments swapped). j's sums are scattered, so a thread that
# works on cell row cy writes rows cy and cy + 1 only: rows of one parity at a time never touch
# each other's particles, and the loop needs no atomics. Accumulators are one (n, 6) block, so a
# scattered update touches one cache line, not six.

A_X, A_Y, A_RHO, A_GX, A_GY, A_VS, A_SPIN = range(7)
N_ACC = 7


@njit(cache=True, inline="always")
def _half_shell(start, cx, cy, ncx, ncy):
    """The later rows that the rows of cell (cx, cy) meet, as row ranges of the sorted arrays:
    the rest of this row up to the end of cell (cx + 1, cy) ends at e0 (contiguous), and the
    three cells of row cy + 1 are b1..e1 (empty on the last row): (e0, b1, e1)."""
    row = cy * ncx
    e0 = start[row + min(cx + 1, ncx - 1) + 1]
    b1 = 0
    e1 = 0
    if cy + 1 < ncy:
        nrow = row + ncx
        b1 = start[nrow + max(cx - 1, 0)]
        e1 = start[nrow + min(cx + 1, ncx - 1) + 1]
    return e0, b1, e1


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _pair_sums_sym(i, nb, m, x, y, vx, vy, vvx, vvy, rho, inv_rho, p, mass, inv_mass, vol, fl,
                   txx, txy, tyy, kind, params, flags, acc, spin):
    """Both ends of i's pairs with the m neighbours in nb (sph/pair_body.py, called with the
    ends swapped for j: x_ji = -x_ij, the same r and F): j's shares go into acc[j], i's are
    returned (ax, ay, drho, gcx, gcy, vsig, spin rate)."""
    terms = _terms(flags, params)
    consts = _consts(params)
    _, inv_h, fk, eta2, _ = _kernel_scalars(params)
    me = _row(i, mass, vol, rho, inv_rho[i], p, vvx, vvy, vx, vy, fl, kind, params, spin, txx, txy,
              tyy, terms)
    mi = mass[i]
    xi = x[i]
    yi = y[i]
    axi = 0.0
    ayi = 0.0
    dri = 0.0
    gxi = 0.0
    gyi = 0.0
    vs = 0.0
    sri = 0.0
    for q in range(m):
        j = nb[q]
        dx = xi - x[j]
        dy = yi - y[j]
        r2 = dx * dx + dy * dy
        f = wendland_f_q(math.sqrt(r2) * inv_h, fk)
        inv_r2e = 1.0 / (r2 + eta2)
        other = _row(j, mass, vol, rho, inv_rho[j], p, vvx, vvy, vx, vy, fl, kind, params, spin,
                     txx, txy, tyy, terms)
        geom = (dx, dy, r2, f, inv_r2e)
        a0, a1, a5, a6 = _pair_momentum(terms, consts, geom, me, other)
        a2, a3, a4 = _pair_continuity(terms, consts, geom, me, other)
        b2, b3, b4 = _pair_continuity(terms, consts, (-dx, -dy, r2, f, inv_r2e), other, me)
        # j's momentum share by the pair's antisymmetry (pair_body.pair_momentum)
        ratio = mi * inv_mass[j]
        axi += a0
        ayi += a1
        dri += a2
        gxi += a3
        gyi += a4
        sri += a6
        acc[j, A_X] -= ratio * a0
        acc[j, A_Y] -= ratio * a1
        acc[j, A_RHO] += b2
        acc[j, A_GX] += b3
        acc[j, A_GY] += b4
        acc[j, A_SPIN] += ratio * a6
        if a5 > vs:
            vs = a5
        if a5 > acc[j, A_VS]:
            acc[j, A_VS] = a5
    return axi, ayi, dri, gxi, gyi, vs, sri


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def fluid_rates_sym_general(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start,
                            ncx, ncy, params, flags, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig,
                            spin=None, dspin=None):
    """fluid_rates_general's rates (same arguments, same results to round-off) from the
    symmetric half-shell loop described above."""
    flags = flags if _BITS < 0 else _BITS
    h = params[P_H]
    support2 = 4.0 * h * h
    n = x.shape[0]
    fl = np.empty(n)
    vvx = np.empty(n)
    vvy = np.empty(n)
    inv_rho = np.empty(n)
    inv_mass = np.empty(n)
    acc = np.empty((n, N_ACC))
    for i in prange(n):
        f_ = kind[i] == FLUID
        fl[i] = 1.0 if f_ else 0.0
        vvx[i] = vx[i] if f_ else vex[i]
        vvy[i] = vy[i] if f_ else vey[i]
        inv_rho[i] = 1.0 / rho[i]
        inv_mass[i] = 1.0 / mass[i]
        for c in range(N_ACC):
            acc[i, c] = 0.0
    for parity in range(2):
        for ry in prange((ncy - parity + 1) // 2):
            cy = parity + 2 * ry
            nb = np.empty(NB_CAP, np.int64)
            row = cy * ncx
            for cx in range(ncx):
                c = row + cx
                e0, b1, e1 = _half_shell(start, cx, cy, ncx, ncy)
                for i in range(start[c], start[c + 1]):
                    xi = x[i]
                    yi = y[i]
                    fluid_i = kind[i] == FLUID
                    own_i = own[i] != 0
                    m = 0
                    a0 = 0.0
                    a1 = 0.0
                    a2 = 0.0
                    a3 = 0.0
                    a4 = 0.0
                    a5 = 0.0
                    a6 = 0.0
                    for seg in range(2):
                        for j in range(i + 1 if seg == 0 else b1, e0 if seg == 0 else e1):
                            dx = xi - x[j]
                            dy = yi - y[j]
                            if dx * dx + dy * dy >= support2:
                                continue
                            if not fluid_i and kind[j] != FLUID:
                                continue
                            if not own_i and own[j] == 0:
                                continue
                            nb[m] = j
                            m += 1
                            if m == NB_CAP:
                                b0, b1_, b2, b3, b4, b5, b6 = _pair_sums_sym(
                                    i, nb, m, x, y, vx, vy, vvx, vvy, rho, inv_rho, p, mass,
                                    inv_mass, vol, fl, txx, txy, tyy, kind, params, flags, acc,
                                    spin)
                                a0 += b0
                                a1 += b1_
                                a2 += b2
                                a3 += b3
                                a4 += b4
                                a5 = max(a5, b5)
                                a6 += b6
                                m = 0
                    b0, b1_, b2, b3, b4, b5, b6 = _pair_sums_sym(
                        i, nb, m, x, y, vx, vy, vvx, vvy, rho, inv_rho, p, mass, inv_mass, vol, fl,
                        txx, txy, tyy, kind, params, flags, acc, spin)
                    acc[i, A_X] += a0 + b0
                    acc[i, A_Y] += a1 + b1_
                    acc[i, A_RHO] += a2 + b2
                    acc[i, A_GX] += a3 + b3
                    acc[i, A_GY] += a4 + b4
                    acc[i, A_VS] = max(acc[i, A_VS], max(a5, b5))
                    acc[i, A_SPIN] += a6 + b6
    for i in prange(n):
        sums = _ZERO_SUMS
        if own[i] != 0:
            sums = (acc[i, A_X], acc[i, A_Y], acc[i, A_RHO], acc[i, A_GX], acc[i, A_GY],
                    acc[i, A_VS], acc[i, A_SPIN])
        _store_rates(i, sums, ax, ay, drho, gcx, gcy, vsig, dspin, True)


def _make_fluid_rates(bits, general=None):
    """``general`` (default: fluid_rates_sym_general, the loop fluid_rates runs) compiled with
    ``bits`` for its flags: the terms of ``bits`` compiled in, every other term compiled out.

    The variant is the general kernel's code with the global _BITS bound to ``bits`` (numba
    freezes globals as constants). A closure would do the same but cannot make the > 30-argument
    call to _pair_sums (CPython passes those as *args). Its own qualname gives it its own index
    in numba's on-disk cache.
    """
    general = fluid_rates_sym_general if general is None else general
    py = general.py_func
    tag = "" if general is fluid_rates_sym_general else "_gather"
    fn = types.FunctionType(py.__code__, dict(py.__globals__, _BITS=bits), f"fluid_rates{tag}_{bits}",
                            py.__defaults__)
    fn.__qualname__ = fn.__name__
    fn.__doc__ = py.__doc__
    return njit(cache=True, parallel=True, fastmath=FASTMATH)(fn)


def fluid_rates(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
                params, flags, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig, spin=None, dspin=None):
    """Momentum and continuity rates of owned particles (see fluid_rates_general for what they
    are), from the variant compiled for the pair-loop bits of ``flags``."""
    bits = int(flags) & FLUID_RATES_BITS
    if bool(bits & SPIN_VISCOSITY) != (spin is not None and dspin is not None):
        raise ValueError("fluid_rates: spin and dspin are given exactly when SPIN_VISCOSITY is set")
    kernel = _fluid_rates_variants.get(bits)
    if kernel is None:
        kernel = _fluid_rates_variants[bits] = _make_fluid_rates(bits)
    if spin is None:
        kernel(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
               params, bits, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig)
    else:
        kernel(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
               params, bits, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig, spin, dspin)


# the kernel's source, for tests that rebuild it (tests/test_cuda_sim.py: without fastmath)
fluid_rates.py_func = fluid_rates_general.py_func


@njit(cache=True)
def body_sums(body, kind, own, fx, fy, x, y, cx, cy, nbody, body_kind, out):
    """Per-body sums of force and torque about (cx, cy): out[b] = (Fx, Fy, T).

    Serial on purpose: it is O(N_solid) and avoids a race between threads on one body.
    """
    for b in range(nbody):
        out[b, 0] = 0.0
        out[b, 1] = 0.0
        out[b, 2] = 0.0
    for i in range(body.shape[0]):
        if own[i] == 0 or kind[i] != body_kind:
            continue
        b = body[i]
        out[b, 0] += fx[i]
        out[b, 1] += fy[i]
        out[b, 2] += (x[i] - cx[b]) * fy[i] - (y[i] - cy[b]) * fx[i]


@njit(cache=True)
def max_abs(a):
    m = 0.0
    for i in range(a.shape[0]):
        v = abs(a[i])
        if v > m:
            m = v
    return m


@njit(cache=True, parallel=True)
def pair_moments(x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
                 params, flags, mxx, mxy, myx, myy):
    """Per owned grain or fluid row: its share of the moments of its pair forces (kernels/rows.py:
    moment_row, why there), [xx, xy, yx, yy] like the stresslet's r_a f_b; 0 on every other
    row. The grain rows' are the midpoint correction of the grain stresslet, the fluid rows'
    the fluid's own share of the volume-averaged stress."""
    lo_shao = (flags & LO_SHAO) != 0
    mixed = (flags & MIXED_VISCOSITY) != 0
    local = (flags & LOCAL_VISC_NORM) != 0 and params.shape[0] > N_PARAMS
    use_spin = (flags & SPIN_VISCOSITY) != 0
    pairwise = (flags & PAIRWISE_WALL) != 0
    for i in prange(x.shape[0]):
        _moment_row(i, x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell, start,
                    ncx, ncy, params, lo_shao, mixed, local, use_spin, pairwise, mxx, mxy, myx,
                    myy)


def empty_params():
    return np.zeros(N_PARAMS)
