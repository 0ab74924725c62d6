"""couette_suspension diagnostics (paper Sec. IV): mu_r from the walls and from Eq. 20, the stress
split, profiles, g(r, theta) and Omega*."""
import math
import os
import sys

import h5py
import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))


def _run(cli, tmp_path, sets, name="susp"):
    scene = tmp_path / f"{name}.yaml"
    scene.write_text("scene: couette_suspension\n")
    out = tmp_path / name
    args = ["run", str(scene), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    r = cli(args, timeout=1800)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / "run.h5"


def test_pure_fluid_gives_mu_r_one_from_wall_and_bulk(cli, tmp_path):
    path = _run(cli, tmp_path, ["params.phi=0", "params.Re_p=1.0", "params.L_over_R=12",
                                "params.H_over_R=12", "resolution.n=6", "params.strain_end=2.0",
                                "params.steady_detect=false", "output.timeseries_every=10"])
    with h5py.File(path) as f:
        s = dict(f["diagnostics/summary"].attrs)
        ts = f["timeseries"]
        parts = ts["stress_fluid"][...] + ts["stress_hydro"][...] + ts["stress_contact"][...] + \
            ts["stress_reynolds_grain"][...] + ts["stress_reynolds_fluid"][...]
        np.testing.assert_allclose(ts["mu_r_bulk"][...], parts, rtol=0, atol=1e-12)
    # the bulk is the fluid's own pair virial here (no grains): the discrete fluid's viscous
    # stress, 1 within 1 %, and the wall's to 1 % (measured: 0.998 against 1.005 with the spin
    # form, whose walls also take the pairs' spin couples; the central form 0.3 % apart)
    assert abs(s["mu_r_bulk_mean"] - 1.0) < 0.01, s
    assert abs(s["stress_fluid_mean"] - s["mu_r_bulk_mean"]) < 1e-4, s  # + the Reynolds stress
    assert abs(s["mu_r_bulk_mean"] - s["mu_r_wall_mean"]) < 0.01, s
    # The wall stress is the fluid's discrete viscous stress, measured over strain 1-2 while the
    # particle rows slide over each other: 1.0054 with the spin form (the default), 1.0026 with
    # the local (per-particle) normalisation of the central form; 1.024 with the initial-lattice normalisation alone (sph.
    # local_viscosity_normalisation=false), whose lattice sum drifts with the row offset (below)
    assert abs(s["mu_r_wall_mean"] - 1.0) < 0.01, s


def _sheared_lattice_sum(form, offset, h=1.7):
    """Shear-stress lattice sum of a laminar form on a square lattice (dp = 1) whose rows are
    shifted by offset * (row index): the rows of a uniformly sheared fluid after a strain offset."""
    from hpc_sphdem.sph.formulas import wendland_f

    eta2 = 0.01 * h * h
    tot = 0.0
    for n in range(-4, 5):
        for m in range(-12, 13):
            x, y = m + n * offset, float(n)
            r2 = x * x + y * y
            if r2 == 0.0 or r2 >= 4 * h * h:
                continue
            f = wendland_f(math.sqrt(r2), h)
            # central: (v.x) x F / (r^2 + eta^2) with v = y e_x; Lo & Shao: F r^2/(r^2 + eta^2) v
            tot -= (x * x * y * y if form == "central" else y * y * r2) * f / (r2 + eta2)
    return tot


def _kernel_shear_moment(offset, h=1.7):
    """M of the centre particle of a sheared lattice patch, from kernels.cpu.shear_moment."""
    from hpc_sphdem.kernels import cpu

    n = 7
    J, I = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
    x = (I + J * offset).ravel().astype(float)
    y = J.ravel().astype(float)
    cs = 2.0 * h
    x0, y0 = x.min() - 1e-9, y.min() - 1e-9
    ncx, ncy = int((x.max() - x0) / cs) + 1, int((y.max() - y0) / cs) + 1
    nt = len(x)
    cell, start, perm = np.empty(nt, np.int64), np.empty(ncx * ncy + 1, np.int64), np.empty(nt, np.int64)
    cpu.cell_sort(x, y, x0, y0, 1.0 / cs, ncx, ncy, cell, start, perm)
    prm = cpu.empty_params()
    prm[cpu.P_H], prm[cpu.P_ETA2] = h, 0.01 * h * h
    own = np.ones(nt, np.int8)
    out = np.empty(nt)
    cpu.shear_moment(x[perm], y[perm], np.ones(nt), own, cell[perm], start, ncx, ncy, prm, out)
    centre = int(np.flatnonzero((x[perm] == 0.0) & (y[perm] == 0.0))[0])
    return out[centre]


def test_local_viscosity_normalisation_follows_the_row_offset():
    # The central form's shear stress is a lattice sum that carries the cos(4 theta) harmonic a
    # square lattice aliases: +4.4 % at half a spacing (Lo & Shao's sum moves by < 0.1 %, but that
    # form over-spins a free grain). The solver divides each pair by its rows' M / S0 (M from
    # kernels.cpu.shear_moment): the kernel's M must be that lattice sum at every offset.
    from hpc_sphdem.solver import lattice_laplacian_norm

    offsets = np.linspace(0.0, 0.5, 6)
    ce = np.array([_sheared_lattice_sum("central", d) for d in offsets])
    ls = np.array([_sheared_lattice_sum("lo_shao", d) for d in offsets])
    assert ce[-1] / ce[0] - 1.0 > 0.04 and np.abs(ls / ls[0] - 1.0).max() < 1e-3
    km = np.array([_kernel_shear_moment(d) for d in offsets])
    np.testing.assert_allclose(km, ce, rtol=1e-12)
    # on the initial lattice it is the sum the global normalisation divides out
    assert km[0] == pytest.approx(2.0 / lattice_laplacian_norm(1.7, "central"), rel=1e-12)


@pytest.mark.slow
def test_quarter_filled_cell_wall_and_bulk_agree(cli, tmp_path):
    # CI-size cell: 16R x 12R, D/6; averages over the second half of 12 strain units (the first
    # strain units are a transient: the wall mu_r rises from 1.32 over strain 0-1 to ~1.9)
    path = _run(cli, tmp_path, ["params.phi=0.25", "params.Re_p=4.5", "params.L_over_R=16",
                                "params.H_over_R=12", "resolution.n=6", "params.strain_end=12",
                                "params.steady_detect=false", "output.snapshots=1"])
    with h5py.File(path) as f:
        s = dict(f["diagnostics/summary"].attrs)
        ts = f["timeseries"]
        total = ts["stress_fluid"][...] + ts["stress_hydro"][...] + ts["stress_contact"][...] + \
            ts["stress_reynolds_grain"][...] + ts["stress_reynolds_fluid"][...]
        # the contributions add up to the bulk total exactly
        np.testing.assert_allclose(ts["mu_r_bulk"][...], total, rtol=0, atol=1e-12)
        phi = f["diagnostics/profiles/phi"][...]
        z = f["diagnostics/profiles/z"][...]
        assert len(phi) == len(z) == 250
        # the concentration profile integrates to the grains' outline area over L H (15 pi R^2 /
        # 16R x 12R = 0.2454; phi_realised, 0.2407, counts the grains' particle staircase instead)
        phi_outline = s["n_grains"] * math.pi / (16 * 12)
        assert abs(phi.mean() - phi_outline) < 1e-3 * phi_outline, (phi.mean(), s)
        g = f["diagnostics/pair/g"][...]
        assert np.isfinite(g).all() and g.mean() > 0
        assert f["diagnostics/pair/g_r_theta"].shape == (21, 36)
        assert np.isnan(f["diagnostics/profiles/u_fluid"][...]).sum() == 0   # fluid reaches every layer
        # every mean has its effective sample count and shortness flag next to it
        for q in ("mu_r_wall", "mu_r_bulk", "omega_star"):
            assert s[f"{q}_neff"] > 0 and s[f"{q}_short"] in (0, 1), s
        assert s["mu_r_wall_bulk_agree"] in ("yes", "no") or s["mu_r_wall_bulk_agree"].startswith("undetermined")
    assert s["mu_r_wall_mean"] > 1.2
    # Measured in this cell (D/6, 16R x 12R, 15 grains; outline contacts, grain backstop, kappa
    # 0.0375, central form; 2026-12-21): over strain 6-12 wall 1.899 +- 0.103 (flagged short: the
    # wall stress still wanders, 1.78 -> 2.07 -> 1.85 strain by strain), bulk 2.132 +- 0.099 with
    # the fluid's share measured at 1.020, storage -0.241, bulk + storage 1.890 (-0.4 %; with
    # Eq. 20's fluid share of exactly 1, -1.5 %). The spin form: wall 2.212, fluid share 1.073,
    # bulk + storage 2.201 (-0.5 %; -3.8 % with Eq. 20's 1). The storage term (dQ/dt, x momentum
    # still moving across the gap) is a boundary term that falls as 1 / window. So: the momentum
    # balance is checked tightly (what the stresslet and fluid-share measures are responsible
    # for; the stresslet at the grain particles was -11.6 % off it), and wall against the bulk by
    # their own error bars (a fixed 10 % is 1.5 combined standard errors in 6 strain units here).
    assert abs(s["mu_r_wall_mean"] - s["mu_r_bulk_plus_storage"]) < 0.015 * s["mu_r_wall_mean"], s
    # the discrete fluid carries a little more than Eq. 20's mu_f gamma_dot at D/6
    assert 1.0 < s["stress_fluid_mean"] < 1.1, s
    sem = math.hypot(s["mu_r_wall_sem"], s["mu_r_bulk_sem"])
    assert sem < 0.10 * s["mu_r_wall_mean"], s  # the error bars themselves are informative
    assert abs(s["mu_r_wall_mean"] - s["mu_r_bulk_mean"]) < 3.0 * sem, s
    assert 0.3 < s["omega_star_mean"] < 0.6, s
    # Ba recorded from the realised solid fraction (Eq. 18)
    Ba = s["phi_realised"] / (1 - s["phi_realised"]) * s["density_ratio"] * s["Re_p"]
    assert math.isclose(s["Ba"], Ba, rel_tol=1e-12)


@pytest.mark.parametrize("viscosity", ["central", "spin"])
def test_single_free_disk_wall_stress_equals_one_plus_stresslet(viscosity):
    # One free disk at mid-gap of a 3D x 3D sheared cell, D/6, Re_p = 0.1, no contacts: once steady
    # the momentum balance makes the wall stress the fluid's own share + the stresslet exactly (no
    # analytic constant), and Eq. 20 takes the fluid's share to be 1.
    # benchmarks/stresslet_balance.py --n 6 --t-viscous 30 (this run), walls continued pairwise
    # (the default), 2026-12-21: spin form wall 1.1983, fluid share + stresslet 1.1982 (-0.05 % of
    # mu_r - 1), 1 + midpoint 1.2073 (+4.6 %); central wall 1.1959, closed 1.1964 (+0.25 %),
    # 1 + midpoint 1.2036 (+3.9 %), particle point 1.1584 (-21.5 %). With Adami's mirror at the
    # walls (sph.wall_continuation: mirror) the balance closed to -7.2 % (spin) / -1.9 %
    # (central), 1 + midpoint +0.4 % / +1.4 %: the mirror's wall stress and the fluid's share
    # were each off by about the same.
    import stresslet_balance

    wall, mid, old, closed = stresslet_balance.disk_balance(6, t_viscous=30.0,
                                                            viscosity=viscosity)
    assert wall > 1.15, wall
    assert abs(closed - wall) < 0.01 * (wall - 1.0), (wall, closed)  # momentum balance
    assert abs(mid - wall) < 0.06 * (wall - 1.0), (wall, mid)  # the fluid's share is ~1
    assert old < wall - 0.15 * (wall - 1.0), (wall, old)  # the bias this test guards against
