# CI variant: the CI cases (sunflower_flow.py CI_CASES) run L/dp = 32 and 48
scene: sunflower_flow
# dt as validated before issue 18: C = 0.5 on the force and sound limits, viscous limit
# 0.0625 h^2/nu (then 0.5 x 0.125; stable up to 0.1: benchmarks/stability.py --kappa)
sph: {cfl: 0.5}
output: {snapshots: 1, timeseries_every: 20, progress_every_s: 30}
