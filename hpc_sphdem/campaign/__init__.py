"""Campaigns: a parameter matrix (YAML) -> job folders -> Slurm arrays or local mpirun ->
status, resubmit, resume -> aggregated tables and the paper's figures.

Modules: :mod:`.spec` (campaign file), :mod:`.matrix` (expansion), :mod:`.jobs` (folders),
:mod:`.states` (job states), :mod:`.slurm` (templates, sbatch/squeue/scontrol),
:mod:`.submit`, :mod:`.task` (array-task side), :mod:`.local` (local executor),
:mod:`.aggregate`, :mod:`.figures`, :mod:`.html`, :mod:`.cli`.
"""
