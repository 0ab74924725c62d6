# Validation scenes of the seed paper (Sec. III) as one campaign: the start-up Couette and
# Poiseuille flows (Morris et al. 1997) and the hydrostatic tank at three resolutions each
# (convergence), a grain-grain collision, a disk and an ellipse in shear flow, a settling disk.
# Every scene writes its own analytic comparison into run.h5; this campaign only runs them.
#   hpc-sphdem campaign submit campaigns/validation.yaml [--local]
campaign: validation
description: "Sec. III validation scenes: channel flows and the hydrostatic tank at 3 resolutions, grain scenes"
base:
  scene: couette
  output: {snapshots: 10}
blocks:
  - name: couette
    set: {scene: couette}
    axes: {resolution.n: [20, 40, 80]}
  - name: poiseuille
    set: {scene: poiseuille}
    axes: {resolution.n: [20, 40, 80]}
  - name: hydrostatic
    set: {scene: hydrostatic}
    axes: {resolution.n: [20, 40, 80]}
  - name: collision
    set: {scene: collision}
    axes: {params.speed: [0.05, 0.1]}
  - name: shear
    cases:
      - {scene: shear_disk}
      - {scene: shear_ellipse}
  - name: settling
    set: {scene: settling_disk}
    axes: {params.density_ratio: [1.5, 2.65]}
  # paper-size settling benchmarks (hpc_sphdem/validation/scenes/{dkt,ellipse_settling}_full.yaml)
  - name: dkt_full
    set: {scene: dkt, resolution.n: 40, output.snapshots: 16, output.timeseries_every: 10}
  - name: ellipse_settling_full
    set: {scene: ellipse_settling, resolution.n: 104, output.snapshots: 16, output.timeseries_every: 20}
  # The paper's benchmarks at full size, exactly the scenes of `hpc-sphdem validate --full`
  # (hpc_sphdem/validation/scenes/<name>_full.yaml + the benchmark's cases; tests/
  # test_validation_framework.py keeps them in sync). Evaluate the finished runs with the
  # benchmark modules (hpc_sphdem/validation/<name>.py).
  - name: cylinder_array_full
    set: {scene: cylinder_array, sph.cfl: 0.5, sph.viscous_dt_factor: 0.0625, output.snapshots: 2, output.timeseries_every: 20, output.progress_every_s: 60}
    cases:
    - {label: cylinder_array n40, resolution.n: 40}
    - {label: cylinder_array n60, resolution.n: 60}
    - {label: cylinder_array n80, resolution.n: 80}
    - {label: cylinder_array phi0.28, resolution.n: 60, params.R: 0.03}
    - {label: cylinder_array phi0.50, resolution.n: 60, params.R: 0.04}
  - name: pair_shear_full
    set: {scene: pair_shear, resolution.n: 600, params.Re_p: 0.0288, params.Lx: 0.5, params.t_strain: 80, output.snapshots: 20,
      output.timeseries_every: 50, output.progress_every_s: 120}
    cases:
    - {label: pair_shear Ly0.02, params.Ly: 0.02}
    - {label: pair_shear Ly0.04, params.Ly: 0.04}
    - {label: pair_shear Ly0.06, params.Ly: 0.06}
    - {label: pair_shear Ly0.08, params.Ly: 0.08}
    - {label: pair_shear Ly0.10, params.Ly: 0.1}
  - name: sunflower_flow_full
    set: {scene: sunflower_flow, sph.cfl: 0.5, output.snapshots: 2, output.timeseries_every: 20, output.progress_every_s: 60}
    cases:
    - {label: sunflower_flow coarse, resolution.n: 50}
    - {label: sunflower_flow fine, resolution.n: 100}
    - {label: sunflower_flow paper, resolution.n: 200}
  - name: water_entry_full
    set: {scene: water_entry, resolution.n: 25, time.t_end: 0.5, output.snapshots: 24, output.timeseries_every: 10}
    cases:
    - {label: water_entry rho0.5, params.density_ratio: 0.5}
    - {label: water_entry rho1.0, params.density_ratio: 1.0, time.t_end: 0.35, guards.density_stop: 0.2}
resources:
  ranks: 1
  time: "01:00:00"
  rules:
    - match: {resolution.n: 80}
      set: {ranks: 2, time: "04:00:00"}
    - match: {scene: pair_shear}
      set: {ranks: 4, time: "3-00:00:00"}
    - match: {scene: [cylinder_array, sunflower_flow], resolution.n: 100}
      set: {ranks: 2, time: "04:00:00"}
    - match: {scene: sunflower_flow, resolution.n: 200}
      set: {ranks: 4, time: "12:00:00"}
slurm:
  profile: local
  throttle: 2
local:
  jobs: 2
