"""hpc_sphdem: SPH-DEM simulations of grains suspended in a viscous fluid, and campaigns of them."""
import hashlib
import os
import sys

__version__ = "0.1.0"

# the folders whose code the compiled kernels contain (inlined across files)
KERNEL_SOURCES = ("kernels", "sph", "dem", "geometry")


def kernel_source_digest() -> str:
    """A hash of every source file the numba kernels are compiled from."""
    root = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha1()
    for sub in KERNEL_SOURCES:
        folder = os.path.join(root, sub)
        for name in sorted(os.listdir(folder)):
            if name.endswith(".py"):
                h.update(f"{sub}/{name}\0".encode())
                with open(os.path.join(folder, name), "rb") as f:
                    h.update(f.read())
    return h.hexdigest()[:16]


def _key_numba_cache() -> None:
    """numba keys a cached kernel on its own file's time stamp only, but ours inline code from
    other files (kernels/rows.py, sph/pair_body.py, the formulas): an edit there, or a `git pull`,
    would leave stale machine code in use. So a $NUMBA_CACHE_DIR is divided into one folder per
    version of the kernel sources (src-<digest>), the same for every process of a run (children
    inherit the base in $HPC_SPHDEM_NUMBA_CACHE_BASE; a NUMBA_CACHE_DIR set anew is a new base)."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if not given:
        return
    base = os.environ.get("HPC_SPHDEM_NUMBA_CACHE_BASE")
    if not (base and os.path.basename(given).startswith("src-")
            and os.path.dirname(os.path.abspath(given)) == os.path.abspath(base)):
        base = given
    keyed = os.path.join(base, "src-" + kernel_source_digest())
    os.environ["HPC_SPHDEM_NUMBA_CACHE_BASE"] = base
    os.environ["NUMBA_CACHE_DIR"] = keyed
    if "numba" in sys.modules:  # numba read the variable at its import: tell its config too
        from numba.core import config
        config.CACHE_DIR = keyed


_key_numba_cache()
