"""How deep a solid particle lies under its body's surface, and the surface's outward normal there.

The pairwise (Morris) no-slip continuation (sph.wall_continuation: pairwise; sph/pair_body.py)
continues a fluid particle's velocity relative to the surface through it linearly: a solid
particle at depth d_s under a fluid one at height d_f gets v_s - (d_s / d_f)(v_f - v_s). It
needs each solid particle's depth and the normal of the surface point nearest to it. Both are
constant in the body frame (grains) or in the lab frame (plane walls), so they are computed once.
"""
from __future__ import annotations

import numpy as np


def plane_depth(x, y, point, normal):
    """Depth under a plane wall (point on the surface, unit normal into the fluid) of the
    points (x, y): positive inside the wall."""
    return -((np.asarray(x) - point[0]) * normal[0] + (np.asarray(y) - point[1]) * normal[1])


def shape_depth(shape, q, spacing):
    """(depth, nx, ny, curvature) of the points q (N, 2) in the shape's own frame: the distance
    to the nearest outline point (positive inside the shape), the unit outward normal there and
    the outline's signed curvature there (positive where convex, 0 on a polygon's edges).

    A disk is exact. Any other shape takes its outline as a polygon of vertices about
    ``spacing`` apart (arc length; pass a fraction of dp) and the nearest point on it; the
    normal is the direction from the point to its nearest outline point (outward for a point
    inside), or the nearest edge's outward normal for a point on the outline; a curved shape's
    curvature is the circle through each vertex and its two neighbours, interpolated along the
    nearest edge.
    """
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    if getattr(shape, "kind", None) == "disk":
        r = np.hypot(q[:, 0], q[:, 1])
        safe = np.where(r > 0.0, r, 1.0)
        nx = np.where(r > 0.0, q[:, 0] / safe, 1.0)
        ny = np.where(r > 0.0, q[:, 1] / safe, 0.0)
        return shape.R - r, nx, ny, np.full(len(q), 1.0 / shape.R)
    v = np.asarray(shape.outline(spacing), dtype=float)
    a = v
    b = np.roll(v, -1, axis=0)
    e = b - a
    e2 = np.maximum((e ** 2).sum(1), 1e-300)
    edge_n = np.stack([e[:, 1], -e[:, 0]], 1) / np.sqrt(e2)[:, None]  # outward for a CCW outline
    vertex_k = np.zeros(len(v))
    if getattr(shape, "kind", None) != "polygon":
        prev = np.roll(v, 1, axis=0)
        u1, u2, u3 = v - prev, b - v, b - prev
        cross = u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0]
        vertex_k = 2.0 * cross / np.maximum(np.hypot(*u1.T) * np.hypot(*u2.T) * np.hypot(*u3.T),
                                            1e-300)
    curv = np.empty(len(q))
    depth = np.empty(len(q))
    nx = np.empty(len(q))
    ny = np.empty(len(q))
    inside = shape.contains(q)
    for lo in range(0, len(q), 512):
        p = q[lo:lo + 512]
        t = ((p[:, None, 0] - a[None, :, 0]) * e[None, :, 0]
             + (p[:, None, 1] - a[None, :, 1]) * e[None, :, 1]) / e2[None, :]
        t = np.clip(t, 0.0, 1.0)
        cx = a[None, :, 0] + t * e[None, :, 0]
        cy = a[None, :, 1] + t * e[None, :, 1]
        d2 = (cx - p[:, None, 0]) ** 2 + (cy - p[:, None, 1]) ** 2
        k = np.argmin(d2, axis=1)
        rows = np.arange(len(p))
        dist = np.sqrt(d2[rows, k])
        sign = np.where(inside[lo:lo + len(p)], 1.0, -1.0)
        ux = (cx[rows, k] - p[:, 0]) * sign
        uy = (cy[rows, k] - p[:, 1]) * sign
        on = dist <= 1e-12 * max(1.0, shape.bounding_radius())
        safe = np.where(on, 1.0, dist)
        nx[lo:lo + len(p)] = np.where(on, edge_n[k, 0], ux / safe)
        ny[lo:lo + len(p)] = np.where(on, edge_n[k, 1], uy / safe)
        depth[lo:lo + len(p)] = sign * dist
        tk = t[rows, k]
        curv[lo:lo + len(p)] = (1.0 - tk) * vertex_k[k] + tk * vertex_k[(k + 1) % len(v)]
    return depth, nx, ny, curv
