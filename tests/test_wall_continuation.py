"""The pairwise no-slip continuation (sph.wall_continuation: pairwise; Morris et al. 1997).

A solid particle at depth d_s under its surface takes, for each fluid neighbour at height d_f
over it, the fluid's velocity relative to the surface continued linearly: v_s - (d_s/d_f)(v_f -
v_s). Checked here against what it must do exactly:

* the depths and normals it reads (geometry/surface.py): a disk's and a square's in closed form,
  an ellipse's against the nearest point of a dense sampling of its parametric curve;
* a steady linear shear between walls (plane Couette) is continued exactly, so one evaluation
  gives zero viscous force in every fluid layer (Adami's mirror does not: it reflects through
  the Shepard mean place, not the wall);
* the body-force channel in its exact steady state: the first fluid layer's viscous force is
  within 10 % of the body force (7.3 %; the mirror's: 83 % short), the second and third within
  2 % and 0.1 %;
* the pair forces between fluid and solid stay equal and opposite: a sheared cell with random
  velocities keeps its total momentum in one evaluation to round-off;
* the start-up channels through the real CLI: the mirror's errors, over twice the pairwise
  one's (tests/test_channel.py) at the end of the start-up;
* the device kernels (CUDA simulator) give the CPU's numbers with a grain and walls.
"""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from mpi4py import MPI

from hpc_sphdem.config import resolve_scene
from hpc_sphdem.geometry.shapes import Disk, Ellipse, Polygon
from hpc_sphdem.geometry.surface import shape_depth
from hpc_sphdem.particles import FLUID
from hpc_sphdem.simulation import Simulation


def _inside_points(shape, n, seed):
    rng = np.random.default_rng(seed)
    r = shape.bounding_radius()
    q = rng.uniform(-r, r, (4 * n, 2))
    return q[shape.contains(q)][:n]


def test_disk_depth_and_normal_are_exact():
    q = _inside_points(Disk(1.0), 400, 1)
    d, nx, ny, k = shape_depth(Disk(1.0), q, 0.01)
    r = np.hypot(q[:, 0], q[:, 1])
    np.testing.assert_array_equal(k, 1.0)
    np.testing.assert_allclose(d, 1.0 - r, rtol=0, atol=1e-15)
    np.testing.assert_allclose(nx, q[:, 0] / r, atol=1e-15)
    np.testing.assert_allclose(ny, q[:, 1] / r, atol=1e-15)


def test_square_depth_and_normal_are_exact():
    sq = Polygon(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]))
    q = _inside_points(sq, 400, 2)
    q = q[np.abs(np.abs(q[:, 0]) - np.abs(q[:, 1])) > 1e-3]  # off the diagonals (two nearest sides)
    d, nx, ny, k = shape_depth(sq, q, 0.01)
    np.testing.assert_array_equal(k, 0.0)  # a polygon's edges are straight
    ax = np.abs(q[:, 0]) > np.abs(q[:, 1])
    np.testing.assert_allclose(d, 1.0 - np.maximum(np.abs(q[:, 0]), np.abs(q[:, 1])), atol=1e-12)
    np.testing.assert_allclose(nx, np.where(ax, np.sign(q[:, 0]), 0.0), atol=1e-9)
    np.testing.assert_allclose(ny, np.where(ax, 0.0, np.sign(q[:, 1])), atol=1e-9)


def test_ellipse_depth_and_normal_match_the_nearest_point_of_the_curve():
    a, b = 2.0, 1.0
    el = Ellipse(a, b)
    q = _inside_points(el, 300, 3)
    d, nx, ny, kap = shape_depth(el, q, 0.005)
    t = np.linspace(0.0, 2.0 * np.pi, 200_000, endpoint=False)
    cx, cy = a * np.cos(t), b * np.sin(t)
    for k in range(len(q)):
        d2 = (cx - q[k, 0]) ** 2 + (cy - q[k, 1]) ** 2
        m = np.argmin(d2)
        assert d[k] == pytest.approx(np.sqrt(d2[m]), abs=2e-5)
        if d[k] > 0.05:  # the normal of the nearest point: the gradient of the implicit form
            gx, gy = cx[m] / a ** 2, cy[m] / b ** 2
            ang = np.degrees(np.arccos(np.clip((nx[k] * gx + ny[k] * gy) / np.hypot(gx, gy),
                                               -1.0, 1.0)))
            assert ang < 0.5
        # the curvature there: a b / (a^2 sin^2 t + b^2 cos^2 t)^(3/2)
        k_exact = a * b / (a ** 2 * np.sin(t[m]) ** 2 + b ** 2 * np.cos(t[m]) ** 2) ** 1.5
        assert kap[k] == pytest.approx(k_exact, rel=5e-3)


def _solver(scene, sets=None, continuation="pairwise", form="spin"):
    raw = {"scene": scene, "resolution": {"n": 20},
           "sph": {"viscosity": form, "wall_continuation": continuation,
                   "grain_continuation": continuation},
           "backend": {"threads": 1}, "output": {"progress_every_s": 0}}
    for k, v in (sets or {}).items():
        raw.setdefault(k, {}).update(v)
    return Simulation(resolve_scene(raw), None, MPI.COMM_SELF).solver


def _layers(solver, y0, rates, n):
    a = solver.p.a
    fluid = a["kind"] == FLUID
    height = np.round((a["y"][fluid] - y0) / solver.scene.dp - 0.5).astype(int)
    return np.array([rates.ax[fluid][height == k].mean() for k in range(n)])


@pytest.mark.parametrize("form", ["spin", "lo_shao", "central"])
def test_linear_shear_is_continued_exactly(form):
    """Plane Couette in its steady state u = U y / L: zero viscous force everywhere with the
    pairwise continuation (to round-off for the spin and Lo & Shao forms); the mirror leaves a
    force at the walls."""
    out = {}
    for cont in ("pairwise", "mirror"):
        s = _solver("couette", continuation=cont, form=form)
        a = s.p.a
        fluid = a["kind"] == FLUID
        dp = s.scene.dp
        y0 = a["y"][fluid].min() - 0.5 * dp
        gap = a["y"][fluid].max() + 0.5 * dp - y0
        U = float(s.wall_vel[:, 0].max())
        a["vx"][:] = np.where(fluid, U * (a["y"] - y0) / gap, a["vx"])
        a["vy"][:] = np.where(fluid, 0.0, a["vy"])
        a["spin"][:] = np.where(fluid, -0.5 * U / gap, 0.0)
        scale = s.phys.nu * U / dp ** 2  # one layer's viscous force if its shear were off by 1
        out[cont] = np.abs(_layers(s, y0, s.evaluate(0.0), 20)) / scale
    # the central form's local normalisation factors change next to the wall (sph.local_viscosity_
    # normalisation), so its pair weights are not even about the first rows: 4.7e-6 there
    assert out["pairwise"].max() < (1e-5 if form == "central" else 1e-9), out["pairwise"]
    assert out["mirror"].max() > 1e-3, out["mirror"]  # spin: 3.3e-3 in the first layer


def test_body_force_channel_layers():
    s = _solver("poiseuille")
    a = s.p.a
    fluid = a["kind"] == FLUID
    dp = s.scene.dp
    y0 = a["y"][fluid].min() - 0.5 * dp
    gap = a["y"][fluid].max() + 0.5 * dp - y0
    nu, g = s.phys.nu, float(s.phys.g[0])
    a["vx"][:] = np.where(fluid, g / (2 * nu) * (a["y"] - y0) * (gap - (a["y"] - y0)), 0.0)
    a["vy"][:] = 0.0
    a["spin"][:] = np.where(fluid, -0.25 * g / nu * (gap - 2.0 * (a["y"] - y0)), 0.0)
    layer = _layers(s, y0, s.evaluate(0.0), 5) / g
    # measured (2026-12-21): -0.927, -1.013, -1.0003, -1.0000, -1.0000
    assert abs(layer[0] + 1.0) < 0.10
    assert abs(layer[1] + 1.0) < 0.02
    assert np.abs(layer[2:] + 1.0).max() < 1e-3


def test_fluid_solid_pair_forces_are_opposite():
    """Random velocities in a cell with a free disk and two walls: in one evaluation the fluid's
    momentum rate and the solids' forces sum to zero (no body force, no backstop)."""
    s = _solver("shear_disk", sets={"resolution": {"n": 8}, "dem": {"enabled": False},
                                    "params": {"H_over_D": 3, "L_over_H": 1},
                                    "sph": {"wall_backstop": False, "grain_backstop": False}})
    a = s.p.a
    rng = np.random.default_rng(7)
    U = float(np.abs(s.wall_vel).max())
    fluid = a["kind"] == FLUID
    a["vx"][fluid] = U * rng.uniform(-1, 1, fluid.sum())
    a["vy"][fluid] = U * rng.uniform(-1, 1, fluid.sum())
    r = s.evaluate(0.0)
    fx = (a["mass"][fluid] * r.ax[fluid]).sum() + s.solid_fx[~fluid].sum()
    fy = (a["mass"][fluid] * r.ay[fluid]).sum() + s.solid_fy[~fluid].sum()
    scale = np.abs(a["mass"][fluid] * r.ax[fluid]).sum()
    assert abs(fx) < 1e-12 * scale and abs(fy) < 1e-12 * scale, (fx, fy, scale)


# the start-up channels through the real CLI (tests/test_channel.py's runs and errors) with the
# mirror, which the default pairwise continuation must beat at the end of the start-up (the
# default's own numbers: tests/test_channel.py): max |u - u_exact| / U in % at t = 0.225 s,
# measured 2026-12-21 (n = 20, spin form): mirror 0.362 / 1.112, pairwise 0.163 / 0.313
@pytest.mark.parametrize("scene, pairwise, mirror", [("couette", 0.163, 0.362),
                                                     ("poiseuille", 0.313, 1.112)])
def test_startup_channel_mirror_is_worse(scene, pairwise, mirror, tmp_path_factory):
    import test_channel as tc

    d = tmp_path_factory.mktemp(scene)
    (d / "scene.yaml").write_text(f"scene: {scene}\n")
    out = d / "out"
    r = tc.run_cli(["run", str(d / "scene.yaml"), "--out", str(out), "--set",
                    f"resolution.n={tc.N}", "--set", "output.progress_every_s=0", "--set",
                    "time.t_end=0.225", "--set", "output.snapshots=100", "--set",
                    "sph.wall_continuation=mirror"], env=tc.ENV, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    err = tc._errors(out / "run.h5", scene)[-1]
    assert err == pytest.approx(mirror, rel=0.05)
    assert err > 2.0 * pairwise


@pytest.mark.cuda
@pytest.mark.skipif(importlib.util.find_spec("numba_cuda") is None,
                    reason="numba-cuda is not installed (pip install .[cuda])")
def test_device_pairwise_matches_the_cpu(tmp_path):
    """A free disk between walls (shear_disk), spin form, pairwise: the device's depth and
    normal rows (kernels/cuda_resident.py: surface_rows_k) and pair body give the CPU's numbers."""
    import test_cuda_sim as tcs

    tcs.cpu_vs_cuda(tmp_path, "shear_disk",
                    ["resolution.n=6", "params.H_over_D=3", "params.L_over_H=1",
                     "sph.viscosity=spin", "sph.wall_continuation=pairwise",
                     "sph.grain_continuation=pairwise"], 1,
                    series=("ke", "tau_wall", "grain_vx", "grain_omega"), grains=True)
