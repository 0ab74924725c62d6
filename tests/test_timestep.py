"""The adaptive step (hpc_sphdem/timestep.py, EQUATIONS.md "Time stepping"): the CFL factor C
multiplies the force and sound-speed limits only, the viscous limit is kappa h^2/nu exactly, and
the solver's step is that rule applied to the step's measured maxima."""
import math

import pytest
from mpi4py import MPI

from hpc_sphdem.config import resolve_scene
from hpc_sphdem.simulation import Simulation
from hpc_sphdem.timestep import (KAPPA_DEFAULT, KAPPA_SPIN, MAX_AUTO_SUBSTEPS, StepLimits, dem_cap,
                                 default_kappa, step_limits)


def test_cfl_scales_force_and_sound_but_not_the_viscous_limit():
    lim = step_limits(h=2.0, c0=10.0, nu=1.0, fmax=8.0, vsig=0.0, kappa=0.05)
    assert (lim.force, lim.sound, lim.viscous) == (0.5, 0.2, 0.2)
    assert lim.dt(0.2) == pytest.approx(0.04) and lim.binding(0.2) == "sound"
    assert lim.dt(1.0) == pytest.approx(0.2)  # C = 1: sound and viscous tie at 0.2
    slow = step_limits(h=2.0, c0=1e2, nu=1e3, fmax=0.0, vsig=0.0, kappa=0.05)
    for cfl in (0.1, 0.2, 0.5):  # a viscous-bound step does not change with C
        assert slow.dt(cfl) == pytest.approx(0.05 * 4.0 / 1e3) and slow.binding(cfl) == "viscous"


def test_dem_cap_and_no_fluid():
    assert dem_cap(1e-5, "auto") == pytest.approx(MAX_AUTO_SUBSTEPS * 1e-5)
    assert dem_cap(1e-5, 3) == pytest.approx(3e-5) and dem_cap(math.inf, "auto") == math.inf
    dry = step_limits(1.0, 10.0, 1.0, 4.0, 0.0, 0.05, dt_dem=1e-3, substeps=1, fluid=False)
    assert dry == StepLimits(0.5, math.inf, math.inf, 1e-3)


@pytest.mark.parametrize("cfl", [0.1, 0.2])
def test_solver_step_in_a_viscous_bound_flow_is_kappa_h2_over_nu(cfl):
    cfg = resolve_scene({"scene": "couette", "resolution": {"n": 10}, "sph": {"cfl": cfl},
                         "output": {"progress_every_s": 0}})
    s = Simulation(cfg, None, MPI.COMM_SELF).solver
    for _ in range(60):  # past the start-up, where the plate's jolt sets the force limit
        s.advance()
    h, nu = s.phys.h, cfg["fluid"]["nu"]
    assert s.dt_limits.binding(cfl) == "viscous"
    # kappa left null: the default viscous form's own (the spin form's 0.025)
    assert cfg["sph"]["viscous_dt_factor"] == default_kappa(cfg["sph"]["viscosity"]) == KAPPA_SPIN
    assert s.dt == pytest.approx(KAPPA_SPIN * h * h / nu, rel=1e-12)


def test_each_viscous_form_has_its_own_default_kappa_and_a_set_one_wins():
    base = {"scene": "couette", "resolution": {"n": 10}}
    for form, kappa in (("spin", KAPPA_SPIN), ("central", KAPPA_DEFAULT), ("lo_shao", KAPPA_DEFAULT)):
        assert resolve_scene(dict(base, sph={"viscosity": form}))["sph"]["viscous_dt_factor"] == kappa
    assert resolve_scene(dict(base, sph={"viscous_dt_factor": 0.01}))["sph"]["viscous_dt_factor"] == 0.01


def test_sound_speed_rule():
    """c0 is written once (sph/eos.py): the user's sph.c0 wins, else c0_factor x the scene's
    reference speed, raised to a scene's own floor (the settling box's hydrostatic criterion)."""
    from hpc_sphdem.sph.eos import sound_speed

    assert sound_speed({"c0": None, "c0_factor": 10.0}, 0.03) == 10.0 * 0.03
    assert sound_speed({"c0": 2.5, "c0_factor": 10.0}, 0.03) == 2.5
    assert sound_speed({"c0": None, "c0_factor": 10.0}, 0.03, floor=0.5) == 0.5
    assert sound_speed({"c0": None, "c0_factor": 10.0}, 0.03, floor=0.1) == 10.0 * 0.03
    assert sound_speed({"c0": 0.2, "c0_factor": 10.0}, 0.03, floor=0.5) == 0.2  # the user's word
