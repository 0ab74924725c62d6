# CI variant of the DKT benchmark: the paper's box and disks at dp = D/8 (the paper: D/40), the
# pair on one vertical line (no offset) up to 0.22 s: drafting, kissing and both peak fall
# speeds (the reference's peaks come at 0.165 and 0.204 s), deterministic because the pair keeps
# its mirror symmetry; the tumble needs the symmetry broken, and at D/8 its time is set by the
# discretisation's noise, so only `validate --full` checks it. c0 = 10 x the disks' peak speed
# (0.22 m/s) instead of the fluid's (0.3 m/s): a third fewer steps, fluid Mach 0.12 at D/8.
scene: dkt
resolution: {n: 8}
params: {v_expected: 0.22, offset_over_D: 0.0}
time: {t_end: 0.22}
output: {snapshots: 4, timeseries_every: 5}
