"""One free disk at mid-gap of a sheared cell: wall stress against 1 + stresslet (Eq. 20).

No contacts, low Re_p: once steady the momentum balance makes mu_r from the walls equal
sigma_f + S_xz / (mu_f gamma_dot L H), sigma_f the fluid's own share of the stress (its pair
moments, diagnostics/rheology.py: stress_fluid), with no analytic constant; Eq. 20 takes
sigma_f = 1, which the discrete fluid only approaches with resolution. Printed: the closed balance
sigma_f + S (a conservation check), 1 + S for the midpoint form (each fluid-grain pair force at
the pair's midpoint, kernels.cpu.pair_moments; what couette_suspension uses) and for the
particle-point form r_k (x) f_k (the earlier measure), over the last third of the run.

    python benchmarks/stresslet_balance.py [--n 6 8 12] [--h-over-d 3] [--re 0.1] [--t-viscous 40]

Measured (2 shared cores, 1 thread, H = L = 3D, Re_p = 0.1, 40 R^2/nu):
    D/6   wall 1.2033  midpoint 1.2072 (+1.9 % of mu_r - 1)  particle point 1.1614 (-20.6 %)   12 s
    D/8   wall 1.1918  midpoint 1.1925 (+0.4 %)               particle point 1.1590 (-17.1 %)   21 s
    D/12  wall 1.1892  midpoint 1.1888 (-0.3 %)               particle point 1.1671 (-11.7 %)   98 s
"""
import argparse
import os
import time

import numpy as np


def disk_balance(n, h_over_d=3.0, re_p=0.1, t_viscous=40.0, every=20, viscosity=None):
    """(wall, midpoint, particle-point, closed) mu_r means over the last third of a shear_disk
    run: the wall stress, 1 + the stresslet (midpoint and particle-point forms), and the
    measured fluid share + the midpoint stresslet."""
    from mpi4py import MPI

    from hpc_sphdem.config import resolve_scene
    from hpc_sphdem.diagnostics.rheology import stresslet_xz
    from hpc_sphdem.kernels import cpu
    from hpc_sphdem.particles import GRAIN
    from hpc_sphdem.simulation import Simulation

    cfg = resolve_scene({"scene": "shear_disk", "resolution": {"n": n}, "dem": {"enabled": False},
                         "params": {"H_over_D": h_over_d, "L_over_H": 1, "Re_p": re_p,
                                    "t_viscous": t_viscous},
                         "output": {"snapshots": 0, "progress_every_s": 0}, "backend": {"threads": 1},
                         **({"sph": {"viscosity": viscosity}} if viscosity else {})})
    sim = Simulation(cfg, None, MPI.COMM_SELF)
    s, g, info = sim.solver, sim.solver.grains, sim.scene.info
    s.flags |= cpu.PAIR_MOMENTS  # shear_disk's own diagnostics do not read the stresslet
    scale = cfg["fluid"]["rho0"] * cfg["fluid"]["nu"] * info["gamma_dot"]
    vs = info["L"] * info["H"] * scale
    rows = []
    while s.t < sim.t_end:
        s.advance()
        if s.step % every == 0:
            wf = s.half_rates.wall_force
            tau = 0.5 * (wf[0, 0] - wf[1, 0]) / info["L"]
            # one grain: the particle-point form is the stresslet without the midpoint moments
            old = g.s_hydro - s.pair_moment[s.p.a["kind"] == GRAIN].sum(0)[None, :]
            fv = s.fluid_virial  # [xx, xy, yx, yy]: its symmetric shear part, as rheology's
            rows.append((tau / scale, 1 + stresslet_xz(g.s_hydro) / vs, 1 + stresslet_xz(old) / vs,
                         (0.5 * (fv[1] + fv[2]) + stresslet_xz(g.s_hydro)) / vs))
    return tuple(np.mean(rows[2 * len(rows) // 3:], axis=0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[6, 8, 12])
    ap.add_argument("--h-over-d", type=float, default=3.0)
    ap.add_argument("--re", type=float, default=0.1)
    ap.add_argument("--t-viscous", type=float, default=40.0)
    a = ap.parse_args()
    for n in a.n:
        t0 = time.time()
        wall, mid, old, closed = disk_balance(n, a.h_over_d, a.re, a.t_viscous)
        print(f"D/{n}: wall {wall:.4f}  fluid share + stresslet {closed:.4f} "
              f"({100 * (closed - wall) / (wall - 1):+.2f} % of mu_r - 1)  "
              f"1 + midpoint {mid:.4f} ({100 * (mid - wall) / (wall - 1):+.1f} %)  "
              f"mu_r - 1)  particle point {old:.4f} ({100 * (old - wall) / (wall - 1):+.1f} %)  "
              f"{time.time() - t0:.0f} s, load {os.getloadavg()[0]:.1f}", flush=True)


if __name__ == "__main__":
    main()
