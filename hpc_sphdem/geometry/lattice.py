"""Discretising grains on the global SPH particle lattice.

The fluid and the grains share one square lattice of spacing ``dp``::

    x_i = origin_x + (i + 1/2) dp,    y_j = origin_y + (j + 1/2) dp

A grain placed at ``centre`` with orientation ``angle`` owns the lattice
points inside it (:func:`fill_shape`); the fluid gets the complement.
"""
from __future__ import annotations

import math

import numpy as np

from .shapes import Shape

__all__ = ["body_frame", "world_frame", "fill_shape", "lattice_indices"]


def _rot(angle: float) -> tuple[float, float]:
    return math.cos(angle), math.sin(angle)


def body_frame(points, centre, angle: float) -> np.ndarray:
    """World points (N,2) -> body frame of a grain at ``centre`` rotated by ``angle``:
    b = R(-angle) (p - centre)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    c, s = _rot(float(angle))
    dx = p[:, 0] - float(centre[0])
    dy = p[:, 1] - float(centre[1])
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)


def world_frame(points, centre, angle: float) -> np.ndarray:
    """Inverse of :func:`body_frame`: p = centre + R(angle) b."""
    b = np.asarray(points, dtype=float).reshape(-1, 2)
    c, s = _rot(float(angle))
    return np.stack([float(centre[0]) + c * b[:, 0] - s * b[:, 1],
                     float(centre[1]) + s * b[:, 0] + c * b[:, 1]], axis=1)


def lattice_indices(shape: Shape, dp: float, centre, angle: float, origin=(0.0, 0.0),
                    period_x: float | None = None) -> np.ndarray:
    """Integer lattice indices (N,2) = (i, j) of the points inside the placed grain.

    With ``period_x`` (a multiple of dp), the grain's periodic images at
    ±period_x are included and ``i`` is wrapped into [0, period_x/dp).
    """
    dp = float(dp)
    if not (math.isfinite(dp) and dp > 0):
        raise ValueError(f"dp must be > 0 (got {dp!r})")
    ox, oy = float(origin[0]), float(origin[1])
    cx, cy = float(centre[0]), float(centre[1])
    rb = shape.bounding_radius()
    nx_per = None
    shifts = [0.0]
    if period_x is not None:
        nx_per = int(round(float(period_x) / dp))
        if nx_per <= 0 or abs(nx_per * dp - float(period_x)) > 1e-9 * float(period_x):
            raise ValueError(f"period_x must be a positive multiple of dp (got {period_x!r}, dp={dp!r})")
        if 2 * rb >= period_x:
            raise ValueError("period_x must exceed the grain's bounding diameter")
        shifts = [-float(period_x), 0.0, float(period_x)]
    # rows j covering [cy - rb, cy + rb]
    j0 = int(math.floor((cy - rb - oy) / dp - 0.5))
    j1 = int(math.ceil((cy + rb - oy) / dp - 0.5))
    jj = np.arange(j0, j1 + 1)
    out = []
    for sh in shifts:
        x_c = cx + sh
        i0 = int(math.floor((x_c - rb - ox) / dp - 0.5))
        i1 = int(math.ceil((x_c + rb - ox) / dp - 0.5))
        ii = np.arange(i0, i1 + 1)
        I, J = np.meshgrid(ii, jj, indexing="ij")
        I = I.ravel()
        J = J.ravel()
        px = ox + (I + 0.5) * dp
        py = oy + (J + 0.5) * dp
        # cheap circle pre-filter, then the exact body-frame test
        near = (px - x_c) ** 2 + (py - cy) ** 2 <= rb * rb * (1 + 1e-12)
        I, J, px, py = I[near], J[near], px[near], py[near]
        if I.size == 0:
            continue
        b = body_frame(np.stack([px, py], 1), (x_c, cy), angle)
        m = shape.contains(b)
        out.append(np.stack([I[m], J[m]], 1))
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    ij = np.concatenate(out).astype(np.int64)
    if nx_per is not None:
        ij[:, 0] %= nx_per
        ij = np.unique(ij, axis=0)
    return ij


def fill_shape(shape: Shape, dp: float, centre, angle: float, origin=(0.0, 0.0),
               period_x: float | None = None) -> np.ndarray:
    """Positions (N,2) of the lattice points inside the grain at ``centre``/``angle``.

    Lattice: x = origin + (i + 1/2) dp, y = origin + (j + 1/2) dp.  Points are
    ordered by (i, j).  ``N dp²`` approximates the grain area with an error of
    order perimeter x dp / 2 at worst and far smaller on average.

    ``period_x`` (optional, multiple of dp): include the periodic images of a
    grain that straddles x = origin_x or origin_x + period_x and wrap the
    positions into [origin_x, origin_x + period_x).
    """
    ij = lattice_indices(shape, dp, centre, angle, origin, period_x)
    ox, oy = float(origin[0]), float(origin[1])
    return np.stack([ox + (ij[:, 0] + 0.5) * dp, oy + (ij[:, 1] + 0.5) * dp], 1)
