import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_cli(args, cwd=None, env=None, timeout=600, ranks=None):
    """Run the real CLI in a subprocess (under mpirun when ranks is given)."""
    e = dict(os.environ)
    e.setdefault("NUMBA_NUM_THREADS", "1")
    e.update(env or {})
    cmd = [sys.executable, "-m", "hpc_sphdem"] + list(args)
    if ranks:
        cmd = ["mpirun", "-n", str(ranks), "--oversubscribe"] + cmd
    return subprocess.run(cmd, cwd=cwd or ROOT, env=e, capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def cli():
    return run_cli
