"""Results do not depend on whether numba compiled a kernel in this process or loaded it from
its on-disk cache (issue 16, item 7).

The cause was LLVM's 'reassoc' fast-math flag (part of ``fastmath=True``): the JIT-compiled code
and the object code numba's cache stores are optimised separately, and with reassociation they
may sum in different orders (measured here: the last bits of a prange sum differ between the
first, compiling, process and the second, cached, one; with every other fast-math flag they do
not). The CPU kernels now use ``kernels.cpu.FASTMATH``, which leaves 'reassoc' out; this test
compiles a pair-loop-like kernel with those flags in a fresh process with an empty cache, loads
it from the cache in a second one, and requires the same bits. The full solver's crash-resume
check with a cold cache is benchmarks/crash_resume_cold_cache.py (tests below, marked slow)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import ROOT

from hpc_sphdem.kernels import cpu

KERNEL = r"""
import math, sys
import numpy as np
from numba import njit, prange
from hpc_sphdem.kernels.cpu import FASTMATH

FLAGS = FASTMATH if sys.argv[1] == "project" else True

@njit(cache=True, parallel=True, fastmath=FLAGS)
def pair_sums(x, y, out):
    n = x.shape[0]
    for i in prange(n):
        s = 0.0
        for k in range(1, 48):  # a neighbour loop: sums of products with a kernel-like weight
            j = (i + 7 * k) % n
            r2 = (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2
            s += x[j] * y[i] / (1.0 + r2) - math.exp(-r2) * math.sqrt(r2 + 1e-3)
        out[i] = s

rng = np.random.default_rng(7)
x, y = rng.random(50_003), rng.random(50_003)
out = np.empty_like(x)
pair_sums(x, y, out)
print(out.tobytes().hex())
"""


def _twice(flags, cache_dir):
    """The kernel's output bytes from a process that compiles it and one that loads it."""
    cache_dir.mkdir(parents=True)
    script = cache_dir.parent / "pair_sums.py"  # numba caches functions of files only
    script.write_text(KERNEL)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), NUMBA_NUM_THREADS="1", PYTHONPATH=ROOT)
    runs = [subprocess.run([sys.executable, str(script), flags], env=env, capture_output=True,
                           text=True, timeout=300) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert any(cache_dir.rglob("*.nbi")), "the first process wrote no cache"
    return runs[0].stdout, runs[1].stdout


def test_the_kernels_fastmath_flags_give_the_same_bits_compiled_or_cached(tmp_path):
    compiled, cached = _twice("project", tmp_path / "cache")
    assert compiled == cached


def test_fastmath_flags_leave_out_reassociation():
    assert "reassoc" not in cpu.FASTMATH and "fast" not in cpu.FASTMATH
    # every CPU kernel that asked for fast math uses these flags, none the full fastmath=True
    src = open(cpu.__file__).read()
    assert "fastmath=True" not in src and src.count("fastmath=FASTMATH") >= 7


@pytest.mark.slow
@pytest.mark.mpi
def test_crash_resume_with_a_cold_cache_is_bit_identical(tmp_path):
    """SIGKILLs at random points, resumed, against an uninterrupted run; the numba cache empty
    at the start; 2 ranks, so halos and migration are in it (`--ranks 1 2` on the command line
    does both: 1 rank adds ~150 s of compiling in CI for no code path of its own)."""
    r = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "crash_resume_cold_cache.py"),
                        "--ranks", "2", "--kills", "2", "--steps", "100", "--keep", str(tmp_path)],
                       cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("bit-identical") == 1, r.stdout  # one line per rank count


def test_an_edit_to_an_inlined_source_gets_a_new_cache_folder(tmp_path):
    """numba's cache checks only the time stamp of the file a kernel is defined in, but the pair
    loops inline kernels/rows.py, sph/pair_body.py and the formulas: hpc_sphdem divides
    $NUMBA_CACHE_DIR into one folder per version of those sources, so an edit there compiles
    anew instead of loading stale machine code. Children of a run share the parent's folder."""
    import shutil

    copy = tmp_path / "pkg"
    shutil.copytree(os.path.join(ROOT, "hpc_sphdem"), copy / "hpc_sphdem",
                    ignore=shutil.ignore_patterns("__pycache__"))
    probe = ("import subprocess, sys, hpc_sphdem; from numba.core import config; print(config.CACHE_DIR); "
             "print(subprocess.run([sys.executable, '-c', 'import hpc_sphdem; from numba.core import config; "
             "print(config.CACHE_DIR)'], capture_output=True, text=True).stdout.strip())")

    def folders():
        env = dict(os.environ, PYTHONPATH=str(copy), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
        env.pop("HPC_SPHDEM_NUMBA_CACHE_BASE", None)
        out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                             check=True, cwd=tmp_path).stdout.split()
        return out[0], out[1]

    before, child = folders()
    assert before == child and os.path.dirname(before) == str(tmp_path / "cache")
    rows = copy / "hpc_sphdem" / "kernels" / "rows.py"
    rows.write_text(rows.read_text() + "\n# an edit\n")
    after, _ = folders()
    assert after != before and os.path.dirname(after) == str(tmp_path / "cache")
