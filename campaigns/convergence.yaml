# The paper's Fig. 14 convergence study (issue 20, item 1), reduced to what one machine can run:
# phi 47 %, Re_p 0.15, rho_s/rho_f 2.65, disks. First the resolution at a 24R x 12R cell
# (D/6 ... D/12), then the cell (L = 2H, 24R ... 64R) at D/8. Each job ends at steady state plus
# the averaging window (or at strain 30). The cheapest resolution and cell whose mu_r lies within
# 5 % (or the error bars) of the finest measured sets campaigns/table2_reduced.yaml.
#   hpc-sphdem campaign estimate campaigns/convergence.yaml     # cost first
#   hpc-sphdem campaign submit campaigns/convergence.yaml       # Slurm (or --local)
#   hpc-sphdem aggregate-results campaigns/convergence.yaml
campaign: convergence
description: "Fig. 14: phi 47 %, Re_p 0.15, rho_s/rho_f 2.65; D/6-D/12 at 24R x 12R, then 24R-64R cells at D/8"
base:
  scene: couette_suspension
  params:
    phi: 0.47
    Re_p: 0.15
    density_ratio: 2.65
    shape: {type: disk}
    seed: 1
    strain_end: 30.0
  backend: {threads: 1}
blocks:
  - name: resolution
    set: {params.L_over_R: 24, params.H_over_R: 12}
    axes:
      resolution.n: [6, 8, 10, 12]
  - name: cell
    set: {resolution.n: 8}
    cases:
      - {params.L_over_R: 36, params.H_over_R: 18}
      - {params.L_over_R: 48, params.H_over_R: 24}
      - {params.L_over_R: 64, params.H_over_R: 32}
resources: {ranks: 1, threads: 1, time: "08:00:00"}
