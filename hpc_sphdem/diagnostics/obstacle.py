"""What the flow-past-a-fixed-body scenes record: drag, torque and the superficial velocity, and
their steady means (cylinder_array, sunflower_flow)."""
from __future__ import annotations

import numpy as np

from hpc_sphdem.diagnostics.base import Diagnostics
from hpc_sphdem.particles import FLUID


def tail_mean(t, v, frac):
    tail = t >= t[-1] * (1.0 - frac)
    return float(v[tail].mean()) if tail.any() else float("nan")


class ObstacleDiagnostics(Diagnostics):
    """Drag on the fixed body and the superficial velocity (fluid volume flux / cell area);
    ``finalize`` stores their means over the last ``tail`` of the run and how much the flux still
    drifted between the last two tenths (the steady-state check)."""

    tail = 0.1

    def __init__(self, cell_area):
        self.cell_area = cell_area

    def row(self, sim, base=None):
        s = sim.solver
        a = s.p.a
        fl = a["kind"] == FLUID
        vol = a["mass"][fl] / a["rho"][fl]
        q = s.allreduce_sum(np.array([float(np.sum(vol * a["vx"][fl])), float(np.sum(vol))]))
        g = s.grains
        return {"drag_x": g.f_hydro[0, 0], "drag_y": g.f_hydro[0, 1], "torque": g.t_hydro[0],
                "u_superficial": q[0] / self.cell_area, "fluid_area": q[1]}

    def finalize(self, sim, run_file, end_reason):
        summ = run_file.f["diagnostics"].require_group("summary")
        summ.attrs["end_reason"] = end_reason
        ts = run_file.f["timeseries"]
        t = ts["t"][...]
        if len(t) < 20:
            return
        for k in ("drag_x", "drag_y", "u_superficial", "fluid_area"):
            summ.attrs[f"{k}_mean"] = tail_mean(t, ts[k][...], self.tail)
        u = ts["u_superficial"][...]
        last = tail_mean(t, u, 0.1)
        before = float(u[(t >= 0.8 * t[-1]) & (t < 0.9 * t[-1])].mean())
        summ.attrs["u_drift"] = abs(last - before) / max(abs(last), 1e-300)
