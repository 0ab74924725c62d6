"""CUDA kernels (numba-cuda): the CPU kernels' loops, one thread a particle, around the very same
formulas of hpc_sphdem.sph.formulas, compiled here with ``cuda.jit(device=True)``.

The module has the names and signatures the solver uses from hpc_sphdem.kernels.cpu
(``cell_sort``, ``extrapolate_solids``, ``velocity_gradient_sps``, ``fluid_rates``, the flag bits,
the params layout, ``empty_params``; the constants are imported from kernels.cpu: one layout).
Each kernel is a ``cuda.grid`` guard around the row body its CPU twin runs in a prange loop
(kernels/rows.py, compiled here with ``_device``), so it performs the CPU's floating-point
operations in the same order over the same neighbours (fluid_rates takes the CPU gather's pair
step and folds its sums every NB_CAP neighbours, as the CPU's two-pass kernel does). On the
Numba CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) each kernel therefore equals the CPU's bit for
bit when the CPU is built without fastmath, and a run agrees with a CPU run to round-off
(tests/test_cuda_sim.py). On a GPU, FMA contraction adds round-off of the same size.
The flags of fluid_rates are compile-time constants: one kernel per set of active terms.

Arrays: every function accepts host numpy arrays (as the solver passes them today) or device
arrays (numba device arrays or anything with ``__cuda_array_interface__``), in any mix. A host
input is copied to the device for the call; a host output is allocated on the device and copied
back into the given array after the launch; a device output stays on the device. A solver that
keeps its particles on the device can call the same functions with no transfer at all. Kernels
are launched with explicit device arrays (never numba's automatic transfer, which copies every
argument back) and without synchronising between launches.

Cell lists on the device (``cell_sort``): an atomic histogram of particles per cell, a chunked
scan of the counts (``chunk_scan``), an atomic scatter, then an insertion sort of each cell's
slice of ``perm`` by particle index, one thread a cell. The sort makes the order (cell, index),
the order of the CPU's serial counting sort, so both backends visit neighbours in the same order,
results do not depend on how the atomics were scheduled, and reruns are bitwise identical.

Device residency: hpc_sphdem.device_solver.DeviceSolver (used for backend.arch=cuda) keeps the
particle arrays on the device for the whole run and calls these functions with device arrays
only, next to the element-wise, compaction, reduction and rigid-body kernels of
kernels.cuda_resident; what still crosses to the host is listed there and counted per run.
Called with host arrays (as the kernel tests do), each function copies its inputs up and its
outputs back.

Precision: float64 by default. ``for_precision("float32")`` (backend.precision=float32) returns
a namespace with the same names in which fluid_rates, the dominant kernel, reads float32
particle fields: positions as offsets from a float64 reference point per cell (x_i = ref_c +
xr_i, xr_i float32), densities as offsets from rho0, so a pair separation x_ij = (ref_ci -
ref_cj) + xr_i - xr_j keeps float32 precision relative to the cell (~1e-7 h), not to the box, and
rho_i - rho_j relative to the density fluctuation, not to rho0. Loads are widened to float64 at
once (the shared formulas carry float64 literals), so this is float32 storage and bandwidth with
float64 arithmetic; the state and the integrator stay float64. The other kernels stay float64.
Its error against float64 (a few 1e-7 of the accelerations) is measured by tests/test_cuda_sim.py
and benchmarks/gpu_check.py.
"""
from __future__ import annotations

import functools
import inspect
import math
import types as _pytypes

import numba
import numpy as np
from numba import cuda

from hpc_sphdem.kernels import cpu as _cpu
from hpc_sphdem.kernels.cpu import (  # noqa: F401  (re-exported: one layout for both backends)
    DENSITY_DIFFUSION, FLUID, GRAIN, HYDROSTATIC_DIFFUSION, LO_SHAO, N_PARAMS, NB_CAP, P_BCOEFF,
    P_C0, P_CI_DP2, P_CS_DP2, P_DELTA, P_ETA2, P_GAMMA, P_GX, P_GY, P_H, P_NU, P_RHO0, SHIFTING,
    SPS, WALL, empty_params)

# the mixed viscous form (Lo & Shao except for pairs with a grain particle); a kernels.cpu
# without it has one viscosity slot and no such bit: then the central form reads P_NU
MIXED_VISCOSITY = getattr(_cpu, "MIXED_VISCOSITY", 0)
P_NU_C = getattr(_cpu, "P_NU_C", P_NU)
# per-row normalisation of the central form (params carries the factors after N_PARAMS)
LOCAL_VISC_NORM = getattr(_cpu, "LOCAL_VISC_NORM", 0)
# the spin form (particle spins: kernels.cpu.SPIN_VISCOSITY)
SPIN_VISCOSITY = getattr(_cpu, "SPIN_VISCOSITY", 0)
# the pairwise no-slip continuation (kernels.cpu.PAIRWISE_WALL; params carries depths, normals)
PAIRWISE_WALL = getattr(_cpu, "PAIRWISE_WALL", 0)
from hpc_sphdem.kernels import rows as _rows_src
from hpc_sphdem.sph import formulas as fm
from hpc_sphdem.sph import pair_body as _pb

try:
    from numba.cuda.core import config as _cuda_config

    SIMULATOR = bool(_cuda_config.ENABLE_CUDASIM)
except ImportError:  # older numba-cuda
    SIMULATOR = bool(getattr(numba.config, "ENABLE_CUDASIM", 0))

try:
    from numba.cuda.cudadrv.devicearray import is_cuda_ndarray as _is_numba_device
except ImportError:  # pragma: no cover
    def _is_numba_device(a):
        return hasattr(a, "copy_to_host")

# threads per block: the simulator starts a Python thread for every thread of a block, the
# padding of the last block included (most of the simulator's time on the tiny test scenes),
# so small blocks there; no kernel uses barriers or shared memory
TPB = 16 if SIMULATOR else 128

_dev_opts = dict(device=True)
if not SIMULATOR and "forceinline" in inspect.signature(cuda.jit).parameters:
    _dev_opts["forceinline"] = True
_ker_opts = {} if SIMULATOR else dict(cache=True)
_spec_opts = {}  # closures over the flags: compiled per flags value, not cached on disk


def _device(fn):
    return cuda.jit(**_dev_opts)(fn)


# the shared physics, compiled for the device
w_kernel = _device(fm.wendland_w)
f_kernel = _device(fm.wendland_f)
pressure_term = _device(fm.pressure_term)
laminar_term = _device(fm.laminar_term)
diffusion_term = _device(fm.diffusion_term)
wendland_f_q = _device(fm.wendland_f_q)
central_viscous_term = _device(fm.central_viscous_term)
sps_stress = _device(fm.sps_stress)
tait_pressure = _device(fm.tait_pressure)
tait_density = _device(fm.tait_density)
shear_moment_term = _device(fm.shear_moment_term)
spin_relative_velocity = _device(fm.spin_relative_velocity)
no_slip_velocity = _device(fm.no_slip_velocity)
spin_torque_term = _device(fm.spin_torque_term)
_builds = {nm: globals()[nm] for nm in _pb.FORMULAS}
_pair_momentum = _device(_pb.rebind(_pb.pair_momentum, **_builds))
_pair_continuity = _device(_pb.rebind(_pb.pair_continuity, **_builds))
position_divergence_term = _device(fm.position_divergence_term)
# the row bodies of the kernels below, the CPU loops' very text (kernels/rows.py)
_rows = _rows_src.build(_device, no_slip_velocity=no_slip_velocity,
                        position_divergence_term=position_divergence_term,
                        shear_moment_term=shear_moment_term, sps_stress=sps_stress,
                        wendland_f=f_kernel, wendland_f_q=wendland_f_q, wendland_w=w_kernel,
                        pair_momentum=_pair_momentum, pair_continuity=_pair_continuity)
(_cell_of, _kernel_scalars, _cell_block, _separation, _surface_geometry, _extrapolate_solid_row,
 _extrapolate_spin_row, _sps_row, _shear_moment_row, _moment_row, _pair_consts, _add_pair,
 _fold_sums, _store_rates, _halo_rates) = (
    _rows[k] for k in ("cell_of", "kernel_scalars", "cell_block", "separation", "surface_geometry",
                       "extrapolate_solid_row", "extrapolate_spin_row", "sps_row",
                       "shear_moment_row", "moment_row", "pair_consts", "add_pair",
                       "fold_sums", "store_rates", "halo_rates"))
_ZERO_SUMS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (ax, ay, drho, gcx, gcy, vsig, spin rate)



# -- transfers -------------------------------------------------------------------------------
def is_device_array(a) -> bool:
    if _is_numba_device(a):
        return True
    return hasattr(a, "__cuda_array_interface__") and not isinstance(a, np.ndarray)


def to_device(a):
    """A device view of ``a``: itself if already on the device, else a copy."""
    if _is_numba_device(a):
        return a
    if hasattr(a, "__cuda_array_interface__") and not isinstance(a, np.ndarray):
        return cuda.as_cuda_array(a)
    return cuda.to_device(np.ascontiguousarray(a))


def to_host(a):
    return a.copy_to_host() if is_device_array(a) else a


class _Call:
    """Device arguments of one call: host inputs go up, host outputs come back at ``done``."""

    __slots__ = ("back",)

    def __init__(self):
        self.back = []

    def inp(self, a):
        return to_device(a)

    def out(self, a):
        """A device array for output ``a`` (every row of it is written by the kernel)."""
        if is_device_array(a):
            return to_device(a)
        d = cuda.device_array(a.shape, a.dtype)
        self.back.append((d, a))
        return d

    def done(self):
        for d, a in self.back:
            if a.size == 0:
                continue
            if a.flags.c_contiguous:
                d.copy_to_host(a)
            else:
                a[...] = d.copy_to_host()
        self.back = []


def _blocks(n):
    return (n + TPB - 1) // TPB


# -- small utility kernels -------------------------------------------------------------------
@cuda.jit(**_ker_opts)
def _fill_k(a, v):
    i = cuda.grid(1)
    if i < a.shape[0]:
        a[i] = v


@cuda.jit(**_ker_opts)
def _copy_k(src, dst, n):
    i = cuda.grid(1)
    if i < n:
        dst[i] = src[i]


@cuda.jit(**_ker_opts)
def _gather_k(src, perm, dst):
    i = cuda.grid(1)
    if i < dst.shape[0]:
        dst[i] = src[perm[i]]


@cuda.jit(**_ker_opts)
def _owned_rows_k(src, perm, nown, dst, to_sorted):
    """The owned rows (perm[s] < nown) between sorted order s and owned order perm[s]: dst[s] =
    src[perm[s]] with to_sorted, else dst[perm[s]] = src[s]."""
    s = cuda.grid(1)
    if s < perm.shape[0]:
        r = perm[s]
        if r < nown:
            if to_sorted:
                dst[s] = src[r]
            else:
                dst[r] = src[s]


def gather(src, perm, out=None):
    """out[s] = src[perm[s]] on the device (the solver's ``arr[perm]``); returns a device array."""
    d_src, d_perm = to_device(src), to_device(perm)
    n = d_perm.shape[0]
    d_out = cuda.device_array(n, d_src.dtype) if out is None else out
    if n:
        _gather_k[_blocks(n), TPB](d_src, d_perm, d_out)
    return d_out


def _owned_rows(src, perm, nown, out, to_sorted):
    d_src, d_perm = to_device(src), to_device(perm)
    n = d_perm.shape[0]
    if n:
        _owned_rows_k[_blocks(n), TPB](d_src, d_perm, nown, out, to_sorted)
    return out


def scatter_rows(src, perm, nown, out):
    """out[perm[s]] = src[s] for perm[s] < nown: sorted rows back to owned order (device)."""
    return _owned_rows(src, perm, nown, out, False)


def gather_owned(src, perm, nown, out):
    """out[s] = src[perm[s]] for the owned rows (perm[s] < nown) of a sorted array, the inverse
    of scatter_rows; the ghost rows are left for a halo refresh."""
    return _owned_rows(src, perm, nown, out, True)


# -- cell lists ------------------------------------------------------------------------------
@cuda.jit(**_ker_opts)
def _cell_hist_k(x, y, x0, y0, inv_cs, ncx, ncy, cell, start):
    i = cuda.grid(1)
    if i < x.shape[0]:
        c = _cell_of(x, y, i, x0, y0, inv_cs, ncx, ncy)
        cell[i] = c
        cuda.atomic.add(start, c + 1, 1)


# Chunked scan: one thread a chunk of SCAN_CHUNK entries (sum; then a serial scan of the chunk
# sums by one thread; then each chunk scans itself from its offset). No barriers, three launches:
# as fast as the tiled scan at cell-list sizes on a GPU, and far cheaper on the simulator.
SCAN_CHUNK = 64 if SIMULATOR else 256


@cuda.jit(**_ker_opts)
def _chunk_k(a, off, m, chunk, sums, scan):
    """Chunk c of a[off : off + m]: its total into sums[c] (scan False), or its inclusive scan
    from the offset sums[c] (scan True)."""
    c = cuda.grid(1)
    if c >= sums.shape[0]:
        return
    lo = c * chunk
    hi = min(lo + chunk, m)
    t = sums[c] if scan else 0
    for i in range(lo, hi):
        t += a[off + i]
        if scan:
            a[off + i] = t
    if not scan:
        sums[c] = t


@cuda.jit(**_ker_opts)
def _serial_exclusive_k(sums):
    if cuda.grid(1) == 0:
        t = 0
        for c in range(sums.shape[0]):
            v = sums[c]
            sums[c] = t
            t += v


def chunk_scan(a, off, m):
    """In-place inclusive scan of the device array a[off : off + m] (integers)."""
    if m <= 0:
        return
    nch = (m + SCAN_CHUNK - 1) // SCAN_CHUNK
    sums = cuda.device_array(nch, np.int64)
    _chunk_k[_blocks(nch), TPB](a, off, m, SCAN_CHUNK, sums, False)
    _serial_exclusive_k[1, 1](sums)
    _chunk_k[_blocks(nch), TPB](a, off, m, SCAN_CHUNK, sums, True)


@cuda.jit(**_ker_opts)
def _scatter_k(cell, fill, perm):
    i = cuda.grid(1)
    if i < cell.shape[0]:
        k = cuda.atomic.add(fill, cell[i], 1)
        perm[k] = i


@cuda.jit(**_ker_opts)
def _sort_cells_k(start, perm, ncell):
    """Insertion sort of each cell's slice of perm: within a cell, ascending particle index."""
    c = cuda.grid(1)
    if c >= ncell:
        return
    a = start[c]
    b = start[c + 1]
    for k in range(a + 1, b):
        v = perm[k]
        j = k - 1
        while j >= a and perm[j] > v:
            perm[j + 1] = perm[j]
            j -= 1
        perm[j + 1] = v


def cell_sort(x, y, x0, y0, inv_cs, ncx, ncy, cell, start, perm):
    """Counting sort of particles by cell (row-major, x fastest); fills cell, start, perm.

    Same result as kernels.cpu.cell_sort: within a cell the particles keep their index order.
    """
    n = x.shape[0]
    ncell = int(ncx) * int(ncy)
    call = _Call()
    d_x, d_y = call.inp(x), call.inp(y)
    d_cell, d_start, d_perm = call.out(cell), call.out(start), call.out(perm)
    _fill_k[_blocks(ncell + 1), TPB](d_start, 0)
    if n:
        _cell_hist_k[_blocks(n), TPB](d_x, d_y, float(x0), float(y0), float(inv_cs), int(ncx),
                                      int(ncy), d_cell, d_start)
        chunk_scan(d_start, 1, ncell)
        fill = cuda.device_array(ncell, d_start.dtype)
        _copy_k[_blocks(ncell), TPB](d_start, fill, ncell)
        _scatter_k[_blocks(n), TPB](d_cell, fill, d_perm)
        _sort_cells_k[_blocks(ncell), TPB](d_start, d_perm, ncell)
    call.done()


# -- solid extrapolation (Adami et al. 2012) -------------------------------------------------
@cuda.jit(**_ker_opts)
def _extrapolate_solids_k(x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell, start, ncx,
                          ncy, params, p_out, vex_out, vey_out):
    i = cuda.grid(1)
    if i < x.shape[0]:
        _extrapolate_solid_row(i, x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell,
                               start, ncx, ncy, params, p_out, vex_out, vey_out)


def extrapolate_solids(x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell, start, ncx,
                       ncy, params, p_out, vex_out, vey_out):
    """Adami, Hu & Adams (2012) wall/solid values; see kernels.cpu.extrapolate_solids."""
    n = x.shape[0]
    if n == 0:
        return
    call = _Call()
    ins = [call.inp(a) for a in (x, y, vx, vy, rho, p, kind, own, acc_x, acc_y, omega, cell, start)]
    outs = [call.out(a) for a in (p_out, vex_out, vey_out)]
    _extrapolate_solids_k[_blocks(n), TPB](*ins, int(ncx), int(ncy), call.inp(params), *outs)
    call.done()


# -- SPS stress ------------------------------------------------------------------------------
@cuda.jit(**_ker_opts)
def _velocity_gradient_sps_k(x, y, vx, vy, rho, mass, kind, own, cell, start, ncx, ncy, params,
                             txx, txy, tyy):
    i = cuda.grid(1)
    if i < x.shape[0]:
        _sps_row(i, x, y, vx, vy, rho, mass, kind, own, cell, start, ncx, ncy, params, txx, txy,
                 tyy)


def velocity_gradient_sps(x, y, vx, vy, rho, mass, kind, own, cell, start, ncx, ncy, params,
                          txx, txy, tyy):
    """SPS stress of each owned fluid particle; see kernels.cpu.velocity_gradient_sps."""
    n = x.shape[0]
    if n == 0:
        return
    call = _Call()
    ins = [call.inp(a) for a in (x, y, vx, vy, rho, mass, kind, own, cell, start)]
    outs = [call.out(a) for a in (txx, txy, tyy)]
    _velocity_gradient_sps_k[_blocks(n), TPB](*ins, int(ncx), int(ncy), call.inp(params), *outs)
    call.done()


# -- local viscosity normalisation (sph.local_viscosity_normalisation) -----------------------
@cuda.jit(**_ker_opts)
def _shear_moment_k(x, y, vol, own, cell, start, ncx, ncy, params, out):
    i = cuda.grid(1)
    if i < x.shape[0]:
        _shear_moment_row(i, x, y, vol, own, cell, start, ncx, ncy, params, out)


def shear_moment(x, y, vol, own, cell, start, ncx, ncy, params, out):
    """M_i of every owned row over its full support; see kernels.cpu.shear_moment."""
    n = x.shape[0]
    if n == 0:
        return
    call = _Call()
    ins = [call.inp(a) for a in (x, y, vol, own, cell, start)]
    o = call.out(out)
    _shear_moment_k[_blocks(n), TPB](*ins, int(ncx), int(ncy), call.inp(params), o)
    call.done()


# -- the spin form's solid spins (SPIN_VISCOSITY) --------------------------------------------


@cuda.jit(**_ker_opts)
def _extrapolate_spin_k(x, y, spin, kind, own, cell, start, ncx, ncy, params, slip, out):
    i = cuda.grid(1)
    if i < x.shape[0]:
        _extrapolate_spin_row(i, x, y, spin, kind, own, cell, start, ncx, ncy, params, slip, out)


def extrapolate_spin(x, y, spin, kind, own, cell, start, ncx, ncy, params, slip, out):
    """A fluid row's spin, a solid's continued from the fluid; see kernels.cpu.extrapolate_spin."""
    n = x.shape[0]
    if n == 0:
        return
    call = _Call()
    ins = [call.inp(a) for a in (x, y, spin, kind, own, cell, start)]
    o = call.out(out)
    _extrapolate_spin_k[_blocks(n), TPB](*ins, int(ncx), int(ncy), call.inp(params),
                                         call.inp(slip), o)
    call.done()


# -- the pair forces' moments (PAIR_MOMENTS): grain stresslets, the fluid's share --------


@cuda.jit(**_ker_opts)
def _pair_moments_k(x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell, start, ncx,
                    ncy, params, lo_shao, mixed, local, use_spin, pairwise, mxx, mxy, myx, myy):
    i = cuda.grid(1)
    if i < x.shape[0]:
        _moment_row(i, x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell, start,
                    ncx, ncy, params, lo_shao, mixed, local, use_spin, pairwise, mxx, mxy, myx,
                    myy)


def pair_moments(x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
                 params, flags, mxx, mxy, myx, myy):
    """The grain and fluid rows' pair-force moments; see kernels.cpu.pair_moments."""
    n = x.shape[0]
    if n == 0:
        return
    call = _Call()
    ins = [call.inp(a) for a in (x, y, vx, vy, vex, vey, spin, rho, p, mass, vol, kind, own, cell,
                                 start)]
    outs = [call.out(a) for a in (mxx, mxy, myx, myy)]
    prm = call.inp(params)
    fl = int(flags)
    local = (fl & LOCAL_VISC_NORM) != 0 and prm.shape[0] > N_PARAMS
    _pair_moments_k[_blocks(n), TPB](*ins, int(ncx), int(ncy), prm, (fl & LO_SHAO) != 0,
                                     (fl & MIXED_VISCOSITY) != 0, local,
                                     (fl & SPIN_VISCOSITY) != 0, (fl & PAIRWISE_WALL) != 0,
                                     *outs)
    call.done()


# -- momentum and continuity -----------------------------------------------------------------
def _terms(flags):
    """pair_body's term switches of a flags value (closure constants of a compiled kernel)."""
    return ((flags & DENSITY_DIFFUSION) != 0, (flags & HYDROSTATIC_DIFFUSION) != 0,
            (flags & SPS) != 0, (flags & SHIFTING) != 0, (flags & LO_SHAO) != 0,
            (flags & MIXED_VISCOSITY) != 0, (flags & LOCAL_VISC_NORM) != 0,
            (flags & SPIN_VISCOSITY) != 0, (flags & PAIRWISE_WALL) != 0)


@functools.lru_cache(maxsize=None)
def _fluid_rates_kernel(flags):
    """_fluid_rates_k with the active terms as compile-time constants (DESIGN.md: specialise
    what a scene uses; fewer registers a thread). One compilation per flags value."""
    terms = _terms(flags)
    use_sps, local, use_spin, pairwise = terms[2], terms[6], terms[7], terms[8]

    @cuda.jit(**_spec_opts)
    def _fluid_rates_k(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
                       params, _flags, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig, spin, dspin):
        """kernels.cpu.fluid_rates + _pair_sums in one pass, in the same order (the same pair
        body, sph/pair_body.py).

        The CPU gathers the accepted neighbours into a buffer of NB_CAP and sums each full buffer
        separately (a = a + sum of the chunk); this loop folds its running sums at the same counts,
        so the additions happen in the same order. (One pass suits the GPU: no per-thread buffer.)
        """
        i = cuda.grid(1)
        if i >= x.shape[0] or _halo_rates(i, own, ax, ay, drho, gcx, gcy, vsig, dspin, use_spin):
            return
        _, inv_h, fk, eta2, support2 = _kernel_scalars(params)
        consts = _pair_consts(params)
        fluid_i = kind[i] == FLUID
        me = _row(i, mass, vol, rho[i], 1.0 / rho[i], rho[i], p, vx, vy, vex, vey, kind, params,
                  spin, txx, txy, tyy, use_sps, local, use_spin, pairwise)
        total = _ZERO_SUMS
        sums = _ZERO_SUMS
        m = 0
        row0, row1, width = _cell_block(cell[i], ncx, ncy)
        for row in range(row0, row1, ncx):
            for j in range(start[row], start[row + width]):
                dx, dy, r2 = _separation(x, y, i, j)
                if r2 >= support2 or j == i:
                    continue
                if not fluid_i and kind[j] != FLUID:
                    continue
                geom = (dx, dy, r2, wendland_f_q(math.sqrt(r2) * inv_h, fk), 1.0 / (r2 + eta2))
                other = _row(j, mass, vol, rho[j], 1.0 / rho[j], rho[j], p, vx, vy, vex, vey, kind,
                             params, spin, txx, txy, tyy, use_sps, local, use_spin, pairwise)
                sums = _add_pair(terms, consts, geom, me, other, sums)
                m += 1
                if m == NB_CAP:
                    total = _fold_sums(total, sums)
                    sums = (0.0, 0.0, 0.0, 0.0, 0.0, sums[5], 0.0)
                    m = 0
        _store_rates(i, _fold_sums(total, sums), ax, ay, drho, gcx, gcy, vsig, dspin, use_spin)

    return _fluid_rates_k


@cuda.jit(**_dev_opts)
def _row(k, mass, vol, rho_k, inv_rho_k, rhod_k, p, vx, vy, vex, vey, kind, params, spin, txx,
         txy, tyy, use_sps, local, use_spin, pairwise):
    """Row k as pair_body's particle tuple (kernels.cpu._row): a solid's viscous velocity is its
    extrapolated one; fields of terms that are off are not read (placeholder arrays)."""
    fluid = kind[k] == FLUID
    c = params[N_PARAMS + k] if local and params.shape[0] > N_PARAMS else 1.0
    sp = spin[k] if use_spin else 0.0
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    if use_sps:
        t0 = txx[k]
        t1 = txy[k]
        t2 = tyy[k]
    wd = 0.0
    wnx = 0.0
    wny = 0.0
    wk = 0.0
    if pairwise and not fluid:
        wd, wnx, wny, wk = _surface_geometry(params, k, local)
    return (_wide(mass[k]), _wide(vol[k]), rho_k, inv_rho_k, rhod_k, _wide(p[k]),
            _wide(vx[k]) if fluid else _wide(vex[k]), _wide(vy[k]) if fluid else _wide(vey[k]),
            _wide(vx[k]), _wide(vy[k]), 1.0 if fluid else 0.0, 1.0 if kind[k] == GRAIN else 0.0,
            c, sp, t0, t1, t2, wd, wnx, wny, wk)


def _spin_args(call, spin, dspin, like):
    """Device spin arrays of a call, placeholders without the spin form."""
    if spin is None:
        return like, like
    return call.inp(spin), call.out(dspin)


def fluid_rates(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
                params, flags, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig, spin=None, dspin=None):
    """Momentum and continuity rates of owned particles; see kernels.cpu.fluid_rates."""
    n = x.shape[0]
    if n == 0:
        return
    if bool(int(flags) & SPIN_VISCOSITY) != (spin is not None and dspin is not None):
        raise ValueError("fluid_rates: spin and dspin are given exactly when SPIN_VISCOSITY is set")
    call = _Call()
    ins = [call.inp(a) for a in (x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start)]
    mid = [call.inp(a) for a in (txx, txy, tyy)]
    o_ax, o_ay, o_dr = call.out(ax), call.out(ay), call.out(drho)
    o_gx, o_gy, o_vs = call.out(gcx), call.out(gcy), call.out(vsig)
    sp = _spin_args(call, spin, dspin, mid[0])
    kernel = _fluid_rates_kernel(int(flags))
    kernel[_blocks(n), TPB](*ins, int(ncx), int(ncy), call.inp(params), int(flags), *mid,
                            o_ax, o_ay, o_dr, o_gx, o_gy, o_vs, *sp)
    call.done()


# -- float32 option --------------------------------------------------------------------------
_wide = np.float64  # a float32 load widened to float64 (a cast in the kernel)


@cuda.jit(**_ker_opts)
def _cell_ref_k(x, y, start, ncell, refx, refy):
    """ref_c = position of the first particle of cell c (float64; empty cells: 0, never read)."""
    c = cuda.grid(1)
    if c >= ncell:
        return
    s = start[c]
    if s < start[c + 1]:
        refx[c] = x[s]
        refy[c] = y[s]
    else:
        refx[c] = 0.0
        refy[c] = 0.0


@cuda.jit(**_ker_opts)
def _rel_f32_k(x, y, rho, cell, refx, refy, params, xr, yr, rhor):
    """Offsets from the cell reference and from rho0, rounded to float32."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    rho0 = params[P_RHO0]
    c = cell[i]
    xr[i] = x[i] - refx[c]
    yr[i] = y[i] - refy[c]
    rhor[i] = rho[i] - rho0


@cuda.jit(**_ker_opts)
def _to_f32_k(src, dst):
    i = cuda.grid(1)
    if i < src.shape[0]:
        dst[i] = src[i]


@functools.lru_cache(maxsize=None)
def _fluid_rates_f32_kernel(flags):
    """_fluid_rates_f32_k, specialised on flags as _fluid_rates_kernel is."""
    terms = _terms(flags)
    use_sps, local, use_spin, pairwise = terms[2], terms[6], terms[7], terms[8]

    @cuda.jit(**_spec_opts)
    def _fluid_rates_f32_k(xr, yr, refx, refy, vx, vy, vex, vey, rhor, p, mass, vol, kind, own,
                           cell, start, ncx, ncy, params, _flags, txx, txy, tyy, ax, ay, drho, gcx,
                           gcy, vsig, spin, dspin):
        """_fluid_rates_k from float32 fields: x = ref_cell + xr, rho = rho0 + rhor (module doc).

        The same pair body; every float32 load is widened to float64 at once (densities are
        differenced as their float32 offsets from rho0), and the neighbour row is walked cell by
        cell (the order of the row range) so that the offset between the two cells' reference
        points is formed once a cell. Sums are not split at NB_CAP.
        """
        i = cuda.grid(1)
        if i >= xr.shape[0] or _halo_rates(i, own, ax, ay, drho, gcx, gcy, vsig, dspin,
                                           use_spin):
            return
        _, inv_h, fk, eta2, support2 = _kernel_scalars(params)
        rho0 = params[P_RHO0]
        consts = _pair_consts(params)
        fluid_i = kind[i] == FLUID
        c = cell[i]
        rxi = refx[c]
        ryi = refy[c]
        xi = _wide(xr[i])
        yi = _wide(yr[i])
        rri = _wide(rhor[i])
        me = _row(i, mass, vol, rho0 + rri, 1.0 / (rho0 + rri), rri, p, vx, vy, vex, vey, kind,
                  params, spin, txx, txy, tyy, use_sps, local, use_spin, pairwise)
        sums = _ZERO_SUMS
        cx = c % ncx
        cy = c // ncx
        for ky in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for kx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                cc = ky * ncx + kx
                j0 = start[cc]
                j1 = start[cc + 1]
                if j0 == j1:
                    continue
                ox = rxi - refx[cc] + xi
                oy = ryi - refy[cc] + yi
                for j in range(j0, j1):
                    dx = ox - _wide(xr[j])
                    dy = oy - _wide(yr[j])
                    r2 = dx * dx + dy * dy
                    if r2 >= support2 or j == i:
                        continue
                    if not fluid_i and kind[j] != FLUID:
                        continue
                    geom = (dx, dy, r2, wendland_f_q(math.sqrt(r2) * inv_h, fk),
                            1.0 / (r2 + eta2))
                    rrj = _wide(rhor[j])
                    other = _row(j, mass, vol, rho0 + rrj, 1.0 / (rho0 + rrj), rrj, p, vx, vy, vex,
                                 vey, kind, params, spin, txx, txy, tyy, use_sps, local, use_spin,
                                 pairwise)
                    sums = _add_pair(terms, consts, geom, me, other, sums)
        _store_rates(i, sums, ax, ay, drho, gcx, gcy, vsig, dspin, use_spin)

    return _fluid_rates_f32_k


def _f32(a):
    """A float32 device copy of a float array (host: cast then copy, half the bytes)."""
    if is_device_array(a):
        d = to_device(a)
        if d.dtype == np.float32:
            return d
        out = cuda.device_array(d.shape, np.float32)
        if d.shape[0]:
            _to_f32_k[_blocks(d.shape[0]), TPB](d, out)
        return out
    return cuda.to_device(np.ascontiguousarray(a, dtype=np.float32))


def fluid_rates_f32(x, y, vx, vy, vex, vey, rho, p, mass, vol, kind, own, cell, start, ncx, ncy,
                    params, flags, txx, txy, tyy, ax, ay, drho, gcx, gcy, vsig, spin=None,
                    dspin=None):
    """fluid_rates (same arguments, float64 results) evaluated from float32 particle fields.

    Positions go in as float32 offsets from a float64 reference point per cell and densities as
    float32 offsets from rho0, so pair separations and density differences keep float32
    precision relative to the cell and to the density fluctuation, not to the box and rho0.
    """
    n = x.shape[0]
    if n == 0:
        return
    ncell = int(ncx) * int(ncy)
    call = _Call()
    d_x, d_y, d_rho = call.inp(x), call.inp(y), call.inp(rho)
    d_cell, d_start = call.inp(cell), call.inp(start)
    d_par = call.inp(params)
    refx = cuda.device_array(ncell, np.float64)
    refy = cuda.device_array(ncell, np.float64)
    _cell_ref_k[_blocks(ncell), TPB](d_x, d_y, d_start, ncell, refx, refy)
    xr = cuda.device_array(n, np.float32)
    yr = cuda.device_array(n, np.float32)
    rhor = cuda.device_array(n, np.float32)
    _rel_f32_k[_blocks(n), TPB](d_x, d_y, d_rho, d_cell, refx, refy, d_par, xr, yr, rhor)
    f32 = [_f32(a) for a in (vx, vy, vex, vey)]
    f32b = [_f32(a) for a in (p, mass, vol)]
    mid = [call.inp(a) for a in (txx, txy, tyy)]
    o_ax, o_ay, o_dr = call.out(ax), call.out(ay), call.out(drho)
    o_gx, o_gy, o_vs = call.out(gcx), call.out(gcy), call.out(vsig)
    sp = _spin_args(call, spin, dspin, mid[0])
    kernel = _fluid_rates_f32_kernel(int(flags))
    kernel[_blocks(n), TPB](xr, yr, refx, refy, *f32, rhor, *f32b, call.inp(kind), call.inp(own),
                            d_cell, d_start, int(ncx), int(ncy), d_par, int(flags), *mid,
                            o_ax, o_ay, o_dr, o_gx, o_gy, o_vs, *sp)
    call.done()


PRECISIONS = ("float64", "float32")
_namespaces = {}


def for_precision(precision="float64"):
    """The kernel namespace for a precision: this module for float64; for float32 the same names
    with fluid_rates replaced by fluid_rates_f32 (the other kernels stay float64: they are a
    small share of the work)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "float64":
        return _this_module()
    ns = _namespaces.get(precision)
    if ns is None:
        mod = _this_module()
        names = [k for k in dir(mod) if not k.startswith("__")]
        ns = _pytypes.SimpleNamespace(**{k: getattr(mod, k) for k in names})
        ns.fluid_rates = fluid_rates_f32
        ns.precision = precision
        _namespaces[precision] = ns
    return ns


def _this_module():
    import sys

    return sys.modules[__name__]


precision = "float64"
