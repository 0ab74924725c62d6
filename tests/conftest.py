import json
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


# -- parallel runs (pytest-xdist, `-n N --dist loadgroup` from scripts/test.sh) ----------------
_DURATIONS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "durations.json")
SLOW_UNKNOWN_S = 30.0  # a slow-marked test with no measured duration yet


def on_cuda_simulator(body: str, timeout: float = 600):
    """Run ``body`` (Python source, dedented; it gets ``sys.argv[1]``, an .npz path to save its
    arrays to, and this folder and the repository on sys.path) in a child process under the
    Numba CUDA simulator; returns the loaded arrays."""
    import tempfile
    import textwrap

    import numpy as np

    here = os.path.dirname(os.path.abspath(__file__))
    script = f"import sys\nsys.path[:0] = [{ROOT!r}, {here!r}]\n" + textwrap.dedent(body)
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "dev.npz")
        env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_NUM_THREADS="1")
        proc = subprocess.run([sys.executable, "-c", script, out], env=env, capture_output=True,
                              text=True, timeout=timeout)
        assert proc.returncode == 0, proc.stderr[-3000:]
        with np.load(out) as f:
            return dict(f)


def _parallel(config) -> bool:
    # the workers collect (the controller only schedules): a worker's config has workerinput
    return hasattr(config, "workerinput") or bool(getattr(config.option, "numprocesses", None))


def pytest_collection_modifyitems(config, items):
    """Under xdist: the longest tests first (durations measured in CI, tests/durations.json), so
    that no long test starts last and leaves one worker busy alone; the tests of the one local
    Slurm in one group, run one after another by one worker (two at once would queue for its two
    CPUs and race their time limits)."""
    if not _parallel(config):
        return
    try:
        with open(_DURATIONS) as fh:
            measured = json.load(fh)
    except (OSError, ValueError):
        measured = {}
    for item in items:
        if item.get_closest_marker("slurm") is not None:
            item.add_marker(pytest.mark.xdist_group("slurm"))

    def weight(item):
        if item.nodeid in measured:
            return float(measured[item.nodeid])
        return SLOW_UNKNOWN_S if item.get_closest_marker("slow") is not None else 0.0

    slurm_total = sum(weight(i) for i in items if i.get_closest_marker("slurm") is not None)
    # the group goes where its total puts it (xdist schedules a group where its first item is)
    items.sort(key=lambda i: -(slurm_total if i.get_closest_marker("slurm") is not None else weight(i)))
