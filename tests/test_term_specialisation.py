"""Compile-time term specialisation (issue 8: a scene pays only for what it uses).

fluid_rates runs a variant of fluid_rates_general compiled for the active pair-loop terms; each
variant must give the general kernel's rates to round-off, also past NB_CAP neighbours, and a
pure-fluid scene must run none of the grain, DEM, SPS or free-surface passes.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI

from hpc_sphdem.kernels import cpu


def _cloud(rng, m=500, h=0.05):
    """A random cloud of fluid, wall and grain particles; a third of it crowded into one cell, so
    that those particles have more than NB_CAP neighbours (the kernels' chunked sums)."""
    x = rng.uniform(0, 1, m)
    y = rng.uniform(0, 1, m)
    x[: m // 3] = rng.uniform(0.4, 0.5, m // 3)
    y[: m // 3] = rng.uniform(0.4, 0.5, m // 3)
    cs = 2 * h
    nc = int(1 / cs) + 1
    cell, perm = np.empty(m, np.int64), np.empty(m, np.int64)
    start = np.empty(nc * nc + 1, np.int64)
    cpu.cell_sort(x, y, 0.0, 0.0, 1 / cs, nc, nc, cell, start, perm)
    kind = rng.choice(np.array([0, 0, 0, 1, 2], np.int8), m)
    own = (rng.uniform(0, 1, m) < 0.9).astype(np.int8)
    u = lambda s=1.0: s * rng.standard_normal(m)  # noqa: E731
    params = cpu.empty_params()
    params[:13] = (h, 1e-3, 0.01 * h * h, 1000.0, 10.0, 0.1, 0.3, -9.8, 1e4, 7.0, 1e-4, 1e-5, 8e-3)
    rho, mass = 1000 + u(), 0.5 + 0.1 * np.abs(u())
    # vol = mass / rho, as the solver passes it: the pair loops' contract (the symmetric loop
    # forms j's momentum share from i's by the pair's antisymmetry, which rests on it)
    rows = [x, y, u(), u(), u(), u(), rho, u(10), mass, mass / rho, kind, own, cell]
    sps = [u(), u(), u()]
    return [r[perm] for r in rows] + [start, nc, nc, params], sps


# pure fluid with mixed viscosity (which becomes Lo & Shao: also built by the last test), and
# every term (two variants: each costs a compilation in a cold cache)
VARIANTS = [cpu.DENSITY_DIFFUSION | cpu.LO_SHAO,
            cpu.DENSITY_DIFFUSION | cpu.HYDROSTATIC_DIFFUSION | cpu.SPS | cpu.SHIFTING
            | cpu.MIXED_VISCOSITY | cpu.LOCAL_VISC_NORM]


def test_variants_give_the_general_kernels_rates():
    args, sps = _cloud(np.random.default_rng(7))
    d2 = (args[0][:, None] - args[0]) ** 2 + (args[1][:, None] - args[1]) ** 2
    assert ((d2 < 4 * 0.05 ** 2).sum(1) - 1).max() > cpu.NB_CAP  # the chunked path is exercised
    base = list(args)
    for bits in VARIANTS:
        args = list(base)
        if bits & cpu.LOCAL_VISC_NORM:  # one factor per row after the scalars
            cn = np.random.default_rng(11).uniform(0.8, 1.25, len(args[0]))
            args[16] = np.concatenate([args[16], cn])
        # solver-only bits must not change the variant (nor build another one)
        flags = bits | cpu.GRAINS | cpu.DEM | cpu.GRAVITY | cpu.FREE_SURFACE
        ref = [np.full(len(args[0]), np.nan) for _ in range(6)]
        out = [np.full(len(args[0]), np.nan) for _ in range(6)]
        cpu.fluid_rates_general(*args, bits, *sps, *ref)
        cpu.fluid_rates(*args, flags, *sps, *out)
        for name, r, o in zip(("ax", "ay", "drho", "gcx", "gcy", "vsig"), ref, out):
            scale = np.abs(r).max()
            assert np.isfinite(o).all(), name
            # fastmath may reassociate differently in the two builds: round-off only
            assert np.abs(o - r).max() <= 1e-12 * max(scale, 1e-300), (bits, name)
        assert bits in cpu.variants_built()
        assert not any(b & cpu.SOLVER_ONLY_BITS for b in cpu.variants_built())


def test_pure_fluid_scene_runs_no_grain_dem_sps_or_surface_pass(monkeypatch):
    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.dem import contacts
    from hpc_sphdem.grains import GrainSet
    from hpc_sphdem.simulation import Simulation

    def forbidden(name):
        def f(*a, **k):
            raise AssertionError(f"a pure-fluid closed channel called {name}")
        return f

    for mod, name in ((cpu, "velocity_gradient_sps"), (cpu, "surface_divergence"),
                      (cpu, "body_sums"), (contacts, "dem_forces"),
                      (GrainSet, "particle_accelerations"), (GrainSet, "absorb")):
        monkeypatch.setattr(mod, name, forbidden(name))
    bits_used = []
    rates = cpu.fluid_rates

    def spy(*a):
        bits_used.append(int(a[17]) & cpu.FLUID_RATES_BITS)
        return rates(*a)

    monkeypatch.setattr(cpu, "fluid_rates", spy)
    cfg = resolve_scene({"scene": "poiseuille", "resolution": {"n": 10},
                         "output": {"progress_every_s": 0}, "sph": {"viscosity": "mixed"}})
    sim = Simulation(cfg, None, MPI.COMM_SELF)
    s = sim.solver
    for _ in range(2):
        s.advance()
    assert s.grains is None
    assert s.flags & (cpu.GRAINS | cpu.DEM | cpu.SPS | cpu.FREE_SURFACE) == 0
    assert s.flags & cpu.GRAVITY  # the driving acceleration
    # mixed viscosity without grains is Lo & Shao everywhere: the variant without the grain test
    # (with the walls' pairwise no-slip continuation, sph.wall_continuation's default)
    assert set(bits_used) == {cpu.DENSITY_DIFFUSION | cpu.LO_SHAO | cpu.PAIRWISE_WALL}


def test_pure_fluid_mixed_viscosity_is_the_lo_shao_run():
    """The mixed -> Lo & Shao mapping of a grain-free scene changes no number."""
    from hpc_sphdem.config import apply_overrides, resolve_scene
    from hpc_sphdem.simulation import Simulation

    runs = {}
    for viscosity in ("mixed", "lo_shao"):
        cfg = resolve_scene(apply_overrides({"scene": "couette", "resolution": {"n": 10},
                                             "output": {"progress_every_s": 0}},
                                            [f"sph.viscosity={viscosity}"]))
        s = Simulation(cfg, None, MPI.COMM_SELF).solver
        for _ in range(3):
            s.advance()
        o = np.argsort(s.p.gid)
        runs[viscosity] = np.stack([s.p.vx[o], s.p.vy[o], s.p.rho[o]])
    assert np.abs(runs["mixed"][0]).max() > 0  # the plate has set the fluid moving
    np.testing.assert_array_equal(runs["mixed"], runs["lo_shao"])
