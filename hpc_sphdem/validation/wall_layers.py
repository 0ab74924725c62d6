"""The viscous operator at a no-slip wall, in one evaluation of an exact flow (no time stepping).

The body-force-driven channel (scene ``poiseuille``, walls at y = 0 and L) is set to its steady
profile u = g y (L - y) / (2 nu), v = 0, and for the spin form the fluid spins to half its
vorticity, -u'(y)/2. One evaluation of the rates then gives each fluid layer's viscous
acceleration, which must be nu u'' = -g at every layer (the rates leave gravity out).

Three continuations into the walls:

* ``"pairwise"`` and ``"mirror"``: the solver's own, sph.wall_continuation (Morris's linear
  continuation from the two depths, the default; or Adami's mirror of the Shepard mean), with
  the spin form's solid spins the Shepard mean of the fluid spins (kernels/rows.py), so a
  layer's departure from -g is the wall's error as the runs see it;
* ``"exact"``: the same profile and spins continued analytically into the wall particles,
  written over the mirror's after its extrapolation, so that what is left is the fluid
  operator's own error next to a wall.

A start-up channel flow mixes these errors over time; this separates them, in seconds
(docs/viscosity.md, "The wall, one evaluation at a time"; ``python benchmarks/wall_operator.py``).
"""
from __future__ import annotations

import numpy as np

from hpc_sphdem.particles import FLUID

CONTINUATIONS = ("pairwise", "mirror", "exact")


class _ExactSolids:
    """The solver's kernels, with the solids' extrapolated velocities and spins replaced by the
    analytic continuation after the solver's own extrapolation has run."""

    def __init__(self, kernels, velocity, spin):
        self._k = kernels
        self._velocity = velocity
        self._spin = spin

    def __getattr__(self, name):
        return getattr(self._k, name)

    def extrapolate_solids(self, x, y, vx, vy, rho, p, kind, *rest):
        self._k.extrapolate_solids(x, y, vx, vy, rho, p, kind, *rest)
        vex, vey = rest[-2], rest[-1]
        solid = kind != FLUID
        vex[solid] = self._velocity(y[solid])
        vey[solid] = 0.0

    def extrapolate_spin(self, x, y, spin, kind, *rest):
        self._k.extrapolate_spin(x, y, spin, kind, *rest)
        out = rest[-1]
        solid = kind != FLUID
        out[solid] = self._spin(y[solid])


def layer_accelerations(form: str, continuation: str = "pairwise", n: int = 20, layers: int = 5,
                        h_factor: float | None = None) -> np.ndarray:
    """Mean viscous x-acceleration of the first ``layers`` fluid layers above the bottom wall,
    in units of the body force (exact: -1 at every layer), for viscous form ``form``
    (sph.viscosity) with ``n`` particles across the gap."""
    from mpi4py import MPI

    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.simulation import Simulation

    if continuation not in CONTINUATIONS:
        raise ValueError(f"continuation must be one of {CONTINUATIONS}, not {continuation!r}")
    # the exact values go into the mirror's slots (the solids' viscous velocity and spin)
    sph = {"viscosity": form, "wall_continuation": "mirror" if continuation == "exact"
           else continuation}
    if h_factor is not None:
        sph["h_factor"] = h_factor
    cfg = resolve_scene({"scene": "poiseuille", "resolution": {"n": n}, "sph": sph,
                         "backend": {"threads": 1}, "output": {"progress_every_s": 0}})
    solver = Simulation(cfg, None, MPI.COMM_SELF).solver
    a = solver.p.a
    fluid = a["kind"] == FLUID
    dp = solver.scene.dp
    y0 = a["y"][fluid].min() - 0.5 * dp
    gap = a["y"][fluid].max() + 0.5 * dp - y0
    nu = solver.phys.nu
    g = float(solver.phys.g[0])  # the body force along the channel

    def velocity(y):
        return g / (2.0 * nu) * (y - y0) * (gap - (y - y0))

    def spin(y):
        return -0.25 * g / nu * (gap - 2.0 * (y - y0))

    a["vx"][:] = np.where(fluid, velocity(a["y"]), 0.0)
    a["vy"][:] = 0.0
    a["spin"][:] = np.where(fluid, spin(a["y"]), 0.0)
    if continuation == "exact":
        solver.k = _ExactSolids(solver.k, velocity, spin)
    rates = solver.evaluate(0.0)
    height = np.round((a["y"][fluid] - y0) / dp - 0.5).astype(int)
    ax = rates.ax[fluid]
    return np.array([ax[height == k].mean() / g for k in range(layers)])
