"""Sheared suspension between parallel walls (paper Sec. IV): the scene of Table II.

L = 2H = 100R by default, top wall moving at U_w = gamma_dot H, bottom fixed, periodic in x, no
gravity. Parameters as the paper gives them: phi, Re_p = 4 R^2 gamma_dot rho_f / mu_f (Eq. 17),
rho_s / rho_f and the grain shape; gamma_dot follows from Re_p at the configured viscosity and R.
Ba (Eq. 18) is recorded from both the nominal and the realised (particle) solid fraction.
Reference length: the grain's equivalent diameter D (resolution.n = 30 particles across it).
"""
from __future__ import annotations

import math

import numpy as np

from hpc_sphdem.config import ConfigError
from hpc_sphdem.config.schema import B, F, I, Section
from hpc_sphdem.diagnostics.dimensionless import bagnold
from hpc_sphdem.diagnostics.rheology import SuspensionDiagnostics
from hpc_sphdem.scenes.base import Scene, grain_resolution, with_grains
from hpc_sphdem.scenes.grain_scenes import SHAPE, shape_from, sheared_cell


class couette_suspension:
    PARAMS = Section({
        "phi": F(0.25, 0.0, 0.6, doc="nominal solid area fraction"),
        "Re_p": F(0.3, 0.0, 100.0, lo_open=True, doc="particle Reynolds number (Eq. 17)"),
        "density_ratio": F(2.65, 0.0, 100.0, lo_open=True, doc="rho_s / rho_f"),
        "R": F(5.0e-4, 0.0, lo_open=True, doc="equivalent grain radius [m]"),
        "L_over_R": F(100.0, 4.0, 10000.0),
        "H_over_R": F(50.0, 4.0, 10000.0),
        "shape": SHAPE,
        "seed": I(0, 0, 2**31 - 1),
        "strain_end": F(60.0, 0.0, lo_open=True, doc="stop at this strain if not steady before"),
        "strain_window": F(10.0, 0.0, lo_open=True, doc="averaging window after steady state"),
        "steady_window": F(5.0, 0.0, lo_open=True, doc="trailing window of the steadiness test"),
        "strain_min": F(2.0, 0.0, doc="no steady state before this strain"),
        "steady_detect": B(True, doc="end after steady state + strain_window (else at strain_end)"),
        "steady_tol": F(0.02, 0.0, 1.0, lo_open=True),
        "n_layers": I(250, 1, 100000),
        "n_theta": I(36, 1, 3600),
        "initial_shear": B(True, doc="start fluid and grains from the undisturbed shear"),
    })
    # DEM sub-stepping: the contact limit is ~5x below the fluid's; sub-cycling keeps mu_r (issue 8 note)
    DEFAULTS = {"output": {"timeseries_every": 20, "snapshots": 20}, "dem": {"substeps": "auto"}}

    @staticmethod
    def check(cfg):
        prm = cfg["params"]
        n_res = cfg["resolution"]["n"]
        if cfg["resolution"]["dp"] is None and n_res is not None and n_res < 6:
            raise ConfigError(f"resolution.n: {n_res} particles per grain diameter is too coarse; "
                              f"use >= 6 (the paper uses 30)")
        if prm["H_over_R"] < 4 or prm["L_over_R"] < 4:
            raise ConfigError("params.H_over_R: the cell must be at least 2 grain diameters wide")

    @staticmethod
    def build(cfg):
        prm, R, D, dp = grain_resolution(cfg, 30)
        if D / dp < 6 - 1e-9:
            raise ConfigError(f"resolution.dp: {D / dp:.3g} particles per grain diameter; need >= 6")
        nu = cfg["fluid"]["nu"]
        rho0 = cfg["fluid"]["rho0"]
        L = max(1, round(prm["L_over_R"] * R / dp)) * dp
        H = max(1, round(prm["H_over_R"] * R / dp)) * dp
        gd, Uw, walls, blocks, nl, fluid = sheared_cell(cfg, L, H, dp, R, prm["Re_p"],
                                                        prm["initial_shear"])
        shape = shape_from(prm["shape"], R)
        phi = prm["phi"]
        shapes, centres, angles = [], np.zeros((0, 2)), np.zeros(0)
        if phi > 0:
            from hpc_sphdem.geometry.packing import PackingError, pack

            try:
                centres, angles = pack(shape, phi=phi, box=(0.0, L, 0.0, H), periodic_x=True,
                                       wall_gap=dp, min_gap=0.5 * dp, seed=prm["seed"])
            except PackingError as e:
                raise ConfigError(f"params.phi: {e}") from None
            shapes = [shape] * len(centres)
        n_grains = len(shapes)
        rho_s = prm["density_ratio"] * rho0
        if n_grains:
            vel = [(gd * c[1] if prm["initial_shear"] else 0.0, 0.0) for c in centres]
            om = [-0.5 * gd if prm["initial_shear"] else 0.0] * n_grains
            cfg_dem = dict(cfg["dem"])
            if not cfg_dem.get("v_ref"):
                cfg_dem["v_ref"] = 2.0 * gd * D  # approach speeds are ~ gamma_dot D, not U_w
            cfg2 = dict(cfg, dem=cfg_dem)
            gs, parts = with_grains(cfg2, fluid, shapes, centres, angles, rho_s, walls, L, 0.0,
                                    (0.0, 0.0), velocities=vel, omegas=om)
            phi_real = float(gs.area.sum() / (L * H))
        else:
            gs, parts, phi_real = None, [fluid], 0.0
        mu_f = rho0 * nu
        Ba = bagnold(phi_real, prm["density_ratio"], prm["Re_p"])
        t_end = cfg["time"]["t_end"] or prm["strain_end"] / gd
        info = {"phi_nominal": phi, "phi_realised": phi_real, "Re_p": prm["Re_p"],
                "density_ratio": prm["density_ratio"], "Ba": Ba,
                "Ba_nominal": bagnold(phi, prm["density_ratio"], prm["Re_p"]) if phi < 1 else math.nan,
                "gamma_dot": gd, "U_wall": Uw, "shape": prm["shape"]["type"],
                "AR": shape.aspect_ratio(), "CV": shape.convexity(), "R": R, "L": L, "H": H, "dp": dp,
                "n_grains": n_grains, "mu_f": mu_f}
        sc = Scene("couette_suspension", dp, (0.0, L, -nl * dp, H + nl * dp), True, parts + blocks,
                   walls, (0.0, 0.0), Uw, grains=gs, t_end=t_end, info=info, fluid_ylim=(0.0, H))
        sc.stresslet = True  # Eq. 22 from pair-midpoint moments (kernels.cpu.grain_pair_moments)
        sc.diagnostics = SuspensionDiagnostics(
            L, H, R, gd, mu_f, rho0, phi_real, prm["Re_p"], Ba, prm["n_layers"], prm["n_theta"],
            prm["steady_detect"], prm["strain_window"], prm["steady_window"], prm["strain_min"],
            prm["steady_tol"], t_end * gd, shape=shape, dp=dp)
        return sc
