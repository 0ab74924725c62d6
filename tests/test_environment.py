"""The software stack the solver relies on: parallel h5py, mpirun + mpi4py, collective HDF5 I/O,
and (marked ``slurm``) the local Slurm that ``.ci/run`` starts with ``scripts/slurm_start.sh``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

MPI_TIMEOUT = 120  # s, for one mpirun (2 ranks on 2 shared cores start in ~1 s)
SLURM_TIMEOUT = 120  # s, for one tiny job to run to completion


def _mpi_env() -> dict[str, str]:
    """The environment for mpirun, also when .stack/env.sh was not sourced."""
    env = dict(os.environ)
    if os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    return env


def _mpirun() -> str:
    exe = shutil.which("mpirun") or shutil.which("mpiexec")
    assert exe, "mpirun/mpiexec not on PATH: run `bash scripts/setup.sh` and source .stack/env.sh"
    return exe


def _run_mpi(script: str, tmp_path: Path, nranks: int = 2) -> str:
    prog = tmp_path / "prog.py"
    prog.write_text(textwrap.dedent(script))
    cmd = [_mpirun(), "-n", str(nranks), sys.executable, str(prog), str(tmp_path)]
    proc = subprocess.run(cmd, cwd=tmp_path, env=_mpi_env(), capture_output=True, text=True,
                          timeout=MPI_TIMEOUT)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(cmd)} exited {proc.returncode}:\n{out}"
    return out


def test_h5py_is_a_parallel_build():
    import h5py

    cfg = h5py.get_config()
    assert cfg.mpi, (
        f"h5py {h5py.__version__} at {h5py.__file__} was built WITHOUT MPI "
        "(a pip install replaced it with the serial wheel?): rerun `bash scripts/setup.sh`")
    assert "mpio" in h5py.registered_drivers()


def test_stack_imports_and_versions():
    import mpi4py
    import numba
    import numpy
    from mpi4py import MPI

    assert MPI.Get_version() >= (3, 1)
    assert tuple(int(x) for x in numpy.__version__.split(".")[:2]) >= (1, 26)
    assert tuple(int(x) for x in numba.__version__.split(".")[:2]) >= (0, 60)
    assert mpi4py.__version__.startswith("4.")


def test_mpirun_two_ranks_allreduce(tmp_path):
    out = _run_mpi("""
        import numpy as np
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
        assert comm.size == 2, comm.size
        send = np.full(1000, comm.rank + 1.0)
        recv = np.empty_like(send)
        comm.Allreduce(send, recv, op=MPI.SUM)          # buffer API, as the solver uses it
        assert np.all(recv == 3.0), recv[:4]
        assert comm.allreduce(comm.rank, op=MPI.MAX) == 1
        print(f"rank {comm.rank}/{comm.size}: ALLREDUCE-OK", flush=True)
    """, tmp_path)
    assert out.count("ALLREDUCE-OK") == 2, out


def test_mpirun_collective_h5py_mpio_write_reads_back(tmp_path):
    out = _run_mpi("""
        import sys
        import h5py
        import numpy as np
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
        rank, size = comm.rank, comm.size
        n_local = 50_000 + 1_000 * rank                 # unequal slices, like a real decomposition
        counts = comm.allgather(n_local)
        start, total = sum(counts[:rank]), sum(counts)
        path = sys.argv[1] + "/collective.h5"
        with h5py.File(path, "w", driver="mpio", comm=comm) as f:
            assert f.driver == "mpio"
            pos = f.create_dataset("pos", (total, 3), dtype="f8")
            ids = f.create_dataset("id", (total,), dtype="i8")
            local = np.arange(start, start + n_local, dtype="i8")
            with pos.collective:
                pos[start:start + n_local] = local[:, None] * np.array([1.0, 2.0, 3.0])
            with ids.collective:
                ids[start:start + n_local] = local
            f.attrs["nranks"] = size
        comm.Barrier()
        if rank == 0:
            with h5py.File(path, "r") as f:             # plain serial read-back
                ids, pos = f["id"][...], f["pos"][...]
                assert f.attrs["nranks"] == size
            expect = np.arange(total)
            assert np.array_equal(ids, expect)
            assert np.array_equal(pos, expect[:, None] * np.array([1.0, 2.0, 3.0]))
            print(f"MPIO-OK {total} rows from {size} ranks", flush=True)
    """, tmp_path)
    assert "MPIO-OK" in out, out


# ------------------------------------------------------------------------------------- Slurm
def _slurm_up() -> tuple[bool, str]:
    try:
        p = subprocess.run(["scontrol", "ping"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"scontrol ping: {exc}"
    msg = ((p.stdout + p.stderr).strip().splitlines() or ["(no output)"])[0]
    return p.returncode == 0 and "is UP" in msg, msg


@pytest.fixture
def slurm():
    up, msg = _slurm_up()
    if not up:
        if os.environ.get("CI") == "true":
            pytest.fail(f"Slurm is down in CI (`scontrol ping`: {msg!r}); .ci/run starts it "
                        "with `bash scripts/slurm_start.sh`")
        pytest.skip(f"local Slurm is not running (`scontrol ping`: {msg!r}); start it with "
                    "`bash scripts/slurm_start.sh` (CI=true makes this a failure)")


def _job_state(job_id: str) -> str:
    p = subprocess.run(["scontrol", "-o", "show", "job", job_id], capture_output=True, text=True,
                       timeout=20)
    for field in p.stdout.split():
        if field.startswith("JobState="):
            return field.split("=", 1)[1]
    return "UNKNOWN"


def _sbatch_and_wait(tmp_path: Path, script: str, *extra: str) -> tuple[str, str]:
    job = tmp_path / "job.sh"
    job.write_text("#!/bin/bash\n" + textwrap.dedent(script))
    out = tmp_path / "slurm-%j.out"
    p = subprocess.run(["sbatch", "--parsable", "-J", "hpc-sphdem-envtest", "-t", "5",
                        f"--chdir={tmp_path}", f"--output={out}", *extra, str(job)],
                       capture_output=True, text=True, env=_mpi_env(), timeout=30)
    assert p.returncode == 0, f"sbatch failed: {p.stdout}{p.stderr}"
    job_id = p.stdout.strip().split(";")[0]
    deadline, state = time.monotonic() + SLURM_TIMEOUT, "PENDING"
    while time.monotonic() < deadline:
        state = _job_state(job_id)
        if state not in ("PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "UNKNOWN"):
            break
        time.sleep(0.2)
    else:
        subprocess.run(["scancel", job_id], capture_output=True)
    log = tmp_path / f"slurm-{job_id}.out"
    text = log.read_text() if log.exists() else "(no output file)"
    assert state == "COMPLETED", f"job {job_id} ended {state}:\n{text}"
    return job_id, text


@pytest.mark.slurm
@pytest.mark.timeout(SLURM_TIMEOUT + 60)
def test_slurm_sbatch_job_completes(slurm, tmp_path):
    _, text = _sbatch_and_wait(tmp_path, """
        echo "job $SLURM_JOB_ID on $(hostname) partition $SLURM_JOB_PARTITION"
        echo SBATCH-OK
    """)
    assert "SBATCH-OK" in text, text


@pytest.mark.slurm
@pytest.mark.timeout(SLURM_TIMEOUT + 60)
def test_slurm_srun_mpi4py_ranks_inside_sbatch(slurm, tmp_path):
    # srun starts the Open MPI ranks through Slurm's PMIx plugin (MpiDefault=pmix)
    _, text = _sbatch_and_wait(tmp_path, f"""
        srun -n 2 {sys.executable} -c "from mpi4py import MPI; c = MPI.COMM_WORLD; \\
        s = c.allreduce(c.rank + 1); assert (c.size, s) == (2, 3), (c.size, s); \\
        print('SRUN-OK', c.rank, c.size, flush=True)"
    """, "-n", "2")
    assert text.count("SRUN-OK") == 2, text
