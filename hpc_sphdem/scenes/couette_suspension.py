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
from hpc_sphdem.diagnostics.dimensionless import bagnold
from hpc_sphdem.diagnostics.rheology import SuspensionDiagnostics
from hpc_sphdem.scenes.base import Scene, grain_resolution, with_grains
from hpc_sphdem.scenes.grain_scenes import shape_from, sheared_cell


class couette_suspension:
    # DEM sub-stepping: the contact limit is ~5x below the fluid's; sub-cycling keeps mu_r (issue 8 note)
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
        sc.stresslet = True  # Eq. 22 and the fluid's share from pair moments (kernels.cpu.pair_moments)
        sc.diagnostics = SuspensionDiagnostics(
            L, H, R, gd, mu_f, rho0, phi_real, prm["Re_p"], Ba, prm["n_layers"], prm["n_theta"],
            prm["steady_detect"], prm["strain_window"], prm["steady_window"], prm["strain_min"],
            prm["steady_tol"], t_end * gd, shape=shape, dp=dp)
        return sc
