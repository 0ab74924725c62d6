"""Settling benchmarks (paper Sec. III B and III E): gravity/buoyancy/added mass of a settling
disk against potential flow, the DKT event definitions on the reference curves, and the CI
variants of `dkt` and `ellipse_settling` through the validation runner."""
from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from hpc_sphdem.config import apply_overrides, resolve_scene
from hpc_sphdem.simulation import Simulation
from hpc_sphdem.validation import dkt as dkt_bench
from hpc_sphdem.validation import runner


@pytest.mark.parametrize("mode", ["reduced", "hydrostatic"])
def test_released_disks_accelerate_as_buoyancy_and_added_mass_say(mode):
    """From rest, before viscosity matters (t << D^2/nu) and after the sound has crossed the disk
    (t >> D/c0), a disk in a still fluid accelerates at (rho_s - rho_f)/(rho_s + rho_f) g: its
    weight less the buoyancy, with the 2-D added mass rho_f V of a circular cylinder. 0.2 g at
    rho_s/rho_f = 1.5; a missing buoyancy gives 0.6 g, a missing added mass 0.33 g."""
    cfg = resolve_scene(apply_overrides({"scene": "dkt", "backend": {"threads": 1},
                                         "output": {"snapshots": 0, "timeseries_every": 2}},
                                        ["resolution.n=8", "params.y_lead=0.02", "params.y_trail=0.045",
                                         f"params.buoyancy={mode}", "time.t_end=0.005"]))
    sim = Simulation(cfg, None, MPI.COMM_SELF)
    assert sim.run() == 0
    g = sim.solver.grains
    a = -g.vel[:, 1] / sim.t / 9.81
    expect = 0.5 / 2.5
    # the channel walls (W = 8 D) raise the added mass by a few per cent, the boundary layer
    # (sqrt(nu t) = D/35) adds a little drag: both lower a
    assert np.all(np.abs(a - expect) < 0.1 * expect), a
    # the trailing disk sits D/250 off the centre line, carried there with its fluid: by t = 5 ms
    # its sideways speed is 1e-8 (reduced) / 1e-5 (hydrostatic) of its fall speed. Moved off the
    # lattice alone, as before, the lattice kicked it sideways at 2e-4 / 1.7e-2.
    assert np.all(np.abs(g.vel[:, 0]) < 2e-4 * np.abs(g.vel[:, 1])), g.vel


def test_event_definitions_on_a_synthetic_history():
    t = np.linspace(0.0, 1.0, 1001)
    D = 1.0
    yl = 10.0 - 2.0 * t
    # the trailing disk closes in linearly from 2 D to 1 D by t = 0.5, then overtakes
    yt = np.where(t < 0.5, yl + 2.0 - 2.0 * t, yl + 1.0 - 4.0 * (t - 0.5))
    x = np.zeros_like(t)
    ev = dkt_bench.events(t, x, yl, x, yt, -2.0 + 0 * t, np.gradient(yt, t), D)
    assert ev["t_draft"] == pytest.approx(0.1, abs=2e-3)      # distance 1.8 D
    assert ev["t_kiss"] == pytest.approx(0.475, abs=2e-3)     # distance 1.05 D
    assert ev["t_tumble"] == pytest.approx(0.75, abs=2e-3)    # yt < yl
    assert ev["height_at_tumble"] == pytest.approx(8.5, abs=1e-2)
    assert ev["v_peak_lead"] == pytest.approx(2.0)
    assert ev["v_peak_trail"] == pytest.approx(4.0, rel=1e-3)


@pytest.mark.skipif(dkt_bench.reference_dir() is None, reason="reference/dkt curves not in this checkout")
def test_event_definitions_reproduce_the_reference_figures():
    """The same definitions on Uhlmann's curves give the literature's 0.17 s / 0.28 s / 18.0 /
    19.3 cm/s (reference/dkt/README.md)."""
    ev, _ = dkt_bench.reference_events()
    assert ev["t_kiss"] == pytest.approx(0.17, abs=0.005)
    assert ev["t_tumble"] == pytest.approx(0.28, abs=0.005)
    assert ev["v_peak_lead"] == pytest.approx(18.0, abs=0.1)
    assert ev["v_peak_trail"] == pytest.approx(19.3, abs=0.1)
    assert ev["t_draft"] < ev["t_kiss"] < ev["t_tumble"]
    assert ev["height_at_tumble"] > 4 * 0.25  # cm: the swap happens mid-fall, not at the floor


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dkt", "ellipse_settling"])
def test_ci_variant(name, tmp_path):
    rows, runs = runner.run_benchmark(name, full=False, out=str(tmp_path), threads=1, quiet=True)
    assert rows and all(r.passed for r in rows), runner.table(rows)
    assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    del runs
    assert not math.isnan(rows[0].wall_s)


def test_trailing_disk_is_carried_off_the_centre_line_with_its_fluid():
    """The D/250 offset moves the trailing disk and the fluid within a kernel reach of it
    rigidly (its surroundings stay the lattice, mirror-symmetric about the disk's own axis), the
    fluid farther out along a divergence-free taper (every lattice cell keeps its area to second
    order in the offset), and leaves the fluid around the leading disk on the lattice."""
    from hpc_sphdem.particles import FLUID
    from hpc_sphdem.scenes import SCENES
    from hpc_sphdem.scenes.settling import carry_with_fluid

    cfg = resolve_scene(apply_overrides({"scene": "dkt"}, ["resolution.n=20"]))
    sc = SCENES["dkt"].build(cfg)
    dp, D, xc = sc.dp, sc.info["D"], cfg["params"]["x_centre"]
    lead, trail = sc.grains.pos[0], sc.grains.pos[1]
    assert trail[0] - lead[0] == pytest.approx(D / 250.0, rel=1e-9, abs=1e-15)
    fluid = next(b for b in sc.particles if np.all(b["kind"] == FLUID))
    x, y = fluid["x"], fluid["y"]

    def mirror_gap(centre, radius):
        near = np.hypot(x - centre[0], y - centre[1]) < radius
        xm, ym = 2.0 * centre[0] - x[near], y[near]
        return np.max(np.min(np.hypot(xm[:, None] - x[near][None, :], ym[:, None] - y[near][None, :]), axis=1))

    reach = 2.0 * cfg["sph"]["h_factor"] * dp
    assert mirror_gap(trail, sc.info["R"] + reach) < 1e-9 * dp
    assert mirror_gap(lead, sc.info["R"] + reach) < 1e-9 * dp
    assert lead[0] == pytest.approx(xc, abs=1e-12)

    # the taper as the solver sees it: the kernel sum (number density) of a moved lattice keeps
    # its value to second order in shift / (r_out - r_in) (6e-4 here); a sideways move of the
    # same fluid that is not divergence-free changes it at first order
    from hpc_sphdem.sph.formulas import wendland_w
    h = cfg["sph"]["h_factor"]
    shift, r_in, r_out = 0.08, 14.4, 25.6          # in dp: the D/20 scene's offset and taper
    X, Y = np.meshgrid(np.arange(-40.0, 41.0), np.arange(-40.0, 41.0))
    X, Y = X.ravel(), Y.ravel()
    parts = [{"x": X.copy(), "y": Y.copy()}, {"x": np.zeros(0), "body": np.zeros(0, int)}]
    carry_with_fluid(parts, 1, (0.0, 0.0), shift, r_in, r_out)
    ux_plain = shift * np.clip((r_out - np.hypot(X, Y)) / (r_out - r_in), 0.0, 1.0)

    def number_density_change(xs, ys):
        ring = np.flatnonzero((np.hypot(X, Y) > r_in - 4.0) & (np.hypot(X, Y) < r_out + 4.0))
        nd = np.array([sum(wendland_w(float(r), h) for r in np.hypot(xs - xs[i], ys - ys[i]) if r < 2 * h)
                       for i in ring])
        return np.max(np.abs(nd / sum(wendland_w(float(r), h) for r in np.hypot(X, Y) if r < 2 * h) - 1))

    carried = number_density_change(parts[0]["x"], parts[0]["y"])
    assert carried < 1e-3, carried
    assert number_density_change(X + ux_plain, Y) > 5 * carried
