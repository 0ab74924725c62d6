# Site profile: an example HPC cluster with CPU and GPU partitions, software from environment
# modules and a project virtual environment. Copy it, adapt names, pass `--profile NAME`.
name: example-cluster
partition: compute
gpu_partition: gpu               # used when a job asks for GPUs
account: proj-sphdem
qos: normal
launcher: srun
srun_args: "--kill-on-bad-exit=1 --cpu-bind=cores"
mpirun_args: ""
python: python
run_command: "hpc-sphdem run"
setup:
  - module purge
  - module load gcc/12.2.0 openmpi/4.1.5 hdf5/1.14.1-mpi python/3.11.5
  - source "$HOME/venvs/hpc_sphdem/bin/activate"
env:
  HDF5_USE_FILE_LOCKING: "FALSE"
throttle: 50
signal_minutes: 10
gpu_directive: "--gpus-per-task=1"
extra_directives:
  - "--mail-type=FAIL"
