# Table II of the seed paper (Sec. IV, "Parameters for suspension flows"): sheared suspensions of
# grains between two walls, L = 2H = 100R, periodic in x, dp = D/30, no gravity.
#   Re_p = 4 R^2 gamma_dot rho_f / mu_f (Eq. 17);  Ba = phi/(1-phi) rho_s/rho_f Re_p (Eq. 18).
# Every row of the table is one case below, with the paper's Ba as a `check`: expansion compares
# it with Ba from the solid fraction the lattice-discretised grains realise (hpc_sphdem.campaign.
# derived; the paper's column implies phi of about 0.137/0.242/0.349/0.464 for 14/25/36/47%).
# The table's bold rows (from Figs. 13, 20, 23, 24, 26, 28): phi = 36 %, rho_s/rho_f = 2.65,
# Re_p = 0.3 and 4.5, with ellipses (AR = 0.33, 0.66) and sunflowers (CV = 0.91, 0.84, 0.74).
# 24 disk cases + 10 shape variants = 34 jobs.
campaign: table2
description: "Seed paper, Table II: 24 (phi, Re_p, rho_s/rho_f) disk cases and 10 grain-shape variants"
base:
  scene: couette_suspension
  params:
    L_over_R: 100
    H_over_R: 50
    shape: {type: disk}
    seed: 1
    steady_detect: true
  resolution: {n: 30}                 # particles across a grain diameter: dp = D/30
blocks:
  - name: disks
    cases:
      # phi = 14 %
      - {params.phi: 0.14, params.Re_p: 0.15,  params.density_ratio: 2.65, check: {Ba: 0.06}}
      - {params.phi: 0.14, params.Re_p: 0.30,  params.density_ratio: 2.65, check: {Ba: 0.13}}
      - {params.phi: 0.14, params.Re_p: 0.45,  params.density_ratio: 2.65, check: {Ba: 0.19}}
      - {params.phi: 0.14, params.Re_p: 0.45,  params.density_ratio: 10,   check: {Ba: 0.73}}
      # phi = 25 %
      - {params.phi: 0.25, params.Re_p: 0.15,  params.density_ratio: 2.65, check: {Ba: 0.13}}
      - {params.phi: 0.25, params.Re_p: 0.15,  params.density_ratio: 10,   check: {Ba: 0.48}}
      - {params.phi: 0.25, params.Re_p: 0.30,  params.density_ratio: 2.65, check: {Ba: 0.25}}
      - {params.phi: 0.25, params.Re_p: 0.30,  params.density_ratio: 10,   check: {Ba: 0.96}}
      - {params.phi: 0.25, params.Re_p: 0.45,  params.density_ratio: 2.65, check: {Ba: 0.38}}
      - {params.phi: 0.25, params.Re_p: 0.45,  params.density_ratio: 10,   check: {Ba: 1.44}}
      # phi = 36 %
      - {params.phi: 0.36, params.Re_p: 0.15,  params.density_ratio: 2.65, check: {Ba: 0.21}}
      - {params.phi: 0.36, params.Re_p: 0.15,  params.density_ratio: 10,   check: {Ba: 0.81}}
      - {params.phi: 0.36, params.Re_p: 0.225, params.density_ratio: 2.65, check: {Ba: 0.32}}
      - {params.phi: 0.36, params.Re_p: 0.30,  params.density_ratio: 2.65, check: {Ba: 0.43}}
      - {params.phi: 0.36, params.Re_p: 0.30,  params.density_ratio: 10,   check: {Ba: 1.62}}
      - {params.phi: 0.36, params.Re_p: 0.375, params.density_ratio: 2.65, check: {Ba: 0.54}}
      - {params.phi: 0.36, params.Re_p: 0.45,  params.density_ratio: 2.65, check: {Ba: 0.64}}
      - {params.phi: 0.36, params.Re_p: 0.45,  params.density_ratio: 10,   check: {Ba: 2.43}}
      - {params.phi: 0.36, params.Re_p: 4.5,   params.density_ratio: 2.65, check: {Ba: 6.44}}
      # phi = 47 %
      - {params.phi: 0.47, params.Re_p: 0.15,  params.density_ratio: 2.65, check: {Ba: 0.34}}
      - {params.phi: 0.47, params.Re_p: 0.225, params.density_ratio: 2.65, check: {Ba: 0.51}}
      - {params.phi: 0.47, params.Re_p: 0.30,  params.density_ratio: 2.65, check: {Ba: 0.68}}
      - {params.phi: 0.47, params.Re_p: 0.375, params.density_ratio: 2.65, check: {Ba: 0.85}}
      - {params.phi: 0.47, params.Re_p: 0.45,  params.density_ratio: 2.65, check: {Ba: 1.03}}
  - name: shapes
    set: {params.phi: 0.36, params.density_ratio: 2.65}
    axes:
      params.Re_p: [0.3, 4.5]
    cases:
      - {params.shape.type: ellipse,   params.shape.AR: 0.33}
      - {params.shape.type: ellipse,   params.shape.AR: 0.66}
      - {params.shape.type: sunflower, params.shape.CV: 0.91}
      - {params.shape.type: sunflower, params.shape.CV: 0.84}
      - {params.shape.type: sunflower, params.shape.CV: 0.74}
resources:
  ranks: 16
  threads: 2
  time: "24:00:00"
  rules:
    - match: {params.phi: 0.47}                 # densest packings: most contacts, smallest dt
      set: {time: "36:00:00"}
    - match: {params.Re_p: 4.5}                 # 10x the shear rate: 10x the steps per strain
      set: {ranks: 32, time: "48:00:00"}
slurm:
  profile: example-cluster
  throttle: 8
  signal_minutes: 10
