"""The fluid pair body, written once: what one end of a pair gets from the other.

:func:`pair_momentum` and :func:`pair_continuity` are plain Python over scalars and tuples of
scalars; they call the formulas of :mod:`hpc_sphdem.sph.formulas` by bare name. Every loop that
sums fluid pairs calls them: the CPU's gather and symmetric (half-shell) loops in kernels/cpu.py
(the symmetric one takes the other end's momentum share from the pair's antisymmetry and calls
pair_continuity with the ends swapped), the CUDA float64 and float32 kernels in kernels/cuda.py,
and the pair-force moments (kernels/rows.py: moment_row). Each compiles it
against its own builds of the formulas (:func:`rebind`): ``njit(inline="always")`` on the CPU, ``cuda.jit(device=True)`` on
the GPU. So a new term, or a new viscous form, is written here once. The loops only load the
two particles' fields into tuples (each in its own way: float32 loads are widened, solids take
their extrapolated velocity) and add the shares up in their own order.

Arguments (x_ij = x_i - x_j, F the kernel's F(r): grad_i W_ij = F x_ij):

* ``terms``: the active terms as booleans (use_diff, use_hydro, use_sps, use_shift, lo_shao,
  mixed, local, use_spin, pairwise); constants in a compiled variant, so the terms that are off
  fold away.
* ``consts``: (nu, nu_c, h, delta h c0, gx, gy, 1/c0^2) of the run.
* ``geom``: (dx, dy, r^2, F, 1/(r^2 + eta^2)) of the pair, shared by both ends.
* ``me``, ``other``: the two particles, each (m, V, rho, 1/rho, rho_d, p, vvx, vvy, vx, vy,
  fluid 1/0, grain 1/0, c, spin, txx, txy, tyy, wd, wnx, wny, wk): mass, volume, density, its
  inverse, the density that differences are taken of (rho, or rho - rho0 in float32), pressure,
  the viscous velocity (the fluid's own or a solid's no-slip one), the velocity itself
  (continuity), the kind flags, the central form's local normalisation factor, the spin (spin
  form), the SPS stress, and a solid's depth under its surface with the surface's outward unit
  normal and signed curvature there (the pairwise continuation; 0 on fluid rows and where the
  mirror is kept).

They return me's accelerations without gravity, the pair's |h v_ij . x_ij / (r^2 + eta^2)|
(its contribution to the sound/viscous dt limit, a max not a sum), the spin form's spin rate
times the spin inertia over the mass; and the density rate and the shifting concentration
gradient.
"""
import math
import types

from hpc_sphdem.sph.formulas import (central_viscous_term, diffusion_term,  # noqa: F401
                                     laminar_term, pressure_term, spin_relative_velocity,
                                     spin_torque_term)

FORMULAS = ("central_viscous_term", "diffusion_term", "laminar_term", "pressure_term",
            "spin_relative_velocity", "spin_torque_term")
# the pairwise continuation's largest depth ratio d_s / d_f, a guard for a fluid particle that
# has come much closer to the surface than the lattice spacing (the backstops keep it >= dp/4
# from a wall or a grain outline). On the lattice the ratio reaches 5 (the first fluid layer at
# dp/2 meets solids 2.5 dp deep at h = 1.7 dp), which the cap must pass for a linear profile to
# be continued exactly; a cap of 1.5 (Morris et al. 1997) leaves a step in the first fluid
# layer of a channel (docs/viscosity.md)
WALL_RATIO_MAX = 8.0
BODIES = ("pair_momentum", "pair_continuity")


def pair_momentum(terms, consts, geom, me, other):
    """me's (ax, ay, vsig, spin rate) from the pair (other's is -m_me/m_other times the
    accelerations and m_me/m_other times the spin rate: every term is m_other times a symmetric
    factor, so the pair's forces are opposite and its torque goes to the two spins)."""
    use_diff, use_hydro, use_sps, use_shift, lo_shao, mixed, local, use_spin, pairwise = terms
    nu, nu_c, h, delta_h_c0, gx, gy, inv_c02 = consts
    dx, dy, r2, f, inv_r2e = geom
    (m_i, vol_i, rho_i, inv_rho_i, rhod_i, p_i, vvx_i, vvy_i, vx_i, vy_i, fl_i, grain_i, c_i,
     spin_i, txx_i, txy_i, tyy_i, wd_i, wnx_i, wny_i, wk_i) = me
    (m_j, vol_j, rho_j, inv_rho_j, rhod_j, p_j, vvx_j, vvy_j, vx_j, vy_j, fl_j, grain_j, c_j,
     spin_j, txx_j, txy_j, tyy_j, wd_j, wnx_j, wny_j, wk_j) = other
    uvx = vvx_i - vvx_j
    uvy = vvy_i - vvy_j
    if pairwise and fl_i != fl_j:
        # Morris et al. (1997): the fluid end's velocity relative to the solid's, continued
        # linearly through the surface to the solid's depth: v_s - (d_s / d_f)(v_f - v_s), both
        # depths taken from the surface's tangent at the point nearest the fluid particle
        if fl_i == 1.0:
            d_s, nx, ny, kap = wd_j, wnx_j, wny_j, wk_j
            rx, ry = dx, dy  # x_fluid - x_solid
        else:
            d_s, nx, ny, kap = wd_i, wnx_i, wny_i, wk_i
            rx, ry = -dx, -dy
        if d_s > 0.0:  # 0: this solid keeps the mirror
            d_f = rx * nx + ry * ny - d_s  # a plane surface
            if kap != 0.0:
                # curved: the osculating circle at the solid's nearest surface point (centre
                # c = x_s + (d_s - rho) n), read where the fluid particle is (q = x_f - c);
                # exact for a disk
                rho = 1.0 / kap
                qx = rx - (d_s - rho) * nx
                qy = ry - (d_s - rho) * ny
                ql = math.sqrt(qx * qx + qy * qy)
                if ql > 0.0:
                    cq = (qx * nx + qy * ny) / ql
                    if rho > 0.0:
                        d_f = ql - rho
                        d_s = rho - (rho - d_s) * cq
                    else:  # concave: the fluid inside the circle
                        d_f = -rho - ql
                        d_s = max(rho - (d_s - rho) * cq, 0.0)
            ratio = d_s / d_f if d_f * WALL_RATIO_MAX > d_s else WALL_RATIO_MAX
            uvx = (1.0 + ratio) * (vx_i - vx_j)
            uvy = (1.0 + ratio) * (vy_i - vy_j)
    vdx = uvx * dx + uvy * dy
    pt = pressure_term(vol_j, p_i, p_j, inv_rho_i, f)
    sr = 0.0
    if use_spin:
        lt = laminar_term(m_j, nu, rho_i, rho_j, f, r2 * inv_r2e)
        wx, wy = spin_relative_velocity(uvx, uvy, spin_i + spin_j, dx, dy)
        ax = pt * dx + lt * wx
        ay = pt * dy + lt * wy
        sr = spin_torque_term(lt, dx, dy, wx, wy)
    elif lo_shao or (mixed and grain_i == 0.0 and grain_j == 0.0):
        lt = laminar_term(m_j, nu, rho_i, rho_j, f, r2 * inv_r2e)
        ax = pt * dx + lt * uvx
        ay = pt * dy + lt * uvy
    else:
        nu_p = nu_c
        if local:
            nu_p = nu_c * 0.5 * (c_i + c_j)
        ct = central_viscous_term(m_j, nu_p, rho_i, rho_j, f, inv_r2e, vdx)
        ax = (pt + ct) * dx
        ay = (pt + ct) * dy
    if use_sps:  # between fluid rows only
        ff = fl_i * fl_j
        ri2 = inv_rho_i * inv_rho_i
        rj2 = inv_rho_j * inv_rho_j
        sxx = txx_i * ri2 + txx_j * rj2
        sxy = txy_i * ri2 + txy_j * rj2
        syy = tyy_i * ri2 + tyy_j * rj2
        ax += ff * m_j * (sxx * dx + sxy * dy) * f
        ay += ff * m_j * (sxy * dx + syy * dy) * f
    return ax, ay, abs(h * vdx * inv_r2e), sr


def pair_continuity(terms, consts, geom, me, other):
    """me's (drho, gcx, gcy) from the pair: continuity (with a solid's own velocity, not its
    mirrored one; unused for solid rows), delta-SPH between fluid rows, shifting's gradient."""
    use_diff, use_hydro, use_sps, use_shift, lo_shao, mixed, local, use_spin, pairwise = terms
    nu, nu_c, h, delta_h_c0, gx, gy, inv_c02 = consts
    dx, dy, r2, f, inv_r2e = geom
    (m_i, vol_i, rho_i, inv_rho_i, rhod_i, p_i, vvx_i, vvy_i, vx_i, vy_i, fl_i, grain_i, c_i,
     spin_i, txx_i, txy_i, tyy_i, wd_i, wnx_i, wny_i, wk_i) = me
    (m_j, vol_j, rho_j, inv_rho_j, rhod_j, p_j, vvx_j, vvy_j, vx_j, vy_j, fl_j, grain_j, c_j,
     spin_j, txx_j, txy_j, tyy_j, wd_j, wnx_j, wny_j, wk_j) = other
    dr = m_j * ((vx_i - vx_j) * dx + (vy_i - vy_j) * dy) * f
    if use_diff:
        drr = rhod_i - rhod_j
        if use_hydro:
            drr -= (gx * dx + gy * dy) * rho_i * inv_c02
        dr += fl_i * fl_j * diffusion_term(vol_j, drr, f, r2 * inv_r2e, delta_h_c0)
    gcx = 0.0
    gcy = 0.0
    if use_shift:
        gcx = vol_j * f * dx
        gcy = vol_j * f * dy
    return dr, gcx, gcy


def rebind(fn, **builds):
    """The same code with other builds of the formulas (CPU or device ones) as its globals."""
    g = dict(fn.__globals__)
    g.update(builds)
    return types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
