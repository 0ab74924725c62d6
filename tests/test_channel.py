"""Validation of the fluid core against exact solutions, through the real CLI at a CI resolution.

* start-up Couette and Poiseuille flow (Morris, Fox & Zhu 1997; gap 1 mm, nu = 1e-6) against
  their series solutions at t = 0.0225, 0.045, 0.1125 and 0.225 s, n = 20 particles across the gap;
* steady Couette: the viscosity recovered from the wall shear stress timeseries ``tau_wall``;
* a closed hydrostatic tank: the fluid stays at rest and the bottom wall carries its weight.

Tolerances are the errors measured at n = 20 (h = 1.7 dp, each viscous form with the lattice
normalisation, the default pairwise continuation into the walls) plus ~25 %, see the tables
below; the run-to-run numbers are deterministic. The start-up flows are checked with the default
(spin) form and with the central form. With Adami's mirror instead (sph.wall_continuation:
mirror) the spin form's errors were 1.381 / 0.744 / 0.504 / 0.362 (Couette) and 0.383 / 0.513 /
0.909 / 1.112 % (Poiseuille), the central form's 0.403 / 0.345 / 0.254 / 0.193 and 0.220 /
0.152 / 0.079 / 0.193 % (docs/viscosity.md).
"""
from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from conftest import run_cli

from hpc_sphdem.io.hdf5 import read_snapshot
from hpc_sphdem.scenes.channel import couette_series, poiseuille_series

N = 20
# one thread: these runs have a few hundred particles, where a second thread only adds barriers
# (and on a loaded shared machine libgomp's spinning barriers cost 10x)
ENV = {"NUMBA_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
TIMES = (0.0225, 0.045, 0.1125, 0.225)
# max |u - u_exact| / U_ref in %, measured at n = 20 (U_ref: the plate speed, the centre-line
# speed), per viscous form
MEASURED = {("couette", "central"): (0.548, 0.275, 0.114, 0.062),
            ("poiseuille", "central"): (0.292, 0.304, 0.315, 0.341),
            ("couette", "spin"): (1.175, 0.599, 0.160, 0.163),
            ("poiseuille", "spin"): (0.292, 0.420, 0.577, 0.313)}
TOL = {("couette", "central"): (0.69, 0.35, 0.15, 0.08),
       ("poiseuille", "central"): (0.37, 0.38, 0.40, 0.43),
       ("couette", "spin"): (1.47, 0.75, 0.20, 0.21),
       ("poiseuille", "spin"): (0.37, 0.53, 0.73, 0.40)}


def _run(tmp_path_factory, scene, sets):
    d = tmp_path_factory.mktemp(scene)
    (d / "scene.yaml").write_text(f"scene: {scene}\n")
    out = d / "out"
    args = ["run", str(d / "scene.yaml"), "--out", str(out), "--set", f"resolution.n={N}",
            "--set", "output.progress_every_s=0"] + sum((["--set", s] for s in sets), [])
    r = run_cli(args, env=ENV, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / "run.h5"


@pytest.fixture(scope="module")
def couette_run(tmp_path_factory):
    # one run to t = 1 s serves the start-up comparison (a snapshot every 2.5 ms) and the steady
    # wall stress (the slowest mode decays as exp(-pi^2 nu t / L^2): 5e-5 left at t = 1 s)
    return _run(tmp_path_factory, "couette", ["time.t_end=1.0", "output.snapshots=400"])


@pytest.fixture(scope="module")
def poiseuille_run(tmp_path_factory):
    return _run(tmp_path_factory, "poiseuille", ["time.t_end=0.225", "output.snapshots=100"])


@pytest.fixture(scope="module")
def couette_central_run(tmp_path_factory):
    return _run(tmp_path_factory, "couette", ["time.t_end=0.225", "output.snapshots=100",
                                              "sph.viscosity=central"])


@pytest.fixture(scope="module")
def poiseuille_central_run(tmp_path_factory):
    return _run(tmp_path_factory, "poiseuille", ["time.t_end=0.225", "output.snapshots=100",
                                                 "sph.viscosity=central"])


def _errors(path, scene):
    with h5py.File(path, "r") as f:
        info = dict(f["info"].attrs)
        times = np.array([f["snapshots"][k].attrs["t"] for k in sorted(f["snapshots"])])
    L, nu = info["L"], info["nu"]
    assert info["dp"] == pytest.approx(L / N)
    errs = []
    for target in TIMES:
        idx = int(np.flatnonzero(times >= target * (1 - 1e-9))[0])
        s = read_snapshot(path, idx)
        assert s["t"] - target < 2e-3 * target + 5e-4  # the snapshot is the first step past target
        fl = s["kind"] == 0
        y, u, v = s["y"][fl], s["vx"][fl], s["vy"][fl]
        if scene == "couette":
            U = 1.25e-5
            exact = couette_series(s["t"], y, L, U, nu)
        else:
            U = info["u_max"]
            exact = poiseuille_series(s["t"], y, L, 1.0e-4, nu)
        errs.append(100.0 * np.abs(u - exact).max() / U)
        # the flow stays parallel
        assert np.abs(v).max() < 1e-4 * U
    return errs


@pytest.mark.parametrize("form", ["spin", "central"])
@pytest.mark.parametrize("scene", ["couette", "poiseuille"])
def test_startup_flow_matches_the_series_solution(scene, form, request):
    path = request.getfixturevalue(f"{scene}_run" if form == "spin" else f"{scene}_{form}_run")
    errs = _errors(path, scene)
    key = (scene, form)
    for t, e, tol, m in zip(TIMES, errs, TOL[key], MEASURED[key]):
        assert e < tol, f"{key} t={t}: max error {e:.3f} % of U (tolerance {tol} %, measured {m} %)"
    # and not suspiciously better than measured: a silently changed scheme shows up here too
    assert errs[-1] > 0.5 * MEASURED[key][-1]


def test_steady_couette_recovers_the_viscosity_from_the_wall_stress(couette_run):
    with h5py.File(couette_run, "r") as f:
        ts = f["timeseries"]
        t = ts["t"][...]
        tau = ts["tau_wall"][...]
        tau_b, tau_t = ts["tau_bottom"][...], ts["tau_top"][...]
        info = dict(f["info"].attrs)
        assert f["status"].attrs["state"] == "done"
    assert t[-1] > 0.99  # the last timeseries row (every 10 steps)
    gamma_dot = info["gamma_dot"]
    mu_exact = 1000.0 * info["nu"]
    tail = t > 0.8
    mu = tau[tail] / gamma_dot
    # measured at n = 20 (spin form): mu / mu_exact = 1.0062 (central 1.0036)
    assert mu.mean() == pytest.approx(mu_exact, rel=0.01)
    assert mu.std() < 1e-4 * mu_exact
    # each wall carries that stress (the fixed bottom is dragged along +x, the top held back);
    # measured: bottom 1.0033, top 1.0039 mu gamma_dot, the two within 1.5e-3 of each other
    for tw in (tau_b[tail], -tau_t[tail]):
        assert tw / gamma_dot == pytest.approx(np.full(tail.sum(), mu_exact), rel=0.01)
    assert np.abs(tau_b[tail] + tau_t[tail]).max() < 3e-3 * mu_exact * gamma_dot


def test_hydrostatic_tank_stays_at_rest_and_carries_its_weight(tmp_path_factory):
    path = _run(tmp_path_factory, "hydrostatic", ["time.t_end=1.0", "output.snapshots=2"])
    with h5py.File(path, "r") as f:
        ts = f["timeseries"]
        t = ts["t"][...]
        vmax = ts["v_max"][...]
        fb = ts["wall_fy_bottom"][...]
        info = dict(f["info"].attrs)
    g, H, W = info["g"], info["H"], info["W"]
    assert t[-1] > 0.99  # the last timeseries row (every 10 steps)
    # measured at n = 20: max over the run 2.8e-4 sqrt(gH) (the start), 9.5e-5 at t = 1 s
    assert vmax.max() < 1e-3 * math.sqrt(g * H)
    # the fluid pushes the bottom wall down with its weight: measured 1.013 rho0 g H at n = 20
    # (1.010 at n = 30; the compressed column is ~0.5 % heavier than rho0 H W)
    p_bottom = -fb[-1] / W
    assert p_bottom == pytest.approx(1000.0 * g * H, rel=0.02)
    assert -fb[t > 0.8].mean() / W == pytest.approx(1000.0 * g * H, rel=0.02)
