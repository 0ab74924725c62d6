"""The weakly compressible fluid's sound speed, written once for the scenes that build the
initial state, the Mach guard and the solver.

c0 is the user's ``sph.c0`` when set, else ``sph.c0_factor`` times the scene's reference speed
(its largest expected fluid speed: Mach 1/c0_factor there), never below ``floor`` (a scene's own
extra criterion, e.g. the settling box's hydrostatic one).
"""
from __future__ import annotations


def sound_speed(sph: dict, v_ref: float, floor: float = 0.0) -> float:
    """c0 [m/s] from the resolved ``sph`` section and the scene's reference speed v_ref [m/s]."""
    if sph["c0"] is not None:
        return sph["c0"]
    return max(sph["c0_factor"] * v_ref, floor)
