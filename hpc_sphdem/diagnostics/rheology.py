"""Suspension rheology of a sheared cell (paper Sec. IV, Eqs. 19-23), computed in parallel.

Per diagnostic row: wall stress -> mu_r (Eq. 19); Batchelor bulk stress (Eqs. 20-23) split into
the fluid's own viscous share, hydrodynamic stresslet (fluid-grain pair forces at the pair
midpoint, kernels/rows.py), collisional stresslet, grain and fluid Reynolds stresses. Eq. 20 takes
the fluid's share to be mu_f gamma_dot exactly (the "1"), true of a continuum Newtonian fluid
around rigid grains; the discrete fluid's is its pair virial (its bonds, and its halves of those
with grains and walls), which departs from 1 at coarse resolution: +1.9 % (central form) and
+7.4 % (spin form) in the D/6 phi 0.25 cell, where Eq. 20's 1 left the wall and the bulk 1.5 % and
3.8 % apart; -6 to +4 % in the demo's small D/6 cells; +9.3 % (spin) at D/8 in the phi 0.25
cell: not a plain resolution error (docs/viscosity.md). stress_fluid is that measured share (1 where the scene computes no pair moments), and
mu_r_bulk = stress_fluid + the rest: Eq. 20 with its fluid term measured, so the momentum balance
closes; Eq. 20 as printed is mu_r_bulk - stress_fluid + 1. The momentum moment Q whose change over
the averaging window (summary stress_storage) closes wall = bulk + storage; mean grain spin
Omega* = Omega / gamma_dot. After the steady state (detected on mu_r_wall in strain units):
time-averaged area-weighted profiles across the gap (profiles.py) and the pair distribution
g(r, theta) from the closest possible centre distance, normalised by the reachable band
(pairs.py). Every mean carries its error bar from the series' own correlation time, the
effective sample count and a shortness flag (stats.py). Fluid sums are reduced over ranks; grain
data are replicated on every rank, so every rank computes the same numbers.
"""
from __future__ import annotations

import math

import numpy as np

from hpc_sphdem.diagnostics import pairs, profiles
from hpc_sphdem.diagnostics.base import Diagnostics
from hpc_sphdem.diagnostics.stats import agree, detect_steady, mean_estimate
from hpc_sphdem.particles import FLUID

STRESS_KEYS = ("mu_r_wall", "mu_r_bulk", "stress_fluid", "stress_hydro", "stress_contact",
               "stress_reynolds_grain", "stress_reynolds_fluid", "omega_star")


def stresslet_xz(s):
    """(1/2)(r_z f_x + r_x f_z) summed over grains, from per-grain [xx, xy, yx, yy] = r_a f_b."""
    return 0.5 * float(np.sum(s[:, 1] + s[:, 2]))


N_HEIGHTS = 1024   # bins of the centre-height histogram the g(r, theta) normalisation integrates


def mean_fields(key, est, strain_step):
    """Summary attributes of one mean: value, standard error, 95 % half-width, effective sample
    count, correlation time (strain units) and the shortness flag (1: too short for its tau)."""
    return {f"{key}_mean": est.mean, f"{key}_sem": est.sem, f"{key}_ci95": est.half_width(0.95),
            f"{key}_neff": est.n_eff, f"{key}_tau": est.tau * strain_step, f"{key}_short": int(est.short)}


class SuspensionDiagnostics(Diagnostics):
    def __init__(self, L, H, R, gamma_dot, mu_f, rho_f, phi, Re_p, Ba, n_layers=250, n_theta=36,
                 steady_detect=True, strain_window=10.0, steady_window=5.0, strain_min=2.0,
                 rel_tol=0.02, strain_end=math.inf, shape=None, dp=None):
        self.L, self.H, self.R = L, H, R
        self.dp = dp if dp is not None else R / 3.0
        # outline for the layer areas; inscribed radius for the closest pair and the wall band
        self.outline = profiles.shape_outline(shape) if shape is not None else None
        self.shape_area = shape.area() if shape is not None else math.pi * R * R
        r_in = shape.inscribed_radius() if shape is not None else R
        self.r_edges = pairs.shell_edges(R, r_in, self.dp, L)
        self.band = pairs.reachable_band(r_in, self.dp, H)
        self.gd = gamma_dot
        self.mu_f = mu_f
        self.rho_f = rho_f
        self.phi, self.Re_p, self.Ba = phi, Re_p, Ba
        self.n_layers = n_layers
        self.n_theta = n_theta
        self.steady_detect = steady_detect
        self.strain_window = strain_window
        self.steady_window = steady_window
        self.strain_min = strain_min
        self.rel_tol = rel_tol
        self.strain_end = strain_end
        self.steady_strain = None  # never set when detection is off: the second half is averaged
        self.detect_strain = 0.0
        self.reset_accumulators()
        self.series = {k: [] for k in ("strain",) + STRESS_KEYS + ("momentum_moment",)}

    def reset_accumulators(self):
        nl = self.n_layers
        self.acc = {k: np.zeros(nl) for k in profiles.FIELDS}
        self.acc.update({"pair": np.zeros((len(self.r_edges) - 1, self.n_theta)),
                         "pair_below": np.zeros(1), "centre_heights": np.zeros(N_HEIGHTS),
                         "centres": np.zeros(1), "samples": np.zeros(1)})

    # -- one row ----------------------------------------------------------------------------
    def row(self, sim, base):
        s = sim.solver
        g = s.grains
        a = s.p.a
        gd = self.gd
        LH = self.L * self.H
        scale = self.mu_f * gd
        tau = base.get("tau_wall", math.nan)
        mu_wall = tau / scale
        fluid = a["kind"] == FLUID
        vx, vy, y = a["vx"], a["vy"], a["y"]
        D = 2.0 * self.R
        # fluid Reynolds stress <u~x u~z> over fluid particles, u~ = (u - gd z x)/(D gd)
        ufx = (vx[fluid] - gd * y[fluid]) / (D * gd)
        ufz = vy[fluid] / (D * gd)
        m_f, y_f = a["mass"][fluid], y[fluid]
        fv = s.fluid_virial  # the same None on every rank: the moments are due on every rank
        red = s.allreduce_sum(np.array([float(np.sum(ufx * ufz)), float(fluid.sum()),
                                        float(np.sum(m_f * self._moment(y_f, vx[fluid]))),
                                        *(fv if fv is not None else np.zeros(4))]))
        rey_f = red[0] / max(red[1], 1.0)
        q = red[2]
        # the symmetric part, as the stresslets': the antisymmetric one is the spins' net torque,
        # zero once they are steady
        st_f = 0.5 * (red[4] + red[5]) / (LH * scale) if fv is not None else 1.0
        if g is not None and g.n:
            free = g.motion == 1
            ugx = (g.vel[free, 0] - gd * g.pos[free, 1]) / (D * gd)
            ugz = g.vel[free, 1] / (D * gd)
            rey_g = float(np.mean(ugx * ugz)) if free.any() else 0.0
            s_h = stresslet_xz(g.s_hydro) / LH
            s_c = stresslet_xz(g.s_contact) / LH
            omega_star = float(-np.mean(g.omega[free]) / gd) if free.any() else math.nan
            # the rigid spin's share of sum m y v_x: -omega J_yy, J_yy = I/2 for a disk
            q += float(np.sum(g.mass * self._moment(g.pos[:, 1], g.vel[:, 0]) - 0.5 * g.omega * g.inertia))
        else:
            rey_g = s_h = s_c = 0.0
            omega_star = math.nan
        st_h = s_h / scale
        st_c = s_c / scale
        st_rg = -(1.0 - self.phi) * self.Ba * rey_g
        st_rf = -(1.0 - self.phi) * self.Re_p * rey_f
        mu_bulk = st_f + st_h + st_c + st_rg + st_rf
        strain = sim.t * gd
        out = {"strain": strain, "mu_r_wall": mu_wall, "mu_r_bulk": mu_bulk, "stress_fluid": st_f,
               "stress_hydro": st_h, "stress_contact": st_c, "stress_reynolds_grain": st_rg,
               "stress_reynolds_fluid": st_rf, "omega_star": omega_star, "momentum_moment": q}
        for k, v in out.items():
            self.series[k].append(v)
        if self.steady_strain is None and self.steady_detect:
            s0 = detect_steady(self.series["strain"], self.series["mu_r_wall"], self.steady_window,
                               self.rel_tol, self.strain_min)
            if s0 is not None:
                self.steady_strain = s0
                self.detect_strain = strain  # profiles and g(r, theta) accumulate from here
                self.reset_accumulators()
        if self.steady_strain is not None and strain >= self.steady_strain:
            self.accumulate(sim)
        elif self.steady_strain is None and strain >= 0.5 * self.strain_end:
            # not steady (yet): profiles and g still average the second half of the run, which
            # results() then reports together with end_reason saying steady state was not found
            self.accumulate(sim)
        return out

    def _moment(self, y, vx):
        """Per-mass share of Q = sum m [(y - H/2) v_x - gamma_dot y^2 / 2] (see storage())."""
        return (y - 0.5 * self.H) * vx - 0.5 * self.gd * y * y

    def storage(self, sel):
        """(dQ/dt) / (mu_f gamma_dot L H) over the rows sel: what the cell stored in a window.

        The momentum balance of the whole cell, exact for pairwise forces: the mean of the two
        walls' stresses times L H equals the volume-averaged stress of Eq. 20 (pair virial,
        stresslets, Reynolds stresses of u - gamma_dot y) plus dQ/dt. Q changes while the gap
        profile or the grains' layering still evolve (x momentum moving across the gap); over a
        long steady average dQ/dt -> 0 (a boundary term, ~ 1/window), over a CI window it need
        not: mu_r_wall - (mu_r_bulk + storage) is then the error of the bulk measure alone.
        Rows are step-end states, the means sampled ones, so the closure holds to the sampling;
        a grain's spin enters Q as -omega I/2, exact for disks (J_yy of other shapes turns).
        """
        strain = np.asarray(self.series["strain"])[sel]
        q = np.asarray(self.series["momentum_moment"])[sel]
        if len(strain) < 2 or strain[-1] <= strain[0]:
            return math.nan
        return float((q[-1] - q[0]) / ((strain[-1] - strain[0]) * self.mu_f * self.L * self.H))

    def accumulate(self, sim):
        s = sim.solver
        a = s.p.a
        nl = self.n_layers
        fluid = a["kind"] == FLUID
        loc = np.concatenate(profiles.fluid_layer_sums(a["y"][fluid], a["vx"][fluid], a["mass"][fluid],
                                                       self.dp, self.H, nl))
        loc = s.allreduce_sum(loc).reshape(3, nl)
        acc = self.acc
        for k, v in zip(profiles.FIELDS[:3], loc):
            acc[k] += v
        g = s.grains
        if g is not None and g.n and self.outline is not None:
            area, mom = profiles.grain_layer_sums(self.outline, self.shape_area,
                                                  g.pos, g.angle, g.shape_centre, g.vel[:, 0],
                                                  g.omega, self.H, nl)
            acc["grain_area"] += area
            acc["grain_momentum"] += mom
        if g is not None and g.n > 1:
            counts, below = pairs.pair_counts(g.pos, g.period_x, self.r_edges, self.n_theta)
            acc["pair"] += counts
            acc["pair_below"] += below
            acc["centre_heights"] += np.histogram(np.clip(g.pos[:, 1], *self.band), N_HEIGHTS,
                                                  range=self.band)[0]
            acc["centres"] += g.n
        acc["samples"] += 1.0

    def pair_distribution(self):
        """g(r, theta) over all shells, the contact shell, the paper's 2R-2.1R shell and g(r)."""
        acc = self.acc
        ns = acc["samples"][0]
        th = (np.arange(self.n_theta) + 0.5) * 180.0 / self.n_theta
        out = {"theta_deg": th, "r_edges": self.r_edges / self.R, "counts": acc["pair"]}
        if ns > 0 and acc["centres"][0] > 0:
            lo, hi = self.band
            yc = lo + (np.arange(N_HEIGHTS) + 0.5) * (hi - lo) / N_HEIGHTS
            expected = pairs.expected_counts(yc, lo, hi, self.L, self.r_edges, self.n_theta,
                                             n_centres=acc["centres"][0] / ns,
                                             weights=acc["centre_heights"])
        else:
            expected = np.full_like(acc["pair"], np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = acc["pair"] / expected
            g_r = acc["pair"].sum(axis=1) / expected.sum(axis=1)
        out.update({"expected": expected, "g_r_theta": g, "g_r": g_r, "g_contact": g[0],
                    "g": g[1] if len(g) > 1 else np.full(self.n_theta, np.nan),
                    "pairs_below_r_min": acc["pair_below"]})
        return out

    # -- stopping ---------------------------------------------------------------------------
    def should_stop(self, sim):
        if not self.steady_detect or self.steady_strain is None:
            return None
        if sim.t * self.gd >= self.detect_strain + self.strain_window:
            return (f"steady state from strain {self.steady_strain:.3g} (detected at "
                    f"{self.detect_strain:.3g}) plus an averaging window of {self.strain_window:g}")
        return None

    # -- results ----------------------------------------------------------------------------
    def results(self, end_reason):
        strain = np.asarray(self.series["strain"])
        if self.steady_strain is not None:
            sel = strain >= self.steady_strain
        else:  # never steady: average the second half and say so
            sel = strain >= 0.5 * strain[-1] if len(strain) else strain.astype(bool)
        summary = {}
        ss = strain[sel]
        step = float((ss[-1] - ss[0]) / (len(ss) - 1)) if len(ss) > 1 else math.nan
        est = {}
        for k in STRESS_KEYS:
            est[k] = mean_estimate(np.asarray(self.series[k])[sel])
            summary.update(mean_fields(k, est[k], step))
        z, ok = agree(est["mu_r_wall"], est["mu_r_bulk"])
        summary["mu_r_wall_bulk_z"] = z
        summary["mu_r_wall_bulk_agree"] = ("undetermined (a series too short for its correlation time)"
                                           if math.isnan(z) else "yes" if ok else "no")
        summary["steady_strain"] = self.steady_strain if self.steady_strain is not None else math.nan
        summary["stress_storage"] = self.storage(sel)
        summary["mu_r_bulk_plus_storage"] = summary["mu_r_bulk_mean"] + summary["stress_storage"]
        if self.steady_strain is not None:
            summary["end_reason"] = end_reason
        elif self.steady_detect:
            summary["end_reason"] = f"{end_reason} (steady state not detected: means over the second half)"
        else:
            summary["end_reason"] = f"{end_reason} (steady-state detection off: means over the second half)"
        acc = self.acc
        prof = profiles.profiles_from_sums(acc, acc["samples"][0], self.L, self.H, self.rho_f,
                                           self.gd * self.H)
        pair = self.pair_distribution()
        summary["profile_samples"] = int(acc["samples"][0])
        summary["pairs_below_r_min"] = int(acc["pair_below"][0])
        return summary, prof, pair

    def finalize(self, sim, run_file, end_reason):
        summary, prof, pair = self.results(end_reason)
        f = run_file.f
        d = f["diagnostics"]
        sg = d.require_group("summary")
        for k, v in summary.items():
            sg.attrs[k] = v
        for k, v in sim.scene.info.items():
            if k in ("phi_nominal", "phi_realised", "Re_p", "density_ratio", "Ba", "Ba_nominal",
                     "gamma_dot", "shape", "AR", "CV", "R", "n_grains"):
                sg.attrs[k] = v
        for name, group in (("profiles", prof), ("pair", pair)):
            if name in d:
                del d[name]
            gg = d.create_group(name)
            for k, v in group.items():
                gg.create_dataset(k, data=np.asarray(v, dtype=float))

    # -- checkpoint -------------------------------------------------------------------------
    def state_arrays(self):
        out = {"series_" + k: np.asarray(v, dtype=float) for k, v in self.series.items()}
        out.update({"acc_" + k: v for k, v in self.acc.items()})
        out["steady"] = np.array([math.nan if self.steady_strain is None else self.steady_strain,
                                  self.detect_strain])
        return out

    def load_state_arrays(self, rep):
        for k in list(self.series):
            if "series_" + k in rep:
                self.series[k] = list(np.asarray(rep["series_" + k], dtype=float))
        saved = {k: np.asarray(rep.get("acc_" + k, []), dtype=float) for k in self.acc}
        if all(v.shape == self.acc[k].shape for k, v in saved.items()):
            self.acc = {k: v.copy() for k, v in saved.items()}
        # else: a checkpoint of another layout (older code): the sums restart from here
        st = np.asarray(rep.get("steady", [math.nan, 0.0]), dtype=float)
        self.steady_strain = None if math.isnan(st[0]) else float(st[0])
        self.detect_strain = float(st[1]) if len(st) > 1 else 0.0
