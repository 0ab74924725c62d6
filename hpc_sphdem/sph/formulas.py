"""SPH formulas as plain Python functions.

They use only scalars and the math module so that the very same source compiles for the CPU
(numba.njit, see hpc_sphdem.kernels.cpu) and for the GPU (numba.cuda.jit(device=True), see
hpc_sphdem.kernels.cuda). Signs follow shared/EQUATIONS.md: x_ij = x_i - x_j and
grad_i W_ij = F(r) x_ij with F < 0.
"""
import math

ALPHA_2D = 7.0 / (4.0 * math.pi)


def wendland_w(r, h):
    """Wendland C2 kernel in 2-D, alpha_D = 7 / (4 pi h^2), support 2h."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return ALPHA_2D / (h * h) * t * t * t * t * (2.0 * q + 1.0)


def wendland_f(r, h):
    """F(r) with grad_i W_ij = F(r) x_ij; F = -5 alpha_D (1 - q/2)^3 / h^2 <= 0."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return -5.0 * ALPHA_2D / (h * h) * t * t * t / (h * h)


def tait_pressure(rho, rho0, b_coeff, gamma):
    """Tait equation of state p = B [(rho/rho0)^gamma - 1], B = c0^2 rho0 / gamma."""
    return b_coeff * ((rho / rho0) ** gamma - 1.0)


def tait_density(p, rho0, b_coeff, gamma):
    """Inverse of the Tait law; clipped so that a strongly negative pressure keeps rho > 0."""
    arg = 1.0 + p / b_coeff
    if arg < 1e-3:
        arg = 1e-3
    return rho0 * arg ** (1.0 / gamma)


def wall_backstop(s, dp, c0sq):
    """Acceleration [m/s^2], along the wall's normal into the fluid, on a fluid particle at height
    s above a plane wall.

    Zero above a quarter spacing (a fluid row sits half a spacing above its wall, so an
    undisturbed or mildly compressed layer never feels it), rising as (1 - 4 s / dp)^2 to c0^2 / dp
    at the plane and held there beyond it. c0^2 / dp is the pressure acceleration of a density
    jump of rho0 over one spacing, far above the pull of a wall in tension. Why it exists: the
    Adami wall takes the fluid's pressure, so where the fluid next to it is in tension (a grain
    leaving the wall) wall and fluid attract, and the fixed wall lattice holds a fluid particle
    in the hollow between two wall particles (the tensile instability); it creeps through the
    wall at ~0.2 dp/s (the phi 0.47 cell at D/6, strain 6.4).
    """
    onset = 0.25 * dp
    if s >= onset:
        return 0.0
    t = 1.0 - max(s, 0.0) / onset
    return c0sq / dp * t * t


def grain_backstop(depth, dp, c0sq):
    """Acceleration [m/s^2], outward, on a fluid particle ``depth`` inside a grain's outline
    (measured along the ray from the outline's centre; negative outside).

    :func:`wall_backstop` about a plane half a spacing inside the outline: zero above a depth
    of dp/4, rising as (1 - 4 s / dp)^2 (s = dp/2 - depth) to c0^2 / dp at a depth of dp/2 and
    held deeper. Why there and not at the outline, as at a wall: a grain's particles fill the
    lattice points inside its outline, so its surface is a staircase whose notches hold
    legitimate fluid particles a fraction of a spacing inside the true outline (in the phi 0.47
    cell at strain 9, 80 of 1375 fluid particles, 7 deeper than 0.4 dp). Why it exists: a grain
    takes the fluid's pressure (Adami), so a grain in tension attracts fluid, and the hollows
    of its lattice hold a fluid particle that creeps inward (0.90 to 1.0 dp over 600 steps in
    the phi 0.47 cell at D/6, with no net force to push it back: docs/validation.md).
    """
    return wall_backstop(0.5 * dp - depth, dp, c0sq)


def wendland_f_q(q, fk):
    """F at q = r/h with the constant fk = -5 alpha_D / h^4 folded in (the hot-loop form)."""
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return fk * t * t * t


def pressure_term(volj, pi, pj, inv_rhoi, f):
    """Symmetric pressure term -m_j (p_i + p_j)/(rho_i rho_j) F with V_j = m_j / rho_j; times x_ij."""
    return -volj * (pi + pj) * inv_rhoi * f


def laminar_term(mj, nu, rhoi, rhoj, f, ratio):
    """Lo & Shao 4 nu m_j (x_ij . grad W)/((rho_i+rho_j)(r^2+eta^2)); ratio = r^2/(r^2+eta^2); times v_ij."""
    return 4.0 * nu * mj * f * ratio / (rhoi + rhoj)


def central_viscous_term(mj, nu_xi, rhoi, rhoj, f, inv_r2e, vdotx):
    """Angular-momentum-conserving laminar viscosity (Monaghan 2005 / Espanol & Revenga 2003).

    a_i += m_j 2 xi nu (v_ij . x_ij) F / ((rho_i + rho_j)(r^2 + eta^2)) x_ij, xi = 2 (d + 2) = 8 in
    2-D (nu_xi = xi nu). The pair force lies along x_ij, so it exerts no torque about the pair:
    a body turning rigidly with the fluid around it feels none, which the Lo & Shao form (force
    along v_ij) violates. Returns the factor multiplying x_ij.
    """
    return 2.0 * nu_xi * mj * vdotx * f * inv_r2e / (rhoi + rhoj)


def no_slip_velocity(vx_s, vy_s, svx, svy, sdx, sdy, sw, omega):
    """A solid particle's viscous (no-slip) velocity from the Shepard sums of the fluid around it
    (svx = sum W v_x, sdx = sum W (x_s - x_f), sw = sum W): Adami's 2 v_s - v~, corrected for a
    body turning at omega: v_e = v_s - u~, u~ = v~ - v_s - omega z x (x~ - x_s) the fluid's velocity
    relative to the body at its mean place x~. (Mirroring only u~'s part along the surface, so
    that the continued field stays divergence-free, cut the spin form's cylinder-array drag
    bias from +1.7 to +1.0 % but let fluid into the grains of the demo cells: the mirrored normal
    part is a viscous barrier; docs/viscosity.md.)
    """
    ux = svx / sw - vx_s - omega * sdy / sw
    uy = svy / sw - vy_s + omega * sdx / sw
    return vx_s - ux, vy_s - uy


def spin_relative_velocity(uvx, uvy, spin_sum, dx, dy):
    """v_ij minus the pair's mean spin turning x_ij: v_ij - (omega_i + omega_j)/2 z x x_ij.

    The spin form's relative velocity (particle spin, after Mueller, Fedosov & Karniadakis 2015):
    zero for a rigid rotation whatever the lattice, so the pair force sees only the strain, and
    the stress it carries is 2 mu E (symmetric) once the spins follow half the vorticity.
    """
    return uvx + 0.5 * spin_sum * dy, uvy - 0.5 * spin_sum * dx


def spin_torque_term(lt, dx, dy, wx, wy):
    """i's spin rate (per unit moment of inertia over mass) from the pair force m_i lt w:
    -1/2 x_ij x (lt w). j gets the same with its own lt, so the pair's orbital torque
    x_ij x F_ij goes to the two spins in full: total angular momentum is kept exactly."""
    return -0.5 * lt * (dx * wy - dy * wx)


def diffusion_term(volj, drho, f, ratio, delta_h_c0):
    """delta-SPH (Molteni & Colagrossi) 2 delta h c0 V_j drho (x_ij.grad W)/(r^2+eta^2) times r^2.

    drho = rho_i - rho_j (minus its hydrostatic part); the term lowers rho_i where rho_i > rho_j.
    """
    return 2.0 * delta_h_c0 * volj * drho * f * ratio


def position_divergence_term(volj, f, r2):
    """Share of j in div r_i = -sum_j V_j x_ij . grad_i W_ij = -sum_j V_j F r^2.

    About 2 inside a 2-D fluid with a full kernel, about 1 on a flat free surface and less on a
    splash: the usual free-surface marker (Lind et al. 2012 use div r < 1.5 in 2-D).
    """
    return -volj * f * r2


def shear_moment_term(volj, f, dx, dy, inv_r2e):
    """Share of j in M_i = -sum_j V_j x^2 y^2 F / (r^2 + eta^2) (x, y of x_ij).

    M_i is the lattice sum that sets the central viscous term's shear stress for a flow u(y) at
    particle i; S0 / M_i (S0 its value on the initial square lattice) is that particle's local
    normalisation, which follows the sum as particle rows slide over each other.
    """
    return -volj * dx * dx * dy * dy * f * inv_r2e


def sps_strain_norm(sxx, sxy, syy):
    """|S| = sqrt(2 S:S) of a 2-D symmetric strain-rate tensor."""
    return math.sqrt(2.0 * (sxx * sxx + 2.0 * sxy * sxy + syy * syy))


def sps_stress(sxx, sxy, syy, rho, cs_dp2, ci_dp2):
    """SPS (Smagorinsky) stress tau = rho [2 nu_t S - 2/3 k I - 2/3 C_I Delta^2 |S|^2 I].

    nu_t = (C_s Delta)^2 |S|, k = nu_t |S| (Dalrymple & Rogers). Returns tau_xx, tau_xy, tau_yy.
    """
    # formulas call no other formula: each compiles alone for the CPU and for CUDA
    s = math.sqrt(2.0 * (sxx * sxx + 2.0 * sxy * sxy + syy * syy))
    nut = cs_dp2 * s
    div = sxx + syy
    iso = (2.0 / 3.0) * (nut * div) + (2.0 / 3.0) * ci_dp2 * s * s
    return (rho * (2.0 * nut * sxx - iso), rho * (2.0 * nut * sxy), rho * (2.0 * nut * syy - iso))
