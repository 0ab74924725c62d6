"""The spin viscous form (sph.viscosity: spin): one operator right for drag, spin and isotropy.

Each fluid particle carries a spin omega. The pair force is Lo & Shao's on the relative velocity
less the pair's mean spin, w_ij = v_ij - (omega_i + omega_j)/2 z x x_ij, at twice Lo & Shao's
coefficient, and the pair's orbital torque x_ij x F_ij is handed to the two spins. So:

* its lattice sums are second moments, isotropic on the square lattice (like Lo & Shao, unlike
  the central form's fourth moment): the Laplacian and the shear stress are exact at any angle;
* with the spins at half the vorticity the stress it carries is 2 mu E, symmetric (unlike Lo &
  Shao's mu grad v): no spurious torque on a grain;
* the forces are pairwise opposite and every torque goes to a spin: linear and angular
  momentum (orbital + spin) are kept to round-off.
The free disk's Omega* = 0.5 is tests/test_grains.py (the default form is the spin form).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from hpc_sphdem.kernels import cpu
from hpc_sphdem.solver import lattice_laplacian_norm
from hpc_sphdem.sph.formulas import (laminar_term, spin_relative_velocity, spin_torque_term,
                                     wendland_f)


def _lattice(h_factor):
    n = int(math.ceil(2 * h_factor)) + 1
    idx = np.arange(-n, n + 1, dtype=float)
    X, Y = np.meshgrid(idx, idx)
    x, y = X.ravel(), Y.ravel()
    r2 = x * x + y * y
    keep = (r2 > 0) & (r2 < 4 * h_factor ** 2)
    return x[keep], y[keep]


def _pair_coefficient(h_factor, x, y):
    """The spin form's laminar coefficient on a unit lattice (m = rho = 1, nu = 1)."""
    r2 = x * x + y * y
    nu_s = 2.0 * lattice_laplacian_norm(h_factor, "lo_shao")
    return np.array([laminar_term(1.0, nu_s, 1.0, 1.0, wendland_f(math.sqrt(q), h_factor),
                                  q / (q + 0.01 * h_factor ** 2)) for q in r2])


@pytest.mark.parametrize("h_factor", [1.5, 1.7, 2.0])
def test_laplacian_and_stress_are_exact_at_every_angle(h_factor):
    x, y = _lattice(h_factor)
    lt = _pair_coefficient(h_factor, x, y)
    dx, dy = -x, -y  # x_ij with i at the origin
    for deg in (0.0, 22.5, 45.0, 67.5):
        nx, ny = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        tx, ty = -ny, nx
        s = nx * x + ny * y
        # u = t s^2: divergence-free, Laplacian 2 t; spin = half its vorticity = s
        wx, wy = spin_relative_velocity(-tx * s * s, -ty * s * s, 0.0 + s, dx, dy)
        lap = np.sum(lt * (wx * tx + wy * ty)) / 2.0
        assert lap == pytest.approx(1.0, abs=1e-9), deg
        # simple shear u = (n . x) t, spins at half the vorticity (1/2): the pair virial
        # -1/2 sum x_ij (x) F_ij gives sigma_nt = sigma_tn = mu, and the spins feel no torque
        vx, vy = (nx * dx + ny * dy) * tx, (nx * dx + ny * dy) * ty
        wx, wy = spin_relative_velocity(vx, vy, 1.0, dx, dy)
        fx, fy = lt * wx, lt * wy
        s_nt = -0.5 * np.sum((nx * dx + ny * dy) * (fx * tx + fy * ty))
        s_tn = -0.5 * np.sum((tx * dx + ty * dy) * (fx * nx + fy * ny))
        assert s_nt == pytest.approx(1.0, abs=1e-9), deg
        assert s_tn == pytest.approx(1.0, abs=1e-9), deg
        torque = sum(spin_torque_term(a, b, c, d, e) for a, b, c, d, e in zip(lt, dx, dy, wx, wy))
        assert abs(torque) < 1e-12


def _cloud(rng, m=400, h=0.05):
    """Fluid, wall and grain rows, all owned, with random velocities and spins."""
    x = rng.uniform(0, 1, m)
    y = rng.uniform(0, 1, m)
    x[: m // 3] = rng.uniform(0.4, 0.5, m // 3)  # more than NB_CAP neighbours: chunked sums
    y[: m // 3] = rng.uniform(0.4, 0.5, m // 3)
    cs = 2 * h
    nc = int(1 / cs) + 1
    cell, perm = np.empty(m, np.int64), np.empty(m, np.int64)
    start = np.empty(nc * nc + 1, np.int64)
    cpu.cell_sort(x, y, 0.0, 0.0, 1 / cs, nc, nc, cell, start, perm)
    kind = rng.choice(np.array([0, 0, 0, 1, 2], np.int8), m)
    own = np.ones(m, np.int8)
    u = lambda s=1.0: s * rng.standard_normal(m)  # noqa: E731
    params = cpu.empty_params()
    params[:13] = (h, 1e-3, 0.01 * h * h, 1000.0, 10.0, 0.1, 0.0, 0.0, 1e4, 7.0, 1e-4, 1e-5, 8e-3)
    rho = 1000 + u()
    mass = 0.5 + 0.1 * np.abs(u())
    rows = [x, y, u(), u(), u(), u(), rho, u(10), mass, mass / rho, kind, own, cell]
    spin = u(5.0)
    return [r[perm] for r in rows] + [start, nc, nc, params], spin[perm]


def test_pair_loop_keeps_momentum_and_angular_momentum():
    rng = np.random.default_rng(3)
    args, spin = _cloud(rng)
    x, y, mass = args[0], args[1], args[8]
    d2 = (x[:, None] - x) ** 2 + (y[:, None] - y) ** 2
    assert ((d2 < 4 * 0.05 ** 2).sum(1) - 1).max() > cpu.NB_CAP
    # with delta-SPH (it moves density only): the variant the spin scenes run, not one of its own
    bits = cpu.SPIN_VISCOSITY | cpu.DENSITY_DIFFUSION
    z = np.zeros(1)
    n = len(x)
    out = [np.full(n, np.nan) for _ in range(7)]
    ref = [np.full(n, np.nan) for _ in range(7)]
    cpu.fluid_rates(*args, bits, z, z, z, *out[:6], spin, out[6])
    cpu.fluid_rates_general(*args, bits, z, z, z, *ref[:6], spin, ref[6])
    # the symmetric variant against the gather reference
    for r, o in zip(ref, out):
        assert np.abs(o - r).max() <= 1e-12 * np.abs(r).max()
    ax, ay, ds = out[0], out[1], out[6]
    # every row's force (solids: their SPH mass x acceleration) sums to zero, and with the spins'
    # torques (mass x rate) so does the angular momentum's rate
    fx, fy = mass * ax, mass * ay
    scale = np.abs(fx).max() * 1.0
    assert abs(fx.sum()) < 1e-12 * scale * n and abs(fy.sum()) < 1e-12 * scale * n
    orbital = np.sum(x * fy - y * fx)
    spins = np.sum(mass * ds)
    assert abs(orbital) > 1e-3 * scale  # the pair forces do turn the cloud
    assert abs(orbital + spins) < 1e-12 * scale * n


def _momenta(s):
    a = s.p.a
    fl = a["kind"] == 0
    m = a["mass"][fl]
    x, y, vx, vy = a["x"][fl], a["y"][fl], a["vx"][fl], a["vy"][fl]
    P = np.array([np.sum(m * vx), np.sum(m * vy)])
    L = np.sum(m * (x * vy - y * vx))
    if s.phys.spin:
        L += s.phys.spin_l2 * np.sum(m * a["spin"][fl])
    g = s.grains
    P += (g.mass[:, None] * g.vel).sum(0)
    L += np.sum(g.mass * (g.pos[:, 0] * g.vel[:, 1] - g.pos[:, 1] * g.vel[:, 0]) + g.inertia * g.omega)
    return P, L, np.abs(m * (x * vy - y * vx)).max()


def _closed_box_drift(viscosity, steps):
    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.simulation import Simulation

    cfg = resolve_scene({"scene": "periodic_box", "params": {"closed": True},
                         "sph": {"viscosity": viscosity}, "backend": {"threads": 1},
                         "output": {"progress_every_s": 0}})
    s = Simulation(cfg, None, MPI.COMM_SELF).solver
    assert not s.domain.periodic and s.grains.n == 3
    P0, L0, scale = _momenta(s)
    dP = dL = touched = 0.0
    for _ in range(steps):
        s.advance()
        P, L, _ = _momenta(s)
        dP = max(dP, float(np.abs(P - P0).max()))
        dL = max(dL, abs(L - L0))
        touched = max(touched, float(np.abs(s.grains.f_contact).max()))
    return dP / scale, dL / scale, touched


def test_closed_box_keeps_linear_and_angular_momentum():
    # an isolated patch of fluid with three free disks, random velocities and spins, walls
    # nowhere: measured 1e-14 of the largest particle's angular momentum over 300 steps, a grain
    # contact included; Lo & Shao loses 2.4 % of it (its force is not along x_ij)
    dP, dL, touched = _closed_box_drift("spin", 300)
    assert touched > 0.0, "no grain contact happened"
    assert dP < 1e-10 and dL < 1e-10
    _, dL_ls, _ = _closed_box_drift("lo_shao", 100)
    assert dL_ls > 1e-4
