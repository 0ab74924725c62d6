"""What every process the campaign starts needs to know about its surroundings: where the
checkout is, which inherited variables must not reach a child and how mpirun starts N ranks.
Both executors and the run supervisor (:mod:`hpc_sphdem.launch`) use it, so it imports nothing
of the campaign (nor of :mod:`hpc_sphdem.launch`: no loop between the two)."""
from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    """The folder holding the hpc_sphdem package (the checkout in a development install)."""
    import hpc_sphdem
    return Path(hpc_sphdem.__file__).resolve().parent.parent


_MPI_JOB_VARS = ("PMIX_", "OMPI_COMM_WORLD", "OMPI_MCA_orte_", "OMPI_MCA_ess", "OMPI_MCA_pmix",
                 "OMPI_APP_CTX", "OMPI_NUM_APP_CTX", "OMPI_UNIVERSE_SIZE", "OMPI_FIRST_RANKS",
                 "OMPI_ARGV", "OMPI_COMMAND", "OMPI_FILE_LOCATION", "ORTE_SCHIZO_DETECTION")


def clean_env(env: dict | None = None) -> dict:
    """The environment without the variables of an enclosing MPI job: a process that initialised
    MPI (an mpi4py singleton, a rank) exports PMIX_*/OMPI_* variables to its children, and an
    mpirun started with them exits 1 at once without a word."""
    env = dict(os.environ if env is None else env)
    return {k: v for k, v in env.items() if not k.startswith(_MPI_JOB_VARS)}


def mpirun_prefix(ranks: int) -> list[str]:
    """mpirun's part of the command line of an N-rank run (oversubscribed past the cores)."""
    cmd = ["mpirun", "-n", str(ranks), "--bind-to", "none"]
    if ranks > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    return cmd
