"""Campaigns: a parameter matrix (YAML) -> job folders -> Slurm arrays or local mpirun ->
status, resubmit, resume -> aggregated tables and the paper's figures.

Modules: :mod:`.spec` (campaign file), :mod:`.matrix` (expansion), :mod:`.jobs` (folders),
:mod:`.states` (job states), :mod:`.submit` (which jobs to submit), :mod:`.executors` (what runs
them: :mod:`.executors.slurm`, templates, sbatch/squeue/scontrol and the arrays;
:mod:`.executors.local`, mpirun on this machine), :mod:`.environment` (what both need),
:mod:`.task` (array-task side), :mod:`.aggregate`, :mod:`.figures`, :mod:`.html`, :mod:`.cli`.
"""
