"""The SPH building blocks, checked one by one against their definitions (shared/EQUATIONS.md):
the Wendland C2 kernel, the sign of its gradient, the Tait law and its inverse, the sign of the
delta-SPH term, and the central (angular-momentum-conserving) viscous term on two exact fields,
both as plain formulas and through the real prange pair loop (``kernels.cpu.fluid_rates_general``)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hpc_sphdem.kernels import cpu as k
from hpc_sphdem.solver import lattice_laplacian_norm
from hpc_sphdem.sph import formulas as fm

H_FACTOR = 1.7


# -- kernel --------------------------------------------------------------------------------------
def _lattice_offsets(h_factor, dp=1.0):
    n = int(math.ceil(2 * h_factor)) + 1
    i = np.arange(-n, n + 1, dtype=float) * dp
    X, Y = np.meshgrid(i, i)
    return X.ravel(), Y.ravel()


@pytest.mark.parametrize("dp", [1.0, 1e-3, 2.5e-5])
def test_wendland_lattice_sum_is_one_within_one_percent(dp):
    x, y = _lattice_offsets(H_FACTOR, dp)
    h = H_FACTOR * dp
    s = sum(fm.wendland_w(math.hypot(a, b), h) for a, b in zip(x, y)) * dp * dp
    assert abs(s - 1.0) < 0.01, s


@pytest.mark.parametrize("h", [1.0, 3.7e-5])
def test_wendland_integral_is_exactly_one(h):
    # int_0^2h W(r) 2 pi r dr by 64-point Gauss-Legendre: W r is a polynomial of degree 6 in r,
    # so the rule is exact to round-off
    xg, wg = np.polynomial.legendre.leggauss(64)
    r = h * (xg + 1.0)  # [-1, 1] -> [0, 2h]
    val = h * sum(w * fm.wendland_w(ri, h) * 2 * math.pi * ri for ri, w in zip(r, wg))
    assert val == pytest.approx(1.0, abs=1e-12)
    assert fm.wendland_w(2.0 * h, h) == 0.0 and fm.wendland_w(2.5 * h, h) == 0.0


def test_wendland_gradient_points_from_i_to_j_and_matches_dW_dr():
    h = 1.3e-4
    for q in np.linspace(0.01, 1.99, 41):
        r = q * h
        F = fm.wendland_f(r, h)
        # x_ij . grad_i W_ij = F r^2 < 0: the gradient points from i toward j
        assert F * r * r < 0.0
        # grad W = (dW/dr) x / r, so F = W'(r) / r (central difference)
        e = 1e-6 * h
        dW = (fm.wendland_w(r + e, h) - fm.wendland_w(r - e, h)) / (2 * e)
        assert F == pytest.approx(dW / r, rel=1e-6)
        # the hot-loop form with the constant folded in is the same number
        fk = -5.0 * fm.ALPHA_2D / h ** 4
        assert fm.wendland_f_q(q, fk) == pytest.approx(F, rel=1e-13)
    assert fm.wendland_f(2.0 * h, h) == 0.0


# -- equation of state ---------------------------------------------------------------------------
@pytest.mark.parametrize("ratio", [0.95, 0.999, 1.0, 1.001, 1.05, 1.2])
def test_tait_inverse(ratio):
    rho0, c0, gamma = 1000.0, 1.5, 7.0
    B = c0 * c0 * rho0 / gamma
    rho = ratio * rho0
    p = fm.tait_pressure(rho, rho0, B, gamma)
    assert math.copysign(1.0, p) == math.copysign(1.0, ratio - 1.0) or ratio == 1.0
    assert fm.tait_density(p, rho0, B, gamma) == pytest.approx(rho, rel=1e-14)
    # p ~ c0^2 (rho - rho0) for small compressions
    if abs(ratio - 1) < 2e-3:
        assert p == pytest.approx(c0 * c0 * (rho - rho0), rel=5e-3)


def test_tait_inverse_clips_strong_tension():
    rho0, B, gamma = 1000.0, 1.0e4, 7.0
    rho = fm.tait_density(-10 * B, rho0, B, gamma)
    assert rho == pytest.approx(rho0 * 1e-3 ** (1 / gamma)) and rho > 0


# -- delta-SPH -----------------------------------------------------------------------------------
def test_delta_sph_term_lowers_the_denser_particle():
    h, dp = 1.7e-4, 1e-4
    eta2 = 0.01 * h * h
    for r in (0.5 * dp, dp, 1.5 * dp, 3 * dp):
        f = fm.wendland_f(r, h)
        ratio = r * r / (r * r + eta2)
        up = fm.diffusion_term(dp * dp, +2.0, f, ratio, 0.1 * h * 1.0)   # rho_i > rho_j
        down = fm.diffusion_term(dp * dp, -2.0, f, ratio, 0.1 * h * 1.0)  # rho_i < rho_j
        assert up < 0.0 < down and up == -down


# -- the real kernel on a lattice patch ----------------------------------------------------------
def _rates(x, y, vx, vy, rho, flags, nu=1e-6, delta=0.1, lo_shao=False, h_factor=H_FACTOR, dp=1e-4,
           rho0=1000.0, c0=1.0):
    """Call the pair loop on an all-fluid, all-owned set; results in input order.

    The general kernel (terms from the runtime flags), not a compiled variant: these patches
    switch terms on and off freely, and each variant would cost a compilation in a cold cache
    for nothing the general kernel does not show (test_term_specialisation checks that every
    variant gives its rates)."""
    h = h_factor * dp
    n = len(x)
    prm = k.empty_params()
    prm[k.P_H] = h
    prm[k.P_NU] = nu * lattice_laplacian_norm(h_factor, "lo_shao" if lo_shao else "central")
    prm[k.P_NU_C] = nu * lattice_laplacian_norm(h_factor, "central")  # the central form's slot
    prm[k.P_ETA2] = 0.01 * h * h
    prm[k.P_RHO0] = rho0
    prm[k.P_C0] = c0
    prm[k.P_DELTA] = delta
    prm[k.P_BCOEFF] = c0 * c0 * rho0 / 7.0
    prm[k.P_GAMMA] = 7.0
    if lo_shao:
        flags |= k.LO_SHAO
    cs = 2.0 * h
    x0, y0 = x.min() - 1e-9 * cs, y.min() - 1e-9 * cs
    ncx, ncy = int((x.max() - x0) / cs) + 1, int((y.max() - y0) / cs) + 1
    cell = np.empty(n, np.int64)
    start = np.empty(ncx * ncy + 1, np.int64)
    perm = np.empty(n, np.int64)
    k.cell_sort(x, y, x0, y0, 1.0 / cs, ncx, ncy, cell, start, perm)
    mass = np.full(n, rho0 * dp * dp)
    p = prm[k.P_BCOEFF] * ((rho / rho0) ** 7 - 1.0)
    S = [a[perm] for a in (x, y, vx, vy, vx, vy, rho, p, mass, mass / rho)]
    kind = np.zeros(n, np.int8)
    own = np.ones(n, np.int8)
    out = [np.zeros(n) for _ in range(6)]
    z = np.zeros(1)
    k.fluid_rates_general(*S, kind, own, cell[perm], start, ncx, ncy, prm, flags, z, z, z, *out)
    res = [np.empty(n) for _ in range(6)]
    for r_, o in zip(res, out):
        r_[perm] = o
    return res  # ax, ay, drho, gcx, gcy, vsig


def _patch(m=21, dp=1e-4):
    i = (np.arange(m) - m // 2) * dp
    X, Y = np.meshgrid(i, i)
    x, y = X.ravel().copy(), Y.ravel().copy()
    interior = (np.abs(x) <= (m // 2 - 4) * dp + 1e-12) & (np.abs(y) <= (m // 2 - 4) * dp + 1e-12)
    return x, y, interior


def test_delta_sph_lowers_a_density_bump_in_the_real_kernel():
    x, y, interior = _patch()
    n = len(x)
    rho = np.full(n, 1000.0)
    centre = np.flatnonzero((x == 0) & (y == 0))[0]
    rho[centre] = 1001.0
    z = np.zeros(n)
    _, _, drho, *_ = _rates(x, y, z, z, rho, k.DENSITY_DIFFUSION)
    assert drho[centre] < 0.0
    ring = (np.hypot(x, y) > 0) & (np.hypot(x, y) < 2 * 1.7e-4)
    assert (drho[ring] > 0).all()
    # diffusion moves density, it creates none: sum_i V_i drho_i = 0 with V_i = m_i / rho_i
    vol = 1000.0 * 1e-8 / rho
    assert abs(np.sum(vol * drho)) < 1e-12 * np.sum(vol * np.abs(drho))
    # and without the term nothing happens at rest
    _, _, drho0, *_ = _rates(x, y, z, z, rho, 0)
    assert np.abs(drho0).max() == 0.0


def test_central_viscosity_exerts_no_force_in_rigid_rotation():
    x, y, interior = _patch()
    omega = 3.0
    vx, vy = -omega * y, omega * x
    rho = np.full(len(x), 1000.0)
    ax, ay, drho, *_ = _rates(x, y, vx, vy, rho, 0, nu=1e-2)
    # the size of a viscous acceleration for a non-rigid field of this speed: nu |v| / dp^2
    scale = 1e-2 * omega * np.abs(x).max() / 1e-8
    # every pair gives v_ij . x_ij = 0 exactly, so this holds for ALL particles, boundary included
    assert np.abs(ax).max() < 1e-12 * scale and np.abs(ay).max() < 1e-12 * scale
    # and a rigid rotation does not compress: continuity gives zero in the interior
    assert np.abs(drho[interior]).max() < 1e-9 * 1000.0 * omega


def test_lo_shao_viscosity_is_not_torque_free_on_a_rotating_patch():
    # the reason for the central form: Lo & Shao's pair force lies along v_ij, so the boundary
    # particles of a rotating patch feel a torque
    x, y, _ = _patch(11)
    omega = 3.0
    rho = np.full(len(x), 1000.0)
    ax, ay, *_ = _rates(x, y, -omega * y, omega * x, rho, 0, nu=1e-2, lo_shao=True)
    torque = np.sum(x * ay - y * ax)
    ax_c, ay_c, *_ = _rates(x, y, -omega * y, omega * x, rho, 0, nu=1e-2)
    assert abs(torque) > 1e6 * abs(np.sum(x * ay_c - y * ax_c)) + 1e-30


@pytest.mark.parametrize("lo_shao", [False, True])
def test_viscous_term_gives_the_laplacian_of_y_squared(lo_shao):
    # u = (y^2, 0): divergence free, laplacian (2, 0); with the lattice normalisation the
    # operator is exact for this quadratic field on the initial lattice
    x, y, interior = _patch()
    nu = 1e-6
    vx = y * y * 1e4  # m/s, O(1e-4) on the patch
    vy = np.zeros_like(x)
    rho = np.full(len(x), 1000.0)
    ax, ay, *_ = _rates(x, y, vx, vy, rho, 0, nu=nu, lo_shao=lo_shao)
    expect = 2.0 * nu * 1e4
    assert ax[interior] == pytest.approx(np.full(interior.sum(), expect), rel=1e-9)
    assert np.abs(ay[interior]).max() < 1e-9 * expect


def test_lattice_laplacian_norm_values():
    # central form: the continuum constant is xi = 2 (d + 2) = 8; Lo & Shao: 1. At h = 1.7 dp the
    # lattice sum moves Lo & Shao by 2 % and the central form by 9 % (8.71); both tend to the
    # continuum value times the eta^2 = 0.01 h^2 regulariser's ~1.5 % as h/dp grows
    c = lattice_laplacian_norm(1.7, "central")
    ls = lattice_laplacian_norm(1.7, "lo_shao")
    assert c == pytest.approx(8.712, abs=2e-3) and ls == pytest.approx(1.0199, abs=2e-4)
    cs = [lattice_laplacian_norm(hf, "central") for hf in (1.7, 2.0, 2.5, 3.0, 4.0)]
    assert all(a > b for a, b in zip(cs, cs[1:])) and 1.0 < cs[-1] / 8.0 < 1.02
    assert 1.0 < lattice_laplacian_norm(4.0, "lo_shao") < 1.02
