"""What the grain scenes record as they run: grain 0's (and 1's) history, and per scene the
collision's restitution and contact time, the momentum budget, the settling stop, the water
entry's depth, the sheared pair's outcome. Each is a :class:`~hpc_sphdem.diagnostics.base.Diagnostics`;
the scenes attach one, the run loop calls it (simulation.py), nothing here runs the solver."""
from __future__ import annotations

import math

import numpy as np

from hpc_sphdem.diagnostics.base import Diagnostics
from hpc_sphdem.particles import FLUID


class GrainDiagnostics(Diagnostics):
    """Time series of grain 0 (position, velocity, angle, spin) and steady means at the end."""

    def __init__(self, gamma_dot=None):
        self.gamma_dot = gamma_dot

    def row(self, sim, base=None):
        g = sim.solver.grains
        row = {"grain_x": g.pos[0, 0], "grain_y": g.pos[0, 1], "grain_vx": g.vel[0, 0],
               "grain_vy": g.vel[0, 1], "grain_angle": g.angle[0], "grain_omega": g.omega[0]}
        if g.n > 1:
            row.update({"grain1_x": g.pos[1, 0], "grain1_y": g.pos[1, 1], "grain1_vx": g.vel[1, 0],
                        "grain1_vy": g.vel[1, 1]})
        if self.gamma_dot:
            # Omega* > 0 for a grain turning with the shear (clockwise for du/dy > 0)
            row["omega_star"] = -g.omega[0] / self.gamma_dot
        return row

    def finalize(self, sim, run_file, end_reason):
        f = run_file.f
        summ = f["diagnostics"].require_group("summary")
        summ.attrs["end_reason"] = end_reason
        ts = f["timeseries"]
        if self.gamma_dot and "omega_star" in ts:
            w = ts["omega_star"][...]
            t = ts["t"][...]
            tail = t >= t[-1] * 0.6
            if tail.sum() >= 2:
                summ.attrs["omega_star_mean"] = float(w[tail].mean())
                summ.attrs["omega_star_sem"] = float(w[tail].std(ddof=1) / math.sqrt(tail.sum()))


class CollisionDiagnostics(GrainDiagnostics):
    def __init__(self, v_in):
        super().__init__(None)
        self.v_in = v_in
        self.t_first = None
        self.t_last = None

    def row(self, sim, base=None):
        g = sim.solver.grains
        touching = bool(np.abs(g.f_contact).max() > 0)
        if touching:
            if self.t_first is None:
                self.t_first = sim.t
            self.t_last = sim.t
        r = super().row(sim, base)
        r["in_contact"] = float(touching)
        return r

    def finalize(self, sim, run_file, end_reason):
        super().finalize(sim, run_file, end_reason)
        g = sim.solver.grains
        summ = run_file.f["diagnostics"]["summary"]
        v_out = g.vel[1, 0] - g.vel[0, 0]
        summ.attrs["restitution"] = float(v_out / self.v_in)
        if self.t_first is not None:
            summ.attrs["contact_duration"] = float(self.t_last - self.t_first)


class MomentumDiagnostics(GrainDiagnostics):
    """Adds the total linear momentum, fluid (m v) + grains (M V), and the largest single momentum."""

    def row(self, sim, base=None):
        s = sim.solver
        a = s.p.a
        fl = a["kind"] == FLUID
        m = a["mass"][fl]
        px, py = m * a["vx"][fl], m * a["vy"][fl]
        pmax = float(np.sqrt(px * px + py * py).max()) if fl.any() else 0.0
        # grain state is replicated: rank 0 adds it once
        vec = np.array([px.sum(), py.sum()])
        if s.comm.Get_rank() == 0:
            vec += (s.grains.mass[:, None] * s.grains.vel).sum(0)
        vec = s.allreduce_sum(vec)
        g = s.grains
        pmax = max(s.allreduce_max(pmax), float((g.mass * np.hypot(g.vel[:, 0], g.vel[:, 1])).max()))
        r = super().row(sim, base)
        r.update({"momentum_x": vec[0], "momentum_y": vec[1], "momentum_max_particle": pmax,
                  "contact_force_max": float(np.abs(g.f_contact).max())})
        return r


class SettlingDiagnostics(GrainDiagnostics):
    """Grain 0 (and grain 1) positions, velocities, angles and spins in the time series; the run
    ends early once every grain centre is below ``stop_y`` (the rest would be the approach to
    the floor, which no benchmark compares)."""

    def __init__(self, stop_y=None):
        super().__init__(None)
        self.stop_y = stop_y

    def should_stop(self, sim):
        if self.stop_y is not None and np.all(sim.solver.grains.pos[:, 1] < self.stop_y):
            return "reached_stop_height"
        return None

    def row(self, sim, base=None):
        r = super().row(sim, base)
        g = sim.solver.grains
        if g.n > 1:
            r["grain1_angle"] = g.angle[1]
            r["grain1_omega"] = g.omega[1]
        return r


class EntryDiagnostics(GrainDiagnostics):
    def __init__(self, surface, radius):
        super().__init__()
        self.surface = surface
        self.radius = radius

    def row(self, sim, base=None):
        row = super().row(sim, base)
        s = sim.solver
        row["depth"] = self.surface - (row["grain_y"] - self.radius)
        row["fluid_escaped"] = float(s.allreduce_sum([float(s.n_escaped)])[0])
        return row


class PairDiagnostics(GrainDiagnostics):
    """Separation of the two disks (x wrapped to the nearest image) and the outcome: 'passed' when
    they have swapped sides along x, 'reversed' when they approached and then receded again
    without passing (disk 0 started at -Lx on the upper side, disk 1 at +Lx below)."""

    def __init__(self, gamma_dot, period, lx, R, stop):
        super().__init__(None)
        self.gd, self.period, self.lx, self.R, self.stop = gamma_dot, period, lx, R, stop
        self.dx_min = math.inf
        self.gap_min = math.inf
        self.outcome = "undecided"

    def _sep(self, g):
        dx = g.pos[1, 0] - g.pos[0, 0]
        dx -= self.period * round(dx / self.period)
        return dx, g.pos[1, 1] - g.pos[0, 1]

    def row(self, sim, base=None):
        g = sim.solver.grains
        r = super().row(sim, base)
        dx, dy = self._sep(g)
        self.dx_min = min(self.dx_min, dx)
        self.gap_min = min(self.gap_min, math.hypot(dx, dy) - 2 * self.R)
        if self.outcome == "undecided":
            if dx < -0.5 * self.lx:
                self.outcome = "passed"
            # a passing pair closes in monotonically; any clear re-opening is the U-turn
            elif dx > 0 and dx > self.dx_min + 0.1 * self.lx:
                self.outcome = "reversed"
        r.update({"dx": dx, "dy": dy, "strain": sim.t * self.gd})
        return r

    def should_stop(self, sim):
        if self.stop and self.outcome != "undecided":
            return self.outcome
        return None

    def state_arrays(self):
        code = {"undecided": 0, "passed": 1, "reversed": 2}[self.outcome]
        return {"pair": np.array([self.dx_min, self.gap_min, code], float)}

    def load_state_arrays(self, rep):
        if "pair" in rep:
            self.dx_min, self.gap_min = float(rep["pair"][0]), float(rep["pair"][1])
            self.outcome = ("undecided", "passed", "reversed")[int(rep["pair"][2])]

    def finalize(self, sim, run_file, end_reason):
        summ = run_file.f["diagnostics"].require_group("summary")
        summ.attrs["end_reason"] = end_reason
        summ.attrs["outcome"] = self.outcome
        summ.attrs["dx_min"] = self.dx_min
        summ.attrs["gap_min"] = self.gap_min
        summ.attrs["strain_end"] = sim.t * self.gd
