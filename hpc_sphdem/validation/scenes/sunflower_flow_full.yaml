# Full size: cases L/dp = 50, 100 and 200 (the paper's dp = 0.5 mm)
scene: sunflower_flow
# dt as validated before issue 18: C = 0.5 on the force and sound limits, viscous limit
# 0.0625 h^2/nu (then 0.5 x 0.125; stable up to 0.1: benchmarks/stability.py --kappa)
sph: {cfl: 0.5}
output: {snapshots: 2, timeseries_every: 20, progress_every_s: 60}
