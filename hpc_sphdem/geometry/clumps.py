"""Clumped-sphere representation of a grain for the DEM contact model.

The seed paper (Sec. II B) represents every grain by clumped spheres of
radius about dp.  Only the surface matters for contacts, so the spheres are
laid along the *inward offset* of the outline: a sphere of radius r_s whose
centre is at distance r_s inside the outline touches the outline, and the
union of such spheres has the outline as its outer envelope.

Construction (:func:`clump_spheres`):

1. sample the inward offset densely: smooth shapes c(t) - r_s n(t), with the
   parameter density ∝ |c'| (1 + r_s |κ|) so the samples stay dense where the
   inward normals fan out (the concave valleys of a sunflower); polygons: each
   edge shifted inward by r_s plus, at every reflex (concave) vertex, an arc
   of radius r_s about the vertex joining the two shifted edges;
2. trim every sample closer than r_s to *some other* part of the outline
   (the swallowtails of the offset at convex corners / tips sharper than r_s,
   and across necks thinner than 2 r_s), so no sphere sticks out;
3. walk the surviving samples in boundary order as a closed polyline and
   resample it so that consecutive centres -- and their foot points on the
   outline -- are at most ``spacing`` (default r_s) apart: neighbouring
   spheres overlap, no sphere of radius >= r_s can pass between them, and
   around convex tips (where the centre line is shorter than the outline)
   the spheres crowd so the envelope still follows the outline.

With spacing s the envelope scallops between spheres: an outline point can
lie up to about sqrt(r_s² + s²/4) - r_s (0.12 r_s for s = r_s, 0.03 r_s for
s = r_s/2) outside the union; its distance to the centre polyline stays
within r_s (up to the chord sag of that polyline).

Limits: a convex corner of interior angle α cannot be filled by spheres of
radius r_s; its tip stays r_s (1/sin(α/2) - 1) outside the envelope (the same
holds, much less, for smooth tips with curvature radius < r_s).
"""
from __future__ import annotations

import math

import numpy as np

from .shapes import Polygon, Shape, _CurvedShape, _dist_points_to_polyline

__all__ = ["clump_spheres", "clump_quality"]


def _offset_samples_curved(shape: _CurvedShape, r: float, h: float) -> np.ndarray:
    def weight(t):
        _, d1, d2 = shape._curve(t)
        sp = np.hypot(d1[:, 0], d1[:, 1])
        k = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / sp**3
        return sp * (1.0 + r * k)

    # length of the (untrimmed) offset curve, then sample it ~h apart
    tt = np.linspace(0.0, 2 * math.pi, shape._n_dense() * 4 + 1)
    w = weight(tt)
    L = float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(tt)))
    n = max(64, int(math.ceil(L / h)))
    t = shape._resample(weight, n)
    c = shape._curve(t)[0]
    return c - r * shape.outward_normal(t), c


def _offset_samples_polygon(poly: Polygon, r: float, h: float) -> np.ndarray:
    v = poly.vertices
    e = np.roll(v, -1, axis=0) - v
    L = np.hypot(e[:, 0], e[:, 1])
    nout = np.stack([e[:, 1], -e[:, 0]], axis=1) / L[:, None]
    pts, feet = [], []
    nv = len(v)
    for i in range(nv):
        # arc at vertex i if reflex: turn from edge i-1 to edge i is clockwise
        ep, en = e[i - 1], e[i]
        cross = ep[0] * en[1] - ep[1] * en[0]
        if cross < 0.0:
            a0 = math.atan2(-nout[i - 1, 1], -nout[i - 1, 0])
            a1 = math.atan2(-nout[i, 1], -nout[i, 0])
            # inward normal rotates clockwise around a reflex vertex
            da = (a0 - a1) % (2 * math.pi)
            m = max(2, int(math.ceil(da * r / h)))
            ang = a0 - da * np.arange(1, m) / m
            pts.append(v[i] + r * np.stack([np.cos(ang), np.sin(ang)], 1))
            feet.append(np.repeat(v[i][None, :], len(ang), axis=0))
        m = max(2, int(math.ceil(L[i] / h)))
        f = np.arange(m + 1)[:, None] / m
        pts.append(v[i] + f * e[i] - r * nout[i])
        feet.append(v[i] + f * e[i])
    return np.concatenate(pts), np.concatenate(feet)


def _resample_closed(p: np.ndarray, foot: np.ndarray, spacing: float) -> np.ndarray:
    """Resample the closed polyline p so that consecutive samples are <= spacing
    apart both along p and along the matching outline points ``foot``."""
    dp_ = np.hypot(*(np.roll(p, -1, axis=0) - p).T)
    df_ = np.hypot(*(np.roll(foot, -1, axis=0) - foot).T)
    keep = np.maximum(dp_, df_) > 1e-14 * (np.abs(p).max() + 1e-300)
    p = p[keep]
    foot = foot[keep]
    seg = np.roll(p, -1, axis=0) - p
    sl = np.hypot(seg[:, 0], seg[:, 1])
    fl = np.hypot(*(np.roll(foot, -1, axis=0) - foot).T)
    w = np.maximum(sl, fl)
    cum = np.concatenate([[0.0], np.cumsum(w)])
    total = cum[-1]
    m = max(3, int(math.ceil(total / spacing - 1e-9)))
    s = np.arange(m) * (total / m)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(p) - 1)
    f = ((s - cum[k]) / np.where(w[k] > 0, w[k], 1.0))[:, None]
    return p[k] + f * seg[k]


def _reference_boundary(shape: Shape, r: float) -> np.ndarray:
    if isinstance(shape, _CurvedShape):
        tol = min(1e-3 * r / shape.equivalent_radius(), 1e-4)
        return shape.polygon(tol=tol)
    return shape.polygon()


def clump_spheres(shape: Shape, dp: float, radius: float | None = None,
                  spacing: float | None = None) -> tuple[np.ndarray, float]:
    """Clump of equal spheres along the inside of the outline.

    Parameters
    ----------
    shape : grain shape (body frame).
    dp : SPH particle spacing.
    radius : sphere radius r_s (default dp/2).
    spacing : largest centre-to-centre distance along the outline
        (default r_s; must be in (0, r_s] so no gap lets a sphere through).

    Returns
    -------
    centres : (M,2) body-frame sphere centres, ordered CCW along the outline.
    r_s : the sphere radius.
    """
    dp = float(dp)
    if not (math.isfinite(dp) and dp > 0):
        raise ValueError(f"dp must be > 0 (got {dp!r})")
    r = dp / 2.0 if radius is None else float(radius)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"radius must be > 0 (got {radius!r})")
    s_max = r if spacing is None else float(spacing)
    if not (math.isfinite(s_max) and 0 < s_max <= r * (1 + 1e-12)):
        raise ValueError(f"spacing must be in (0, radius={r:g}] (got {spacing!r})")
    if r >= shape.bounding_radius():
        raise ValueError(f"radius {r:g} too large for a grain of bounding radius {shape.bounding_radius():g}")

    h = s_max / 8.0
    if isinstance(shape, _CurvedShape):
        cand, foot = _offset_samples_curved(shape, r, h)
    elif isinstance(shape, Polygon):
        cand, foot = _offset_samples_polygon(shape, r, h)
    else:  # pragma: no cover - every shipped shape is one of the two
        raise TypeError(f"unsupported shape {type(shape).__name__}")

    ref = _reference_boundary(shape, r)
    d = _dist_points_to_polyline(cand, ref, cutoff=r)
    ok = (d >= r * (1.0 - 1e-3)) & shape.contains(cand)
    cand, foot = cand[ok], foot[ok]
    if len(cand) < 3:
        raise ValueError(f"radius {r:g} too large: no sphere of that radius fits along the outline")
    centres = _resample_closed(cand, foot, s_max)
    # final guard (resampled chords across trimmed necks): drop protruding spheres
    d = _dist_points_to_polyline(centres, ref, cutoff=r)
    centres = centres[(d >= r * (1.0 - 2e-3)) & shape.contains(centres)]
    if len(centres) < 3:
        raise ValueError(f"radius {r:g} too large: no sphere of that radius fits along the outline")
    return centres, r


def clump_quality(shape: Shape, centres: np.ndarray, radius: float,
                  spacing: float | None = None) -> dict[str, float]:
    """Diagnostics of a clump against the true outline (all in length units).

    * ``gap_to_union``: max over outline points of (distance to nearest sphere
      centre - r_s); > 0 where the outline pokes out of the union (scallops
      between spheres, sharp convex tips).
    * ``gap_to_centre_line``: max over outline points of (distance to the
      closed centre polyline - r_s).
    * ``protrusion``: max over spheres of (r_s - distance from the centre to
      the outline), or +inf if a centre lies outside the grain.
    * ``max_spacing``: largest distance between consecutive centres.
    """
    c = np.asarray(centres, dtype=float)
    r = float(radius)
    ref = _reference_boundary(shape, r)
    sp = r / 8.0 if spacing is None else spacing
    out = shape.outline(sp)
    dn = np.sqrt(((out[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    dl = _dist_points_to_polyline(out, c)
    dc = _dist_points_to_polyline(c, ref)
    inside = shape.contains(c)
    steps = np.hypot(*(np.roll(c, -1, axis=0) - c).T)
    return {
        "gap_to_union": float(dn.max() - r),
        "gap_to_centre_line": float(dl.max() - r),
        "protrusion": float(np.max(r - dc)) if inside.all() else math.inf,
        "max_spacing": float(steps.max()),
    }
