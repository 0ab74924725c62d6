# The seed paper's Table II study reduced to what one 2-core machine can run (issue 20): every
# row of campaigns/table2.yaml (24 disk cases + 10 shape variants = 34 jobs) in a 24R x 12R cell
# at D/8 instead of the paper's 100R x 50R at D/30. Why that size, from the convergence study
# (campaigns/convergence.yaml, docs/table2_reduced/README.md): D/8 is the finest resolution whose
# jobs finish here in well under an hour each; mu_r rose 20 % from D/6 to D/8 at phi 47 %, so the
# absolute mu_r of this campaign is not converged, and docs/table2_reduced/README.md says by how
# much against D/10 and the 36R cell. What it can check is the paper's trends (Sec. IV claims,
# aggregate-results' claims table), each one against its error bars.
#   hpc-sphdem campaign estimate campaigns/table2_reduced.yaml      # cost first
#   hpc-sphdem campaign submit campaigns/table2_reduced.yaml        # the local Slurm (or --local)
#   hpc-sphdem campaign resubmit campaigns/table2_reduced.yaml      # after an interruption
#   hpc-sphdem aggregate-results campaigns/table2_reduced.yaml
campaign: table2_reduced
description: "Table II (24 disk cases + 10 shape variants) at 24R x 12R, D/8, to steady state + averaging window"
base:
  scene: couette_suspension
  params:
    L_over_R: 24
    H_over_R: 12
    shape: {type: disk}
    seed: 1
    steady_detect: true
    strain_end: 30.0                  # the cap: a job ends at steady state + strain_window first
  resolution: {n: 8}
  output: {checkpoint_every_s: 300.0}
  backend: {threads: 1}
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
      - {params.phi: 0.36, params.Re_p: 4.5,   params.density_ratio: 2.65, sph.c0_factor: 15, check: {Ba: 6.44}}
      # phi = 47 %
      - {params.phi: 0.47, params.Re_p: 0.15,  params.density_ratio: 2.65, check: {Ba: 0.34}}
      - {params.phi: 0.47, params.Re_p: 0.225, params.density_ratio: 2.65, check: {Ba: 0.51}}
      - {params.phi: 0.47, params.Re_p: 0.30,  params.density_ratio: 2.65, check: {Ba: 0.68}}
      - {params.phi: 0.47, params.Re_p: 0.375, params.density_ratio: 2.65, check: {Ba: 0.85}}
      - {params.phi: 0.47, params.Re_p: 0.45,  params.density_ratio: 2.65, check: {Ba: 1.03}}
  - name: shapes
    set: {params.phi: 0.36, params.density_ratio: 2.65, params.Re_p: 0.3}
    cases: &shapes
      - {params.shape.type: ellipse,   params.shape.AR: 0.33}
      - {params.shape.type: ellipse,   params.shape.AR: 0.66}
      - {params.shape.type: sunflower, params.shape.CV: 0.91}
      - {params.shape.type: sunflower, params.shape.CV: 0.84}
      - {params.shape.type: sunflower, params.shape.CV: 0.74}
  # Re_p 4.5 (Ba 6.4: inertial grains that close films fast): at c0 = 10 U_w a fluid particle
  # caught between two disks 0.2 dp apart passes the 10 % density guard at strain 0.28 (the
  # disk case, seed 1); at 15 U_w (the guard's own advice, 0.44x the density deviations, 1.5x
  # the steps of these sound-limited cases) the same case runs on
  - name: shapes_inertial
    set: {params.phi: 0.36, params.density_ratio: 2.65, params.Re_p: 4.5, sph.c0_factor: 15}
    cases: *shapes
resources:
  ranks: 1
  threads: 1
  time: "08:00:00"
slurm:
  profile: local
  throttle: 2
  signal_minutes: 5
local:
  jobs: 2
