# Full size: cases L/dp = 50, 100 and 200 (the paper's dp = 0.5 mm)
scene: sunflower_flow
sph: {cfl: 0.5}
output: {snapshots: 2, timeseries_every: 20, progress_every_s: 60}
