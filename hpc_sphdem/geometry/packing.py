"""Random non-overlapping packings of grains in a (periodic-in-x) channel.

:func:`pack` places N rigid grains with uniformly random orientation in the
box ``x0 <= x < x1, y0 <= y <= y1``, walls at y0 and y1 (and at x0, x1 when
``periodic_x`` is False), so that no two grains (periodic images in x
included) come closer than ``min_gap`` and no grain comes closer than
``wall_gap`` to a wall.

Method
------
1. **Random sequential addition** (RSA) with a cell grid on the centres: a
   random (centre, angle) is accepted if it conflicts with nothing already
   placed.  This alone reaches the target far below the RSA jamming limit
   (disks 0.547; elongated grains a little more).
2. If RSA stalls (``stall`` consecutive rejections) before N grains are in,
   **grow-from-smaller relaxation**: every placed grain is shrunk to the
   scale f = sqrt(0.85 phi_RSA / phi) (shrinking never creates an overlap),
   the remaining grains are inserted by RSA at scale f (or smaller, down to
   0.05, if needed), then hard-grain Monte Carlo sweeps move and rotate all
   grains by small random steps (accepted only without conflict; step
   adapted to 25-50 % acceptance) and let every grain grow by 10 % (else
   1.25 %) per sweep where it fits, never beyond (1 + margin) x the smallest
   grain (margin 10 %), so the free area stays evenly shared.  If the
   growth stalls (``stagnation`` sweeps), the large grains are shrunk back
   towards the smallest and the margin halved (a *re-compression*).  This
   ends when every grain has full size.  Overlaps are never created, so the
   result is overlap-free by construction (and re-checked at the end).

Exact conflict test: disks analytically; other shapes through polygons
``W = s V + d M`` built from a curvature-adapted outline polygon (a few
hundred vertices, chord sagitta <= ``poly_tol`` x R_eq) pushed outward by the
sagitta (so the polygon *contains* the true grain) plus ``min_gap/2``, with an
edge-crossing + containment polygon intersection test; bounding circles are
the broad phase and inscribed circles a quick accept.  Grains may therefore
end up to ~2 sagittas (~0.002 R_eq) farther apart than strictly necessary.

Everything is reproducible from ``seed`` (a ``numpy.random.Generator``
supplies every random number; the kernels are deterministic).

Maximum packable fraction
-------------------------
A hard limit is checked up front (``max_packable_fraction``): π/√12 = 0.9069
for disks and for ellipses (the affine image of the hexagonal disk packing),
1 for other shapes.  In practice random packings are limited by jamming,
well below that.  Measured in an L = 2H = 100R channel (one core):

==================  ==========================================================
disks               0.47: 0.01 s (RSA only); 0.75: ~1 s; 0.8: at the edge
                    (0.7996 reached, then ``PackingError``)
ellipse AR 0.33     0.47: ~0.3 s (RSA only); 0.6: ~2 s; 0.7: ~6 s
sunflower CV 0.74   0.47: ~0.6 s (RSA stalls near 0.42, relaxation does the
                    rest); 0.55: 2-7 s; 0.6: at the edge (0.599 reached)
==================  ==========================================================

A request that cannot be met raises :class:`PackingError` after
``max_sweeps`` Monte Carlo sweeps, or after ``max_reshrinks``
re-compressions without progress.  Walls and ``wall_gap``/``min_gap`` lower
the reachable fraction.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from . import _overlap as K
from .shapes import Disk, Ellipse, Shape, _CurvedShape, _miter_vectors, make_shape

__all__ = ["PackingError", "pack", "max_packable_fraction", "PackInfo", "grain_polygons",
           "find_overlaps"]

_HEX = math.pi / math.sqrt(12.0)
_SCALES = (0.5, 0.35, 0.25, 0.15, 0.1, 0.05)


class PackingError(ValueError):
    """The requested packing could not be built (message says what to change)."""


def max_packable_fraction(shape: Shape) -> float:
    """Upper bound on the solid area fraction of a packing of ``shape``.

    π/√12 ≈ 0.9069 for disks and ellipses (densest packing: hexagonal, or its
    affine image); 1.0 for other shapes (a bound, not an achievable value).
    Random packings jam well below this (see the module docstring).
    """
    if isinstance(shape, (Disk, Ellipse)):
        return _HEX
    return 1.0


@dataclass
class PackInfo:
    n: int
    phi: float
    rsa_attempts: int = 0
    rsa_placed: int = 0
    mc_sweeps: int = 0
    seconds: float = 0.0
    notes: list = field(default_factory=list)


@dataclass
class _Geom:
    disk_mode: bool
    V: np.ndarray   # (K, nvmax, 2)
    M: np.ndarray   # (K, nvmax, 2)
    NV: np.ndarray  # (K,)
    G: np.ndarray   # (K, 5)
    areas: np.ndarray
    req: np.ndarray  # equivalent radii


def _shape_geometry(shapes: Sequence[Shape], n_vertices, poly_tol) -> _Geom:
    disk_mode = all(isinstance(s, Disk) for s in shapes)
    polys, mits, rows = [], [], []
    for s in shapes:
        rb = s.bounding_radius()
        if disk_mode:
            V = np.zeros((1, 2))
            Mv = np.zeros((1, 2))
            sag = 0.0
            rin = rb
        else:
            if isinstance(s, _CurvedShape):
                t = s.polygon_params(n_vertices, poly_tol)
                V = s._curve(t)[0]
                sag = s.polygon_sagitta(t)
            else:
                V = s.polygon()
                sag = 0.0
            Mv = _miter_vectors(V)
            rin = s.inscribed_radius()
        e = np.roll(V, -1, axis=0) - V
        emax = float(np.hypot(e[:, 0], e[:, 1]).max()) if len(V) > 1 else 0.0
        mmax = float(np.hypot(Mv[:, 0], Mv[:, 1]).max())
        polys.append(V)
        mits.append(Mv)
        rows.append([rb, rin, sag, emax, mmax])
    nvmax = max(len(v) for v in polys)
    Kt = len(shapes)
    Va = np.zeros((Kt, nvmax, 2))
    Ma = np.zeros((Kt, nvmax, 2))
    NV = np.zeros(Kt, dtype=np.int64)
    for k, (v, m) in enumerate(zip(polys, mits)):
        Va[k, :len(v)] = v
        Ma[k, :len(v)] = m
        NV[k] = len(v)
    areas = np.array([s.area() for s in shapes])
    return _Geom(disk_mode, Va, Ma, NV, np.array(rows, dtype=float), areas, np.sqrt(areas / math.pi))


def _rb_eff(geom: _Geom, k: int, s: float, gap: float) -> float:
    return K.reach(geom.G, k, s, gap, geom.disk_mode)[0]


def _as_shapes(shape_or_shapes) -> list[Shape]:
    if isinstance(shape_or_shapes, (Shape, dict)):
        return [make_shape(shape_or_shapes)]
    try:
        lst = list(shape_or_shapes)
    except TypeError:
        raise ValueError("shape_or_shapes must be a Shape, a shape spec dict, or a list of them") from None
    if not lst:
        raise ValueError("shape_or_shapes is empty")
    return [make_shape(s) for s in lst]


def _check_box(box):
    try:
        x0, x1, y0, y1 = (float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"box must be (x0, x1, y0, y1) (got {box!r})") from None
    if not all(math.isfinite(v) for v in (x0, x1, y0, y1)) or not (x1 > x0 and y1 > y0):
        raise ValueError(f"box must be finite with x1 > x0 and y1 > y0 (got {box!r})")
    return x0, x1, y0, y1


def pack(shape_or_shapes, n: int | None = None, phi: float | None = None,
         box=(0.0, 1.0, 0.0, 1.0), periodic_x: bool = True, wall_gap: float = 0.0,
         min_gap: float = 0.0, seed: int = 0, max_attempts: int | None = None,
         max_sweeps: int = 3000, stall: int | None = None, stagnation: int = 60,
         n_vertices: int | None = None, poly_tol: float = 1e-3, return_info: bool = False,
         max_reshrinks: int = 6):
    """Random non-overlapping placement of N grains.

    Parameters
    ----------
    shape_or_shapes : a :class:`Shape` (or spec dict), or a list of them; with
        a list, grain i has shape ``shapes[i % len(shapes)]``.
    n, phi : number of grains, or solid area fraction N·area / box area
        (exactly one; with phi, N = round(phi · box area / mean area)).
    box : (x0, x1, y0, y1).
    periodic_x : periodic in x with period x1 - x0 (else walls at x0, x1).
    wall_gap : least distance from any grain to a wall.
    min_gap : least distance between any two grains.
    seed : seed of the ``numpy.random.Generator`` (same seed -> same packing).
    max_attempts : RSA attempt budget (default 200 N + 50 000).
    max_sweeps : Monte Carlo sweep budget of the relaxation.
    stall : consecutive RSA rejections that end the RSA stage (default max(4000, 10 N)).
    stagnation : Monte Carlo sweeps without progress before a re-compression.
    max_reshrinks : re-compressions before giving up.
    n_vertices, poly_tol : outline polygon resolution for the exact test.
    return_info : also return a :class:`PackInfo`.

    Returns
    -------
    centres : (N,2) grain centres (x wrapped into [x0, x1) when periodic).
    angles : (N,) orientations in [0, 2π) (body x axis from world x, CCW).
    info : :class:`PackInfo` (only with ``return_info=True``).

    Raises
    ------
    PackingError : the target cannot be reached (the message gives the reached
        and the requested fraction and what to change).
    ValueError : invalid arguments.
    """
    t_start = time.perf_counter()
    shapes = _as_shapes(shape_or_shapes)
    x0, x1, y0, y1 = _check_box(box)
    Lx, Ly = x1 - x0, y1 - y0
    A_box = Lx * Ly
    wall_gap = float(wall_gap)
    min_gap = float(min_gap)
    if not (math.isfinite(wall_gap) and wall_gap >= 0):
        raise ValueError(f"wall_gap must be >= 0 (got {wall_gap!r})")
    if not (math.isfinite(min_gap) and min_gap >= 0):
        raise ValueError(f"min_gap must be >= 0 (got {min_gap!r})")
    if (n is None) == (phi is None):
        raise ValueError("give exactly one of n (number of grains) or phi (solid fraction)")
    areas_t = np.array([s.area() for s in shapes])
    Kt = len(shapes)
    if phi is not None:
        phi = float(phi)
        if not (math.isfinite(phi) and 0.0 <= phi < 1.0):
            raise ValueError(f"phi must be in [0, 1) (got {phi!r})")
        n = int(round(phi * A_box / areas_t.mean()))
    else:
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer (got {n!r})")
        n = int(n)
    T = (np.arange(n) % Kt).astype(np.int64)
    phi_target = float(areas_t[T].sum() / A_box)
    phi_req = phi if phi is not None else phi_target
    info = PackInfo(n=n, phi=phi_target)
    if n == 0:
        out = (np.zeros((0, 2)), np.zeros(0))
        return (*out, info) if return_info else out

    phi_max = min(max_packable_fraction(s) for s in shapes) if Kt == 1 else 1.0
    if phi_target > phi_max:
        raise PackingError(
            f"pack: phi={phi_req:.4g} asked but no packing of these grains exceeds "
            f"{phi_max:.4f}; reached phi=0 (nothing placed) -- lower phi or n")

    geom = _shape_geometry(shapes, n_vertices, poly_tol)
    G = geom.G
    rb_max = max(_rb_eff(geom, k, 1.0, min_gap) for k in range(Kt))
    if periodic_x and Lx < 2.0 * rb_max:
        raise ValueError(f"box length {Lx:g} is shorter than a grain's bounding diameter "
                         f"{2 * rb_max:g} (periodic self-overlap)")
    if Ly - 2 * wall_gap <= 0.0:
        raise PackingError(f"pack: the channel height {Ly:g} minus 2*wall_gap leaves no room for "
                           f"a grain; reached phi=0 of phi={phi_req:.4g} -- enlarge the box or "
                           "reduce wall_gap")

    r_eq_min = float(geom.req.min())
    step_max = 0.3 * r_eq_min
    cell = 2.0 * rb_max + 2.0 * step_max
    ncx = max(1, int(Lx // cell))
    csize = Lx / ncx
    ncy = max(1, int(math.ceil(Ly / csize)))
    B = np.array([x0, x1, y0, y1, wall_gap, min_gap, csize])
    head = -np.ones(ncx * ncy, dtype=np.int64)
    nxt = -np.ones(n, dtype=np.int64)

    X = np.zeros(n)
    Y = np.zeros(n)
    S = np.ones(n)
    TH = np.zeros(n)
    W = np.zeros((n, geom.V.shape[1], 2))
    placed = np.zeros(n, dtype=np.bool_)
    order = np.argsort(-geom.areas[T], kind="stable").astype(np.int64)
    rng = np.random.default_rng(seed)

    if max_attempts is None:
        max_attempts = 200 * n + 50_000
    if stall is None:
        stall = max(4000, 10 * n)
    state = (X, Y, S, T, TH, W, placed, geom.V, geom.M, geom.NV, G, B, bool(periodic_x),
             geom.disk_mode, head, nxt, ncx, ncy)
    no_rot = np.zeros(Kt)

    def rsa(start, scale, rnd):
        return K.kernel(0, order, start, scale, rnd, stall, 0.0, no_rot, 0.0, *state)

    # ---- 1. RSA at full size ------------------------------------------------------
    done = 0
    attempts = 0
    batch = 16384
    while done < n and attempts < max_attempts:
        rnd = rng.random((min(batch, max_attempts - attempts), 3))
        done, used, stalled = rsa(done, 1.0, rnd)
        attempts += used
        if stalled:
            break
    info.rsa_attempts = attempts
    info.rsa_placed = done

    # ---- 2. relaxation: insert small, then move + grow ------------------------------
    sweeps = 0
    reshrinks = 0
    if done < n:
        # shrink everything placed so far: the free area is shared out evenly
        phi_stall = float(geom.areas[T][placed].sum() / A_box)
        f = math.sqrt(0.85 * phi_stall / phi_target)
        S[placed] = f
        K.kernel(3, order, 0, 1.0, np.zeros((1, 3)), 0, 0.0, no_rot, 0.0, *state)
        scales = tuple(f * q for q in (1.0, 0.7, 0.5, 0.35, 0.25)) + tuple(
            x for x in _SCALES if x < 0.25 * f)
        for s_ins in scales:
            tries = 0
            while done < n and tries < 20:
                rnd = rng.random((batch, 3))
                done, used, stalled = rsa(done, s_ins, rnd)
                tries += 1
                if stalled:
                    break
            if done == n:
                break
        if done < n:
            phi_now = float((geom.areas[T] * S * S)[placed].sum() / A_box)
            raise PackingError(
                f"pack: could not insert all grains even at 5% size (phi={phi_now:.4f} reached, "
                f"phi={phi_req:.4f} asked) -- lower phi, enlarge the box or reduce gaps")
        step = step_max
        rot = np.array([step / G[k, 0] for k in range(Kt)])
        margin = 0.1
        best = -1.0
        best_sweep = 0
        chunk = 10
        while True:
            full = S >= 1.0
            if full.all():
                break
            prog = float((S * S * geom.areas[T]).sum())
            if prog > best * (1 + 1e-5):
                best, best_sweep = prog, sweeps
            if sweeps >= max_sweeps or (sweeps - best_sweep >= stagnation
                                        and reshrinks >= max_reshrinks):
                phi_now = prog / A_box
                why = (f"max_sweeps={max_sweeps} used" if sweeps >= max_sweeps else
                       f"no progress after {reshrinks} re-compressions")
                raise PackingError(
                    f"pack: reached phi={phi_now:.4f} ({int(full.sum())}/{n} grains at full size) "
                    f"but phi={phi_req:.4f} was asked ({why}, {sweeps} Monte Carlo sweeps) -- "
                    "lower phi, enlarge the box, reduce wall_gap/min_gap or raise max_sweeps")
            if sweeps - best_sweep >= stagnation:
                # stuck behind a few stragglers: shrink the big ones back towards the
                # smallest (always legal) and compress again, more uniformly
                margin = max(0.5 * margin, 0.01)
                np.minimum(S, float(S.min()) * (1 + margin), out=S)
                K.kernel(3, order, 0, 1.0, np.zeros((1, 3)), 0, 0.0, no_rot, 0.0, *state)
                reshrinks += 1
                best, best_sweep = -1.0, sweeps
                continue
            cap = min(1.0, float(S.min()) * (1 + margin))
            rnd = rng.random((chunk * n, 3))
            acc, tried, _ = K.kernel(1, order, 0, cap, rnd, 0, step, rot, 0.1, *state)
            sweeps += chunk
            ratio = acc / max(tried, 1)
            if ratio < 0.25:
                step *= 0.7
            elif ratio > 0.5:
                step = min(step * 1.3, step_max)
            step = max(step, 1e-4 * r_eq_min)
            rot = np.array([step / G[k, 0] for k in range(Kt)])
    info.mc_sweeps = sweeps
    info.notes.append(f"re-compressions: {reshrinks}")

    # ---- final check (overlap-free by construction) -------------------------------
    bad = K.kernel(2, order, 0, 1.0, np.zeros((1, 3)), 0, 0.0, no_rot, 0.0, *state)[0]
    if bad:  # pragma: no cover - would be a bug
        raise RuntimeError(f"pack: internal error, {bad} grains in conflict")
    centres = np.stack([X, Y], axis=1)
    if periodic_x:
        centres[:, 0] = x0 + np.mod(centres[:, 0] - x0, Lx)
    angles = np.mod(TH, 2.0 * math.pi)
    info.seconds = time.perf_counter() - t_start
    return (centres, angles, info) if return_info else (centres, angles)


def grain_polygons(shape: Shape, centres, angles, n_vertices: int = 256) -> np.ndarray:
    """World-frame outline polygons (N, n_vertices, 2) of placed grains (for plots/checks)."""
    if isinstance(shape, _CurvedShape):
        V = shape.polygon(n_vertices)
    else:
        V = shape.polygon()
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    a = np.asarray(angles, dtype=float).reshape(-1)
    cs, sn = np.cos(a)[:, None], np.sin(a)[:, None]
    return np.stack([c[:, 0:1] + cs * V[None, :, 0] - sn * V[None, :, 1],
                     c[:, 1:2] + sn * V[None, :, 0] + cs * V[None, :, 1]], axis=2)


def find_overlaps(shape: Shape, centres, angles, box=None, periodic_x: bool = False,
                  gap: float = 0.0) -> list[tuple[int, int]]:
    """Pairs (i, j) of placed grains of one shape that conflict (closer than
    ``gap``), using the same exact test as :func:`pack`; with ``periodic_x``
    the images over the box length are included.  O(N²) broad phase -- for
    checks, not for production."""
    shape = make_shape(shape)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    a = np.asarray(angles, dtype=float).reshape(-1)
    n = len(c)
    geom = _shape_geometry([shape], None, 1e-3)
    rb = _rb_eff(geom, 0, 1.0, gap)
    Lx = 0.0
    if periodic_x:
        x0, x1, _, _ = _check_box(box)
        Lx = x1 - x0
    W = np.zeros((n, geom.V.shape[1], 2))
    d = K.polygon_offset(geom.G, 0, 1.0, gap)
    nv = int(geom.NV[0])
    if not geom.disk_mode:
        for i in range(n):
            K.place_polygon(W[i], geom.V[0], geom.M[0], nv, c[i, 0], c[i, 1], a[i], 1.0, d)
    em = geom.G[0, 3] + 2 * d * geom.G[0, 4]
    ka = np.empty(max(nv, 1), np.int64)
    kb = np.empty(max(nv, 1), np.int64)
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            for img in ((-1, 0, 1) if periodic_x else (0,)):
                sx = img * Lx
                dx = c[j, 0] + sx - c[i, 0]
                dy = c[j, 1] - c[i, 1]
                dd = math.hypot(dx, dy)
                if dd >= 2 * rb:
                    continue
                if geom.disk_mode or K.poly_overlap(W[i], nv, c[i, 0], c[i, 1], W[j], nv,
                                                   c[j, 0] + sx, c[j, 1], sx, rb, rb, em, em, ka, kb):
                    out.append((i, j))
                    break
    return out
