"""The architecture is a value passed down: CPU(threads), CUDA(device), Distributed(child, comm).

Scenes and physics never branch on where they run; the solver asks the architecture for its
kernel module (``arch.kernels``) and, for Distributed, for its communicator.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class CPU:
    threads: int = 0  # 0: as many as numba allows

    def activate(self) -> None:
        import numba

        n = self.threads or numba.config.NUMBA_NUM_THREADS
        numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))

    @property
    def kernels(self):
        from hpc_sphdem.kernels import cpu

        return cpu

    @property
    def name(self) -> str:
        return "cpu"


@dataclass(frozen=True)
class CUDA:
    device: int | None = None  # None: chosen from the node-local MPI rank

    def activate(self) -> None:
        from numba import cuda

        dev = self.device
        if dev is None:
            local = int(os.environ.get("OMPI_COMM_WORLD_LOCAL_RANK",
                                       os.environ.get("SLURM_LOCALID", "0")))
            ngpu = max(1, len(cuda.gpus)) if cuda.is_available() else 1
            dev = local % ngpu
        cuda.select_device(dev)

    @property
    def kernels(self):
        from hpc_sphdem.kernels import cuda as cuda_kernels

        return cuda_kernels

    @property
    def name(self) -> str:
        return "cuda"


@dataclass(frozen=True)
class Distributed:
    child: Any
    comm: Any = field(default=None, compare=False)

    def __post_init__(self):
        if self.comm is None:
            from mpi4py import MPI

            object.__setattr__(self, "comm", MPI.COMM_WORLD)

    def activate(self) -> None:
        self.child.activate()

    @property
    def kernels(self):
        return self.child.kernels

    @property
    def name(self) -> str:
        return f"distributed({self.child.name}, {self.comm.Get_size()} ranks)"

    @property
    def rank(self) -> int:
        return self.comm.Get_rank()

    @property
    def size(self) -> int:
        return self.comm.Get_size()


def from_config(backend: dict, comm=None):
    """Build the architecture value from the scene's ``backend`` section."""
    child = CPU(backend.get("threads", 0)) if backend["arch"] == "cpu" else CUDA(backend.get("device"))
    return Distributed(child, comm)
