# CI variant: dp = H/40 (R = 4 dp), Re_p = 1, a periodic length L = 2 (the disturbance of a disk
# between walls decays over ~H, so L = 2 H keeps the pair's interaction): ~1/2000 of the full
# cost. What this resolution supports: see hpc_sphdem/validation/pair_shear.py.
scene: pair_shear
resolution: {n: 80}
params: {Re_p: 1.0, L: 2.0, Lx: 0.5, t_strain: 30}
# dt as validated before issue 18: C = 0.5 on the force and sound limits, viscous limit
# 0.0625 h^2/nu (then 0.5 x 0.125; stable up to 0.1: benchmarks/stability.py --kappa)
sph: {cfl: 0.5}
output: {snapshots: 2, timeseries_every: 20, progress_every_s: 30}
