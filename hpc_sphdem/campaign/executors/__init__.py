"""Executors: what runs a campaign's jobs, behind one interface (:class:`.base.Executor`).

:mod:`.local` runs them on this machine with mpirun, :mod:`.slurm` submits them as Slurm job
arrays. The two share nothing but the interface and :mod:`..environment`, and import neither
each other nor the CLI; :func:`executor_for` is the one place that tells them apart.
"""
from __future__ import annotations

from .base import Executor

NAMES = ("local", "slurm")


def executor_for(choice) -> Executor:
    """The executor named ``choice`` ("local" or "slurm"), or the one a parsed command line asks
    for: ``--local`` selects the local executor, everything else (status, aggregate) Slurm."""
    name = choice if isinstance(choice, str) else ("local" if getattr(choice, "local", False)
                                                   else "slurm")
    # imported on demand, so that loading one executor never loads the other
    if name == "local":
        from .local import LocalExecutor
        return LocalExecutor()
    if name == "slurm":
        from .slurm import SlurmExecutor
        return SlurmExecutor()
    raise ValueError(f"executor {name!r}: expected one of {', '.join(NAMES)}")
