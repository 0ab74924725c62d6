"""The plane walls' backstop (sph/formulas.py: wall_backstop): zero where a fluid layer sits,
stops fluid that would pass through a wall, and conserves momentum (its reaction is the wall's).
"""
from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from conftest import on_cuda_simulator

from hpc_sphdem.config import resolve_scene
from hpc_sphdem.kernels import host
from hpc_sphdem.particles import FLUID, GRAIN, WALL
from hpc_sphdem.sph.formulas import wall_backstop

DP = 1e-4
C0SQ = 0.01


def test_formula_zero_above_a_quarter_spacing_and_capped_at_the_plane():
    assert wall_backstop(0.5 * DP, DP, C0SQ) == 0.0  # an undisturbed row: half a spacing up
    assert wall_backstop(0.25 * DP, DP, C0SQ) == 0.0
    assert wall_backstop(0.0, DP, C0SQ) == pytest.approx(C0SQ / DP, rel=1e-15)
    assert wall_backstop(-3.0 * DP, DP, C0SQ) == pytest.approx(C0SQ / DP, rel=1e-15)
    s = np.linspace(0.0, 0.25 * DP, 101)
    a = np.array([wall_backstop(v, DP, C0SQ) for v in s])
    assert np.all(np.diff(a) < 0)  # strictly rising toward the plane
    # continuous with a zero slope at the onset: no kick to a particle that touches dp/4
    eps = 1e-6 * DP
    slope = (wall_backstop(0.25 * DP - eps, DP, C0SQ) - 0.0) / eps
    assert abs(slope) < 1e-3 * C0SQ / DP / DP


def _rows():
    rng = np.random.default_rng(3)
    n = 400
    x = rng.uniform(0.0, 40 * DP, n)
    y = rng.uniform(-0.5 * DP, 20.5 * DP, n)
    kind = np.full(n, FLUID, np.int8)
    kind[::7] = WALL
    kind[::11] = GRAIN
    own = np.ones(n, np.int8)
    own[::5] = 0  # halo rows: their owners push them
    mass = rng.uniform(0.9, 1.1, n) * 1e-5
    planes = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 20 * DP, 0.0, -1.0],
                       [0.0, 0.0, 1.0, 0.0]])  # bottom, top and a left wall at x = 0
    return x, y, kind, own, mass, planes


def test_host_pass_pushes_owned_fluid_only_and_conserves_momentum():
    x, y, kind, own, mass, planes = _rows()
    ax0 = np.random.default_rng(4).normal(size=len(x))
    ay0 = np.random.default_rng(5).normal(size=len(x))
    ax, ay = ax0.copy(), ay0.copy()
    reaction = np.zeros((3, 2))
    host.wall_backstop(kind, own, x, y, mass, planes, DP, C0SQ, ax, ay, reaction)
    pushed = (ax != ax0) | (ay != ay0)
    assert pushed.any()
    assert not np.any(pushed & ((kind != FLUID) | (own == 0)))
    for s in np.nonzero(pushed)[0]:
        want = [wall_backstop(y[s], DP, C0SQ), wall_backstop(20 * DP - y[s], DP, C0SQ),
                wall_backstop(x[s], DP, C0SQ)]
        assert ay[s] - ay0[s] == pytest.approx(want[0] - want[1], rel=1e-12, abs=1e-12 * C0SQ / DP)
        assert ax[s] - ax0[s] == pytest.approx(want[2], rel=1e-12, abs=1e-12 * C0SQ / DP)
    # the fluid's momentum gain is the walls' loss, to round-off
    gain = np.array([(mass * (ax - ax0)).sum(), (mass * (ay - ay0)).sum()])
    scale = (mass * C0SQ / DP).sum()
    assert np.allclose(gain + reaction.sum(axis=0), 0.0, atol=1e-13 * scale)
    assert reaction[2, 1] == 0.0 and reaction[0, 0] == 0.0  # each wall only along its normal


def _shot(backstop: bool) -> float:
    """A bottom-row fluid particle of a quiet, nearly inviscid channel sent at the wall at 0.3 c0
    (a local Mach 0.3: a splash or a squeezed film); the lowest height it reaches, in dp."""
    from hpc_sphdem.simulation import Simulation

    cfg = resolve_scene({"scene": "couette", "resolution": {"n": 20}, "fluid": {"nu": 1e-8},
                         "params": {"U": 1e-2}, "backend": {"threads": 1},
                         "sph": {"wall_backstop": backstop}})
    sim = Simulation(cfg)
    s = sim.solver
    a = s.p.a
    dp = sim.scene.dp
    fl = np.nonzero(a["kind"] == FLUID)[0]
    i = fl[np.argmin(a["y"][fl] + 1e-3 * np.abs(a["x"][fl] - a["x"][fl].mean()))]
    gid = a["gid"][i]
    a["vy"][i] = -0.3 * s.phys.c0
    lowest = math.inf
    for _ in range(150):
        s.advance()
        j = np.nonzero(s.p.a["gid"] == gid)[0][0]
        lowest = min(lowest, s.p.a["y"][j] / dp)
    return lowest


def test_a_particle_sent_at_the_wall_stays_in_the_fluid():
    without, with_ = _shot(False), _shot(True)
    assert without < -0.5  # the wall lattice alone lets it through (measured: -1.03 dp)
    assert with_ > 0.0  # the backstop turns it before the plane (measured: +0.057 dp)


@pytest.mark.cuda
@pytest.mark.skipif(importlib.util.find_spec("numba_cuda") is None,
                    reason="numba-cuda is not installed (pip install .[cuda])")
def test_cuda_kernel_matches_host_pass():
    """kernels/cuda_resident.py: wall_backstop_k on the Numba CUDA simulator: the accelerations
    bit for bit, the reaction (atomic adds) to round-off."""
    dev = on_cuda_simulator("""
        import numpy as np
        from numba import cuda
        from test_wall_backstop import _rows, DP, C0SQ
        from hpc_sphdem.kernels import cuda_resident as kr, cuda as kc
        x, y, kind, own, mass, planes = _rows()
        ax = np.random.default_rng(4).normal(size=len(x)); ay = np.random.default_rng(5).normal(size=len(x))
        d = [cuda.to_device(v) for v in (kind, own, x, y, mass, planes, ax, ay)]
        r = cuda.to_device(np.zeros((3, 2)))
        kr.wall_backstop_k[kc._blocks(len(x)), kc.TPB](d[0], d[1], d[2], d[3], d[4], d[5], DP, C0SQ,
                                                       d[6], d[7], r)
        np.savez(sys.argv[1], ax=d[6].copy_to_host(), ay=d[7].copy_to_host(), r=r.copy_to_host())
    """)
    x, y, kind, own, mass, planes = _rows()
    ax = np.random.default_rng(4).normal(size=len(x))
    ay = np.random.default_rng(5).normal(size=len(x))
    reaction = np.zeros((3, 2))
    host.wall_backstop(kind, own, x, y, mass, planes, DP, C0SQ, ax, ay, reaction)
    assert np.array_equal(dev["ax"], ax) and np.array_equal(dev["ay"], ay)
    assert np.allclose(dev["r"], reaction, rtol=1e-13, atol=0.0)
