# A few small suspension jobs that finish in a few minutes on 2 cores (the README's demo):
#   hpc-sphdem campaign submit campaigns/demo.yaml --local      # or without --local: Slurm
#   hpc-sphdem aggregate-results campaigns/demo.yaml            # -> jobs/demo/results/index.html
# The paper's set-up (Table II) scaled down: a 12R x 8R cell, D/dp = 6, 3 strain units, a 10x
# more viscous fluid and softer grains (so that one strain takes ~1000 steps), Re_p and Ba as in
# the paper. Covers every figure of aggregate-results: two phi x two Re_p, a heavy-grain case
# (rho_s/rho_f = 10, on 2 MPI ranks), an ellipse and a sunflower.
campaign: demo
description: "Small couette_suspension jobs (minutes on 2 cores): phi x Re_p, a heavy case, two shapes"
base:
  scene: couette_suspension
  params:
    L_over_R: 12
    H_over_R: 8
    shape: {type: disk}
    density_ratio: 2.65
    seed: 1
    strain_end: 3.0
    steady_detect: false       # a demo: average the last strain_window, no steadiness test
    strain_window: 1.5
  resolution: {n: 6}           # particles across a grain diameter
  fluid: {nu: 1.0e-5}
  dem: {E: 1.0e6}
  output: {snapshots: 2, checkpoint_every_s: 30.0}
  backend: {threads: 1}
blocks:
  - name: disks
    axes:
      params.phi: [0.2, 0.35]
      params.Re_p: [0.15, 0.45]
  - name: variants
    set: {params.phi: 0.35, params.Re_p: 0.45}
    cases:
      - {params.density_ratio: 10, label: "heavy grains (rho_s/rho_f = 10)", resources: {ranks: 2}}
      - {params.shape.type: ellipse, params.shape.AR: 0.66, label: "ellipse AR=0.66"}
      - {params.shape.type: sunflower, params.shape.CV: 0.84, label: "sunflower CV=0.84"}
resources:
  ranks: 1
  threads: 1
  time: "00:20:00"
slurm:
  profile: local
  throttle: 2
  signal_minutes: 2
local:
  jobs: 2
