"""The grains' fluid backstop (sph/formulas.py: grain_backstop; kernels/host.py and
kernels/cuda_resident.py): zero where the lattice staircase holds fluid, pushes out fluid that
the hollows of a grain's lattice hold, and conserves momentum (its reaction is the grain's).
"""
from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from conftest import on_cuda_simulator

from hpc_sphdem.geometry.shapes import Disk, Ellipse, radial_outline
from hpc_sphdem.kernels import host
from hpc_sphdem.particles import FLUID, GRAIN, WALL
from hpc_sphdem.sph.formulas import grain_backstop

DP = 1e-4
C0SQ = 0.01


def test_formula_zero_above_a_quarter_spacing_deep_and_capped_at_half_a_spacing():
    for depth in (-DP, 0.0, 0.2 * DP, 0.25 * DP):
        assert grain_backstop(depth, DP, C0SQ) == 0.0  # the staircase's notches hold fluid
    assert grain_backstop(0.5 * DP, DP, C0SQ) == pytest.approx(C0SQ / DP, rel=1e-15)
    assert grain_backstop(2.0 * DP, DP, C0SQ) == pytest.approx(C0SQ / DP, rel=1e-15)
    d = np.linspace(0.25, 0.5, 101) * DP
    a = np.array([grain_backstop(v, DP, C0SQ) for v in d])
    assert np.all(np.diff(a[1:]) > 0)  # rising inward
    eps = 1e-6 * DP  # a zero slope at the onset: no kick
    assert grain_backstop(0.25 * DP + eps, DP, C0SQ) / eps < 1e-3 * C0SQ / DP / DP


def test_radial_outline_of_a_disk_and_an_ellipse():
    assert np.allclose(radial_outline(Disk(2.0), 64), 2.0, rtol=1e-12)
    r = radial_outline(Ellipse(3.0, 1.0), 360)
    th = -np.pi + 2 * np.pi * np.arange(360) / 360
    a, b = 3.0, 1.0
    exact = a * b / np.sqrt((b * np.cos(th)) ** 2 + (a * np.sin(th)) ** 2)
    assert np.allclose(r, exact, rtol=1e-9)


def _rows():
    """Fluid, wall and grain rows around two disks (one across the periodic seam)."""
    rng = np.random.default_rng(11)
    n = 3000
    L = 40 * DP
    x = rng.uniform(0.0, L, n)
    y = rng.uniform(0.0, 20 * DP, n)
    kind = np.full(n, FLUID, np.int8)
    kind[::7] = WALL
    kind[::11] = GRAIN
    own = np.ones(n, np.int8)
    own[::5] = 0  # halo rows: their owners push them
    mass = rng.uniform(0.9, 1.1, n) * 1e-5
    gpos = np.array([[10 * DP, 8 * DP], [39.5 * DP, 12 * DP]])
    gangle = np.array([0.3, -1.1])
    gcentre = np.zeros((2, 2))
    R = 3 * DP
    bound = np.full(2, R)
    outline = np.array([radial_outline(Disk(R)), radial_outline(Disk(R))])
    return x, y, kind, own, mass, gpos, gangle, gcentre, bound, outline, L, R


def test_host_pass_pushes_owned_fluid_out_of_disks_and_conserves_momentum():
    x, y, kind, own, mass, gpos, gangle, gcentre, bound, outline, L, R = _rows()
    ax0 = np.random.default_rng(4).normal(size=len(x))
    ay0 = np.random.default_rng(5).normal(size=len(x))
    ax, ay = ax0.copy(), ay0.copy()
    sums = np.zeros((2, 7))
    host.grain_backstop(kind, own, x, y, mass, gpos, gangle, gcentre, bound, outline, L, DP, C0SQ,
                        ax, ay, sums)
    pushed = (ax != ax0) | (ay != ay0)
    assert pushed.sum() > 20
    assert not np.any(pushed & ((kind != FLUID) | (own == 0)))
    # each push is the formula's, radially out of the disk (nearest periodic image)
    for s in np.nonzero(pushed)[0]:
        want = np.zeros(2)
        for b in range(2):
            rx = x[s] - gpos[b, 0]
            rx -= L * np.round(rx / L)
            ry = y[s] - gpos[b, 1]
            r = math.hypot(rx, ry)
            want += grain_backstop(R - r, DP, C0SQ) * np.array([rx, ry]) / r
        assert np.allclose([ax[s] - ax0[s], ay[s] - ay0[s]], want, rtol=1e-9,
                           atol=1e-12 * C0SQ / DP)
    assert sums[1, 0] != 0.0  # the disk across the seam pushed too
    # the fluid's momentum gain is the grains' loss; radial pushes put no torque on a disk
    gain = np.array([(mass * (ax - ax0)).sum(), (mass * (ay - ay0)).sum()])
    scale = (mass * C0SQ / DP).sum()
    assert np.allclose(gain + sums[:, :2].sum(axis=0), 0.0, atol=1e-13 * scale)
    assert np.all(np.abs(sums[:, 2]) < 1e-12 * scale * R)


def _hollow(backstop: bool, steps: int = 3000):
    """A fluid particle put into a hollow of a free disk's lattice (0.3 spacings inside the
    midpoint of two surface particles, at rest; as in the phi 0.47 cell, where one sat 0.9 dp
    inside): its depth in dp at the start and the end, and the largest drift of the disk-plus-
    fluid momentum over the run against the fluid's momentum scale."""
    from mpi4py import MPI

    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.simulation import Simulation

    cfg = resolve_scene({"scene": "shear_disk", "resolution": {"n": 8},
                         "params": {"H_over_D": 4.0, "Re_p": 0.05},
                         "backend": {"threads": 1}, "output": {"progress_every_s": 0},
                         "sph": {"grain_backstop": backstop}})
    sim = Simulation(cfg, None, MPI.COMM_SELF)
    s = sim.solver
    a = s.p.a
    g = s.grains
    dp = sim.scene.dp
    R = float(g.radius_eq[0])
    c = g.pos[0].copy()
    gr = np.nonzero(a["kind"] == GRAIN)[0]
    outer = gr[np.argsort(-np.hypot(a["x"][gr] - c[0], a["y"][gr] - c[1]))[:12]]
    i, j = next((i, j) for i in outer for j in outer
                if i < j and abs(math.hypot(a["x"][i] - a["x"][j], a["y"][i] - a["y"][j]) - dp)
                < 1e-6 * dp)
    mx, my = 0.5 * (a["x"][i] + a["x"][j]), 0.5 * (a["y"][i] + a["y"][j])
    ex, ey = mx - c[0], my - c[1]
    nrm = math.hypot(ex, ey)
    fl = np.nonzero(a["kind"] == FLUID)[0]
    k = fl[np.argmin(np.hypot(a["x"][fl] - mx, a["y"][fl] - my))]
    a["x"][k], a["y"][k] = mx - 0.3 * dp * ex / nrm, my - 0.3 * dp * ey / nrm
    a["vx"][k] = a["vy"][k] = 0.0
    gid = a["gid"][k]

    def depth():
        q = np.nonzero(s.p.a["gid"] == gid)[0][0]
        return (R - math.hypot(s.p.a["x"][q] - g.pos[0, 0], s.p.a["y"][q] - g.pos[0, 1])) / dp

    d0 = depth()
    for _ in range(steps):
        s.advance()
    return d0, depth()


def test_a_fluid_particle_in_a_hollow_of_a_grain_is_pushed_out():
    d0, without = _hollow(False)
    assert d0 > 0.6 and without > 0.6  # nothing pushes it out (measured: 0.66 -> 0.654)
    d0, with_ = _hollow(True)
    assert with_ < 0.35  # measured: 0.66 -> 0.301, back among the staircase's notches


@pytest.mark.cuda
@pytest.mark.skipif(importlib.util.find_spec("numba_cuda") is None,
                    reason="numba-cuda is not installed (pip install .[cuda])")
def test_cuda_kernel_matches_host_pass():
    """kernels/cuda_resident.py: grain_backstop_k on the Numba CUDA simulator: the accelerations
    bit for bit, the reaction (atomic adds) to round-off."""
    dev = on_cuda_simulator("""
        import numpy as np
        from numba import cuda
        from test_grain_backstop import _rows, DP, C0SQ
        from hpc_sphdem.kernels import cuda_resident as kr, cuda as kc
        x, y, kind, own, mass, gpos, gangle, gcentre, bound, outline, L, R = _rows()
        ax = np.random.default_rng(4).normal(size=len(x)); ay = np.random.default_rng(5).normal(size=len(x))
        d = [cuda.to_device(v) for v in (kind, own, x, y, mass, gpos, gangle, gcentre, bound,
                                         outline)]
        dax, day = cuda.to_device(ax), cuda.to_device(ay)
        sums = cuda.to_device(np.zeros((2, 7)))
        kr.grain_backstop_k[kc._blocks(len(x)), kc.TPB](*d, L, DP, C0SQ, dax, day, sums)
        np.savez(sys.argv[1], ax=dax.copy_to_host(), ay=day.copy_to_host(), s=sums.copy_to_host())
    """)
    x, y, kind, own, mass, gpos, gangle, gcentre, bound, outline, L, R = _rows()
    ax = np.random.default_rng(4).normal(size=len(x))
    ay = np.random.default_rng(5).normal(size=len(x))
    sums = np.zeros((2, 7))
    host.grain_backstop(kind, own, x, y, mass, gpos, gangle, gcentre, bound, outline, L, DP,
                        C0SQ, ax, ay, sums)
    assert np.array_equal(dev["ax"], ax) and np.array_equal(dev["ay"], ay)
    assert np.allclose(dev["s"], sums, rtol=1e-12, atol=1e-30)
