# Site profile: the single-node Slurm on localhost (scripts/slurm_start.sh; partition "debug",
# MpiDefault=pmix so srun starts OpenMPI ranks). Used by the tests and the README's demo.
# {python} is the interpreter running `hpc-sphdem`, {project_root} the checkout holding hpc_sphdem/.
name: local
partition: debug
account: null
qos: null
launcher: srun                   # srun | mpirun
srun_args: "--kill-on-bad-exit=1"
mpirun_args: "--bind-to none"
python: "{python}"
run_command: "{python} -m hpc_sphdem run"
setup:
  - 'cd {project_root}'
env:
  PYTHONPATH: "{project_root}"
  OMPI_ALLOW_RUN_AS_ROOT: "1"
  OMPI_ALLOW_RUN_AS_ROOT_CONFIRM: "1"
  OMPI_MCA_mpi_yield_when_idle: "1"   # waiting ranks yield the core: a shared 2-core box stays usable
throttle: 2                      # 2 cores: at most two array tasks at once
signal_minutes: 1
gpu_directive: "--gres=gpu:{gpus}"
extra_directives: []
