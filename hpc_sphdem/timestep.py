"""The adaptive time step (EQUATIONS.md, "Time stepping"), written once.

    dt = min(C min(dt_f, dt_cv), dt_nu, dt_DEM cap)
    dt_f = sqrt(h / |f|max),  dt_cv = h / (c0 + max vsig),  dt_nu = kappa h^2 / nu

The CFL factor C multiplies only the force and sound-speed limits: kappa h^2/nu is itself a
stability bound with its margin (kappa = sph.viscous_dt_factor, measured for this kernel and
h/dp by benchmarks/stability.py --kappa). The solvers (CPU and device) pass the step's measured
maxima of |f| and vsig; the campaign estimate passes their expected scales, so both use one rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

# sph.viscous_dt_factor's default: half the largest kappa the stability study found stable with
# each viscous form (docs/time_to_solution.md): 0.075 for the central form, 0.05 for the spin
# form (its doubled coefficient is twice the viscosity for the highest wavenumbers)
KAPPA_DEFAULT = 0.0375
KAPPA_SPIN = 0.025


def default_kappa(viscosity: str) -> float:
    """sph.viscous_dt_factor where the scene leaves it null: the viscous form's own."""
    return KAPPA_SPIN if viscosity == "spin" else KAPPA_DEFAULT


# the largest number of DEM sub-steps dem.substeps = auto takes in one fluid step
MAX_AUTO_SUBSTEPS = 64


@dataclass(frozen=True)
class StepLimits:
    """The limits of one step [s], before the CFL factor (inf where a limit does not apply)."""
    force: float
    sound: float
    viscous: float
    dem: float  # the DEM limit times the sub-steps a fluid step may span

    def dt(self, cfl: float) -> float:
        return min(cfl * min(self.force, self.sound), self.viscous, self.dem)

    def binding(self, cfl: float) -> str:
        """Which limit sets dt: 'force', 'sound', 'viscous' or 'dem'."""
        terms = {"force": cfl * self.force, "sound": cfl * self.sound, "viscous": self.viscous,
                 "dem": self.dem}
        return min(terms, key=terms.get)


def dem_cap(dt_dem: float, substeps) -> float:
    """Longest fluid step the DEM allows: dem.substeps N lets it span N DEM steps; auto up to
    MAX_AUTO_SUBSTEPS (the rigid bodies and contacts then sub-cycle within it)."""
    if not math.isfinite(dt_dem):
        return math.inf
    return (MAX_AUTO_SUBSTEPS if substeps == "auto" else int(substeps)) * dt_dem


def step_limits(h: float, c0: float, nu: float, fmax: float, vsig: float, kappa: float,
                dt_dem: float = math.inf, substeps=1, fluid: bool = True) -> StepLimits:
    """The limits for smoothing length h, sound speed c0, kinematic viscosity nu, the largest
    particle acceleration fmax and signal term vsig (measured, or expected), the viscous factor
    kappa and the DEM contact limit dt_dem; fluid=False: no fluid, only force and DEM limits."""
    force = math.sqrt(h / fmax) if fmax > 0 else math.inf
    sound = h / (c0 + vsig) if fluid else math.inf
    viscous = kappa * h * h / nu if (fluid and nu > 0) else math.inf
    return StepLimits(force, sound, viscous, dem_cap(dt_dem, substeps))
