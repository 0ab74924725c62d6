"""Grain shapes in their body frame (area centroid at the origin).

The suspension study of the seed paper (Sec. IV) uses three families of
rigid grains, all with the same area as a disk of radius ``R`` (the
*equivalent radius*):

* disks,
* ellipses with aspect ratio AR = b/a = 0.33, 0.66,
* 13-petal "sunflowers" with convexity CV = 0.91, 0.84, 0.74, where the
  convexity is the area divided by the area of the convex hull.

Classes
-------
``Disk(R)``, ``Ellipse(a, b)``, ``Sunflower(r0, amplitude, petals)`` and
``Polygon(vertices)`` share the :class:`Shape` interface (area, point
containment, outlines, bounding / equivalent / inscribed radii, second
moments, aspect ratio, convexity, rescaling).  :func:`make_shape` builds a
shape from a plain ``dict`` (what a scene file holds) and raises a one-line
``ValueError`` on bad input.

Sunflower parametrisation
-------------------------
Polar "rose" boundary ``r(θ) = r0 (1 + A cos(k θ))`` with ``0 <= A < 1`` and
``k >= 3`` petals (petal tips on θ = 2πj/k).  Area ``π r0² (1 + A²/2)``,
polar second moment ``(π/2) r0⁴ (1 + 3A² + 3A⁴/8)``; for k >= 3 the
second-moment tensor is isotropic, so the aspect ratio is exactly 1.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import lru_cache
from typing import Any

import numpy as np

__all__ = [
    "Shape",
    "Disk",
    "Ellipse",
    "Sunflower",
    "Polygon",
    "make_shape",
    "convex_hull",
    "polygon_area",
    "polygon_centroid",
    "polygon_second_moments",
    "points_in_polygon",
    "polygon_is_simple",
    "SUNFLOWER_MAX_AMPLITUDE",
]

#: largest sunflower amplitude that :meth:`Sunflower.from_convexity` and
#: :func:`make_shape` accept (valleys at 5 % of r0; beyond that the grain is
#: nearly pinched into separate petals).
SUNFLOWER_MAX_AMPLITUDE = 0.95
_R_MIN, _R_MAX = 1e-100, 1e100
_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------
# polygon helpers (plain numpy, used by every shape)
# --------------------------------------------------------------------------
def radial_outline(shape: "Shape", n_angles: int = 256, iterations: int = 60) -> np.ndarray:
    """The outline's distance from the shape's origin along n_angles rays at angles
    -pi + 2 pi k / n_angles: the outermost crossing found by bisection on ``contains`` between
    the origin and the bounding radius (exact for star-shaped outlines, which every shape here
    is about its centre: disks, ellipses, sunflowers, convex polygons)."""
    th = -np.pi + 2.0 * np.pi * np.arange(n_angles) / n_angles
    u = np.stack([np.cos(th), np.sin(th)], 1)
    lo = np.zeros(n_angles)
    hi = np.full(n_angles, shape.bounding_radius() * (1.0 + 1e-9))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        inside = shape.contains(u * mid[:, None])
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return 0.5 * (lo + hi)


def polygon_area(v: np.ndarray) -> float:
    """Signed shoelace area of a closed polygon ``v`` (n,2); > 0 when CCW."""
    v = np.asarray(v, dtype=float)
    x, y = v[:, 0], v[:, 1]
    # shift for round-off (area is translation invariant)
    x = x - x.mean()
    y = y - y.mean()
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def polygon_centroid(v: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon (n,2)."""
    v = np.asarray(v, dtype=float)
    m = v.mean(axis=0)
    x, y = v[:, 0] - m[0], v[:, 1] - m[1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = 0.5 * c.sum()
    if a == 0.0:
        return m
    cx = ((x + xn) * c).sum() / (6.0 * a)
    cy = ((y + yn) * c).sum() / (6.0 * a)
    return np.array([cx + m[0], cy + m[1]])


def polygon_second_moments(v: np.ndarray) -> tuple[float, float, float]:
    """(∫x² dA, ∫y² dA, ∫xy dA) of a CCW polygon about the origin."""
    v = np.asarray(v, dtype=float)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    ixx = (c * (x * x + x * xn + xn * xn)).sum() / 12.0
    iyy = (c * (y * y + y * yn + yn * yn)).sum() / 12.0
    ixy = (c * (x * yn + 2 * x * y + 2 * xn * yn + xn * y)).sum() / 24.0
    return float(ixx), float(iyy), float(ixy)


def points_in_polygon(xy: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Even-odd (crossing number) test of points ``xy`` (N,2) in polygon ``v``.

    Vectorised over the points, loops over the edges; points outside the
    polygon's bounding box are rejected up front.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    v = np.asarray(v, dtype=float)
    out = np.zeros(len(xy), dtype=bool)
    lo, hi = v.min(axis=0), v.max(axis=0)
    sel = np.nonzero(
        (xy[:, 0] >= lo[0]) & (xy[:, 0] <= hi[0]) & (xy[:, 1] >= lo[1]) & (xy[:, 1] <= hi[1])
    )[0]
    if sel.size == 0:
        return out
    px, py = xy[sel, 0], xy[sel, 1]
    inside = np.zeros(sel.size, dtype=bool)
    n = len(v)
    for i in range(n):
        x1, y1 = v[i]
        x2, y2 = v[(i + 1) % n]
        if y1 == y2:
            continue
        cond = (y1 > py) != (y2 > py)
        if not cond.any():
            continue
        xint = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
        inside ^= cond & (px < xint)
    out[sel] = inside
    return out


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _monotone_chain(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    pts = sorted(set(pts))
    if len(pts) <= 2:
        return pts
    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (CCW vertices, no collinear points) by Andrew's monotone chain.

    For large inputs the hull of a coarse subsample is computed first and
    every point strictly inside it is discarded before the full pass (the
    coarse hull is contained in the true hull, so this is exact).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) > 1024:
        step = max(2, len(p) // 256)
        h = convex_hull(p[::step])
        if len(h) >= 3:
            e = np.roll(h, -1, axis=0) - h
            # strictly inside the coarse CCW hull: all cross products > 0
            d = (e[None, :, 0] * (p[:, None, 1] - h[None, :, 1])
                 - e[None, :, 1] * (p[:, None, 0] - h[None, :, 0]))
            scale = np.abs(p).max() + 1e-300
            keep = ~np.all(d > 1e-13 * scale * scale, axis=1)
            p = np.concatenate([p[keep], h])
    hull = _monotone_chain([(float(a), float(b)) for a, b in p])
    return np.array(hull, dtype=float).reshape(-1, 2)


def _segments_intersect(p1, p2, q1, q2) -> np.ndarray:
    """Vectorised closed-segment intersection test (touching counts)."""
    def orient(a, b, c):
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
            c[..., 0] - a[..., 0])

    d1 = orient(q1, q2, p1)
    d2 = orient(q1, q2, p2)
    d3 = orient(p1, p2, q1)
    d4 = orient(p1, p2, q2)
    proper = (((d1 > 0) & (d2 < 0)) | ((d1 < 0) & (d2 > 0))) & (
        ((d3 > 0) & (d4 < 0)) | ((d3 < 0) & (d4 > 0)))

    def on_seg(a, b, c, d):  # c collinear with a-b and within its box
        return (d == 0) & (np.minimum(a[..., 0], b[..., 0]) <= c[..., 0]) & (
            c[..., 0] <= np.maximum(a[..., 0], b[..., 0])) & (
            np.minimum(a[..., 1], b[..., 1]) <= c[..., 1]) & (
            c[..., 1] <= np.maximum(a[..., 1], b[..., 1]))

    return proper | on_seg(q1, q2, p1, d1) | on_seg(q1, q2, p2, d2) | on_seg(
        p1, p2, q1, d3) | on_seg(p1, p2, q2, d4)


def polygon_is_simple(v: np.ndarray) -> bool:
    """True if the closed polygon ``v`` has no self-intersection.

    All pairs of non-adjacent edges are tested (bounding-box filter, then an
    exact orientation test), in blocks so memory stays O(n) per block row.
    """
    v = np.asarray(v, dtype=float)
    n = len(v)
    if n < 3:
        return False
    a = v
    b = np.roll(v, -1, axis=0)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    block = max(1, 2_000_000 // n)
    jidx = np.arange(n)
    for i0 in range(0, n, block):
        i = np.arange(i0, min(n, i0 + block))
        I, J = np.meshgrid(i, jidx, indexing="ij")
        m = (J > I + 1) & ~((I == 0) & (J == n - 1))
        m &= np.all(lo[I] <= hi[J], axis=-1) & np.all(lo[J] <= hi[I], axis=-1)
        ii, jj = I[m], J[m]
        if ii.size and _segments_intersect(a[ii], b[ii], a[jj], b[jj]).any():
            return False
    # adjacent edges must not fold back onto each other (a spike)
    e1 = b - a
    e2 = np.roll(e1, -1, axis=0)
    cr = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    dt = (e1 * e2).sum(axis=1)
    if np.any((cr == 0.0) & (dt < 0.0)):
        return False
    return True


def _miter_vectors(v: np.ndarray) -> np.ndarray:
    """Per-vertex offset vectors m_i of a CCW polygon: moving every vertex by
    ``d * m_i`` shifts every edge outward, parallel to itself, by exactly d."""
    e = np.roll(v, -1, axis=0) - v
    L = np.hypot(e[:, 0], e[:, 1])
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / L[:, None]  # outward for CCW
    n_prev = np.roll(nrm, 1, axis=0)
    s = n_prev + nrm
    denom = 1.0 + (n_prev * nrm).sum(axis=1)
    denom = np.maximum(denom, 1e-6)  # cap the miter at ~1400 x d for needle corners
    return s / denom[:, None]


# --------------------------------------------------------------------------
# base classes
# --------------------------------------------------------------------------
class Shape(ABC):
    """A rigid 2-D grain in its body frame (area centroid at the origin)."""

    kind: str = "shape"

    # -- required ----------------------------------------------------------
    @abstractmethod
    def area(self) -> float: ...

    @abstractmethod
    def contains(self, xy) -> np.ndarray:
        """Boolean mask of the body-frame points ``xy`` (N,2) inside (or on) the grain."""

    @abstractmethod
    def outline(self, spacing: float) -> np.ndarray:
        """(M,2) boundary points, CCW, roughly ``spacing`` apart (arc length)."""

    @abstractmethod
    def bounding_radius(self) -> float:
        """max |x| over the grain (radius of the centroid-centred bounding circle)."""

    @abstractmethod
    def scaled(self, factor: float) -> "Shape": ...

    @abstractmethod
    def spec(self) -> dict[str, Any]:
        """A ``make_shape`` spec that rebuilds this exact shape."""

    @abstractmethod
    def polygon(self, n_vertices: int | None = None, tol: float = 1e-3) -> np.ndarray:
        """(n,2) CCW polygon approximating the boundary (vertices on it).

        Curved shapes place the vertices with a density ∝ sqrt(curvature) so
        the chord sagitta is roughly uniform; with ``n_vertices=None`` the count
        is chosen so the sagitta is <= ``tol * equivalent_radius()``.
        """

    # -- generic -----------------------------------------------------------
    def equivalent_radius(self) -> float:
        """sqrt(area/π): radius of the disk of the same area."""
        return math.sqrt(self.area() / math.pi)

    def inscribed_radius(self) -> float:
        """Radius of the largest centroid-centred disk inside the grain (0 if
        the centroid lies outside, possible for non-convex polygons)."""
        v = self.polygon()
        if not self.contains(np.zeros((1, 2)))[0]:
            return 0.0
        return float(_dist_points_to_polyline(np.zeros((1, 2)), v)[0])

    def second_moments(self) -> tuple[float, float, float]:
        """(Ixx, Iyy, Ixy) = (∫x² dA, ∫y² dA, ∫xy dA) about the centroid."""
        return polygon_second_moments(self.polygon(n_vertices=4096))

    def second_moment(self) -> float:
        """Polar second moment of area ∫ r² dA about the centroid
        (moment of inertia = density x this)."""
        ixx, iyy, _ = self.second_moments()
        return ixx + iyy

    def moment_of_inertia(self, density: float) -> float:
        """Mass moment of inertia (per unit thickness) about the centroid."""
        return density * self.second_moment()

    def aspect_ratio(self) -> float:
        """sqrt(λmin/λmax) of the second-moment tensor (b/a for an ellipse)."""
        ixx, iyy, ixy = self.second_moments()
        lam = np.linalg.eigvalsh(np.array([[ixx, ixy], [ixy, iyy]]))
        if lam[1] <= 0:
            return 1.0
        return float(math.sqrt(max(lam[0], 0.0) / lam[1]))

    def convexity(self) -> float:
        """Area / area of the convex hull (monotone chain on a fine outline)."""
        v = self._fine_outline()
        a = polygon_area(v)
        ha = polygon_area(convex_hull(v))
        return float(min(1.0, a / ha))

    def _fine_outline(self) -> np.ndarray:
        return self.polygon(n_vertices=8192)

    def scaled_to_equivalent_radius(self, R: float) -> "Shape":
        """A copy rescaled to area π R²."""
        R = _check_positive("R", R)
        return self.scaled(R / self.equivalent_radius())

    def describe(self) -> dict[str, float]:
        """Shape descriptors (for logs / scene summaries)."""
        return {
            "area": self.area(),
            "equivalent_radius": self.equivalent_radius(),
            "bounding_radius": self.bounding_radius(),
            "aspect_ratio": self.aspect_ratio(),
            "convexity": self.convexity(),
            "second_moment": self.second_moment(),
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.spec().items() if k != "type")
        return f"{type(self).__name__}({args})"

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and _spec_equal(self.spec(), other.spec())

    def __hash__(self) -> int:
        return hash(repr(self))


def _spec_equal(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for k in a:
        va, vb = np.asarray(a[k]), np.asarray(b[k])
        if va.shape != vb.shape or not np.array_equal(va, vb):
            return False
    return True


class _CurvedShape(Shape):
    """Shape with a smooth closed parametric boundary c(t), t in [0, 2π), CCW."""

    @abstractmethod
    def _curve(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c, c', c'') at parameters t, each (len(t), 2)."""

    def _dense(self, n: int):
        t = np.linspace(0.0, _TWO_PI, n, endpoint=False)
        c, d1, d2 = self._curve(t)
        return t, c, d1, d2

    def curvature(self, t) -> np.ndarray:
        """Signed curvature at parameters t (> 0 convex, < 0 concave)."""
        _, d1, d2 = self._curve(np.asarray(t, dtype=float))
        sp = np.hypot(d1[:, 0], d1[:, 1])
        return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / sp**3

    def outward_normal(self, t) -> np.ndarray:
        _, d1, _ = self._curve(np.asarray(t, dtype=float))
        sp = np.hypot(d1[:, 0], d1[:, 1])
        return np.stack([d1[:, 1], -d1[:, 0]], axis=1) / sp[:, None]

    def _n_dense(self) -> int:
        return 4096

    def perimeter(self) -> float:
        t, c, d1, _ = self._dense(self._n_dense() * 4)
        sp = np.hypot(d1[:, 0], d1[:, 1])
        return float(sp.mean() * _TWO_PI)

    def _resample(self, weight_fn, n_out: int) -> np.ndarray:
        """Parameters t_j equidistributing ∫ weight dt into n_out pieces."""
        n = max(self._n_dense() * 4, 8 * n_out)
        t = np.linspace(0.0, _TWO_PI, n + 1)
        w = weight_fn(t)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
        target = np.linspace(0.0, cum[-1], n_out, endpoint=False)
        return np.interp(target, cum, t)

    def _speed(self, t):
        _, d1, _ = self._curve(t)
        return np.hypot(d1[:, 0], d1[:, 1])

    def outline_params(self, spacing: float) -> np.ndarray:
        spacing = _check_positive("spacing", spacing)
        m = max(8, int(math.ceil(self.perimeter() / spacing)))
        return self._resample(self._speed, m)

    def outline(self, spacing: float) -> np.ndarray:
        return self._curve(self.outline_params(spacing))[0]

    def _poly_weight(self, t):
        _, d1, d2 = self._curve(t)
        sp = np.hypot(d1[:, 0], d1[:, 1])
        k = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / sp**3
        return np.sqrt(k + 1.0 / self.bounding_radius()) * sp

    def polygon_params(self, n_vertices: int | None = None, tol: float = 1e-3) -> np.ndarray:
        if n_vertices is None:
            t = np.linspace(0.0, _TWO_PI, self._n_dense() * 4 + 1)
            w = self._poly_weight(t)
            W = float(np.sum(0.5 * (w[1:] + w[:-1]) * np.diff(t)))
            n_vertices = int(math.ceil(W / math.sqrt(8.0 * tol * self.equivalent_radius())))
            n_vertices = max(32, min(n_vertices, 4096))
        n_vertices = int(n_vertices)
        if n_vertices < 3:
            raise ValueError(f"n_vertices must be >= 3 (got {n_vertices})")
        return self._resample(self._poly_weight, n_vertices)

    def polygon(self, n_vertices: int | None = None, tol: float = 1e-3) -> np.ndarray:
        return self._curve(self.polygon_params(n_vertices, tol))[0]

    def polygon_sagitta(self, t_vertices: np.ndarray, sub: int = 16) -> float:
        """Largest distance from the true boundary to the chord polygon with
        vertices at parameters ``t_vertices`` (outward side only)."""
        t0 = np.asarray(t_vertices, dtype=float)
        t1 = np.roll(t0, -1)
        t1 = np.where(t1 <= t0, t1 + _TWO_PI, t1)
        f = (np.arange(1, sub) / sub)[None, :]
        tm = t0[:, None] + (t1 - t0)[:, None] * f
        pm = self._curve(tm.ravel())[0].reshape(len(t0), sub - 1, 2)
        a = self._curve(t0)[0]
        e = np.roll(a, -1, axis=0) - a
        L = np.hypot(e[:, 0], e[:, 1])
        nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / L[:, None]
        h = ((pm - a[:, None, :]) * nrm[:, None, :]).sum(axis=2)
        return float(max(h.max(), 0.0))

    def _fine_outline(self) -> np.ndarray:
        return self._curve(np.linspace(0.0, _TWO_PI, 8192, endpoint=False))[0]


# --------------------------------------------------------------------------
# concrete shapes
# --------------------------------------------------------------------------
class Disk(_CurvedShape):
    """Disk of radius R."""

    kind = "disk"

    def __init__(self, R: float):
        self.R = _check_positive("R", R)

    def _curve(self, t):
        t = np.asarray(t, dtype=float)
        c, s = np.cos(t), np.sin(t)
        R = self.R
        return (np.stack([R * c, R * s], 1), np.stack([-R * s, R * c], 1),
                np.stack([-R * c, -R * s], 1))

    def area(self) -> float:
        return math.pi * self.R**2

    def contains(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return xy[:, 0] ** 2 + xy[:, 1] ** 2 <= self.R**2

    def bounding_radius(self) -> float:
        return self.R

    def inscribed_radius(self) -> float:
        return self.R

    def perimeter(self) -> float:
        return _TWO_PI * self.R

    def second_moments(self):
        i = math.pi * self.R**4 / 4.0
        return i, i, 0.0

    def aspect_ratio(self) -> float:
        return 1.0

    def convexity(self) -> float:
        return 1.0

    def scaled(self, factor: float) -> "Disk":
        return Disk(self.R * _check_positive("factor", factor))

    def spec(self):
        return {"type": "disk", "R": self.R}


class Ellipse(_CurvedShape):
    """Ellipse with semi-axes a (along body x) and b (along body y)."""

    kind = "ellipse"

    def __init__(self, a: float, b: float):
        self.a = _check_positive("a", a)
        self.b = _check_positive("b", b)

    @classmethod
    def from_aspect_ratio(cls, AR: float, R_eq: float) -> "Ellipse":
        """Ellipse with b/a = AR (0 < AR <= 1) and area π R_eq²
        (a = R_eq/sqrt(AR), b = R_eq sqrt(AR))."""
        AR = _check_range("AR", AR, 0.0, 1.0, lo_open=True)
        R_eq = _check_positive("R", R_eq)
        a, b = R_eq / math.sqrt(AR), R_eq * math.sqrt(AR)
        if not (_R_MIN <= b and a <= _R_MAX):
            raise ValueError(f"AR={AR!r} with R={R_eq!r} gives semi-axes outside "
                             f"[{_R_MIN:g}, {_R_MAX:g}]; use a larger AR")
        return cls(a, b)

    def _curve(self, t):
        t = np.asarray(t, dtype=float)
        c, s = np.cos(t), np.sin(t)
        a, b = self.a, self.b
        return (np.stack([a * c, b * s], 1), np.stack([-a * s, b * c], 1),
                np.stack([-a * c, -b * s], 1))

    def area(self) -> float:
        return math.pi * self.a * self.b

    def contains(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return (xy[:, 0] / self.a) ** 2 + (xy[:, 1] / self.b) ** 2 <= 1.0

    def bounding_radius(self) -> float:
        return max(self.a, self.b)

    def inscribed_radius(self) -> float:
        return min(self.a, self.b)

    def second_moments(self):
        a, b = self.a, self.b
        return math.pi * a**3 * b / 4.0, math.pi * a * b**3 / 4.0, 0.0

    def aspect_ratio(self) -> float:
        return min(self.a, self.b) / max(self.a, self.b)

    def convexity(self) -> float:
        return 1.0

    def scaled(self, factor: float) -> "Ellipse":
        f = _check_positive("factor", factor)
        return Ellipse(self.a * f, self.b * f)

    def spec(self):
        return {"type": "ellipse", "a": self.a, "b": self.b}


class Sunflower(_CurvedShape):
    """k-petal sunflower: polar boundary r(θ) = r0 (1 + A cos(k θ)).

    ``amplitude`` A in [0, 1), ``petals`` k >= 3 (integer).  Petal tips lie on
    θ = 2πj/k (r = r0(1+A)), valleys on θ = π(2j+1)/k (r = r0(1-A)).  The
    grain is convex (CV = 1) for A <= 1/(1+k²).
    """

    kind = "sunflower"

    def __init__(self, r0: float, amplitude: float, petals: int = 13):
        self.r0 = _check_positive("r0", r0)
        self.amplitude = _check_range("amplitude", amplitude, 0.0, 1.0, hi_open=True)
        self.petals = _check_petals(petals)

    # ----- constructors ------------------------------------------------------
    @classmethod
    def from_convexity(cls, CV: float, R_eq: float, petals: int = 13) -> "Sunflower":
        """Sunflower of convexity ``CV`` and area π R_eq².

        The amplitude is found by bisection (Illinois-accelerated) on A in
        [1/(1+k²), 0.95] (CV(A) is monotone decreasing there) until
        |convexity() - CV| < 1e-7; r0 then
        follows from the area: r0 = R_eq / sqrt(1 + A²/2).

        Amplitudes for 13 petals (the seed paper's grains)::

            CV = 0.91  ->  A = 0.06759   (r0 = 0.99886 R_eq, r_max = 1.0664 R_eq)
            CV = 0.84  ->  A = 0.11455   (r0 = 0.99674 R_eq, r_max = 1.1109 R_eq)
            CV = 0.74  ->  A = 0.19554   (r0 = 0.99058 R_eq, r_max = 1.1843 R_eq)

        The achievable range for 13 petals is CV in [0.3966, 1]
        (see :meth:`convexity_range`).
        """
        petals = _check_petals(petals)
        R_eq = _check_positive("R", R_eq)
        lo, hi = cls.convexity_range(petals)
        CV = _check_range("CV", CV, lo, hi)
        A = _amplitude_for_convexity(float(CV), petals)
        return cls(R_eq / math.sqrt(1.0 + 0.5 * A * A), A, petals)

    @staticmethod
    def convexity_range(petals: int = 13) -> tuple[float, float]:
        """(CV_min, 1): convexities reachable with 0 <= A <= 0.95."""
        petals = _check_petals(petals)
        return _convexity_of(SUNFLOWER_MAX_AMPLITUDE, petals), 1.0

    # ----- geometry ----------------------------------------------------------
    def radius_at(self, theta) -> np.ndarray:
        return self.r0 * (1.0 + self.amplitude * np.cos(self.petals * np.asarray(theta)))

    def _curve(self, t):
        t = np.asarray(t, dtype=float)
        k, A, r0 = self.petals, self.amplitude, self.r0
        ck, sk = np.cos(k * t), np.sin(k * t)
        r = r0 * (1.0 + A * ck)
        r1 = -r0 * A * k * sk
        r2 = -r0 * A * k * k * ck
        c, s = np.cos(t), np.sin(t)
        p = np.stack([r * c, r * s], 1)
        d1 = np.stack([r1 * c - r * s, r1 * s + r * c], 1)
        d2 = np.stack([r2 * c - 2 * r1 * s - r * c, r2 * s + 2 * r1 * c - r * s], 1)
        return p, d1, d2

    def _n_dense(self) -> int:
        return 512 * self.petals

    def area(self) -> float:
        return math.pi * self.r0**2 * (1.0 + 0.5 * self.amplitude**2)

    def contains(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        r2 = xy[:, 0] ** 2 + xy[:, 1] ** 2
        th = np.arctan2(xy[:, 1], xy[:, 0])
        return r2 <= self.radius_at(th) ** 2

    def bounding_radius(self) -> float:
        return self.r0 * (1.0 + self.amplitude)

    def inscribed_radius(self) -> float:
        return self.r0 * (1.0 - self.amplitude)

    def second_moments(self):
        A = self.amplitude
        J = 0.5 * math.pi * self.r0**4 * (1.0 + 3 * A**2 + 0.375 * A**4)
        return 0.5 * J, 0.5 * J, 0.0

    def aspect_ratio(self) -> float:
        return 1.0  # k >= 3-fold symmetry: isotropic second moments

    def convexity(self) -> float:
        return _convexity_of(self.amplitude, self.petals)

    def scaled(self, factor: float) -> "Sunflower":
        return Sunflower(self.r0 * _check_positive("factor", factor), self.amplitude, self.petals)

    def spec(self):
        return {"type": "sunflower", "r0": self.r0, "amplitude": self.amplitude,
                "petals": self.petals}


@lru_cache(maxsize=512)
def _convexity_of(A: float, petals: int) -> float:
    """Convexity of the unit sunflower (r0 = 1) by monotone chain on a fine outline.

    Points strictly inside the circle inscribed in the k-gon of petal tips,
    r < (1 + A) cos(π/k), cannot be hull vertices and are dropped first.
    """
    if A <= 1.0 / (1.0 + petals * petals):
        return 1.0
    t = np.linspace(0.0, _TWO_PI, 512 * petals, endpoint=False)
    r = 1.0 + A * np.cos(petals * t)
    v = np.stack([r * np.cos(t), r * np.sin(t)], 1)
    cand = v[r >= (1.0 + A) * math.cos(math.pi / petals) * (1.0 - 1e-12)]
    return float(min(1.0, polygon_area(v) / polygon_area(convex_hull(cand))))


@lru_cache(maxsize=256)
def _amplitude_for_convexity(CV: float, petals: int) -> float:
    """Solve CV(A) = CV on [1/(1+k²), 0.95] (CV decreasing in A) by bisection,
    accelerated with Illinois false-position steps; |CV(A) - CV| < 1e-7."""
    if CV >= 1.0:
        return 0.0
    lo, hi = 1.0 / (1.0 + petals * petals), SUNFLOWER_MAX_AMPLITUDE
    glo, ghi = 1.0 - CV, _convexity_of(hi, petals) - CV
    if ghi >= 0.0:
        return hi
    side = 0
    mid = 0.5 * (lo + hi)
    for it in range(100):
        # false position (Illinois) with a bisection fallback every 4th step
        mid = 0.5 * (lo + hi) if it % 4 == 3 else (lo * ghi - hi * glo) / (ghi - glo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        g = _convexity_of(mid, petals) - CV
        if abs(g) < 1e-7 or hi - lo < 1e-12:
            break
        if g > 0.0:
            lo, glo = mid, g
            if side == 1:
                ghi *= 0.5
            side = 1
        else:
            hi, ghi = mid, g
            if side == -1:
                glo *= 0.5
            side = -1
    return float(mid)


def sunflower_convexity_analytic(A: float, petals: int) -> float:
    """Independent (semi-analytic) convexity of r = 1 + A cos(kθ).

    By symmetry each valley (direction ψ = π/k) is bridged by a hull edge
    perpendicular to ψ touching the curve at θ* and 2ψ - θ*, where θ*
    maximises r(θ) cos(θ - ψ) on [0, ψ]; the hull is these k triangles plus
    the curve sectors around the tips.  Used to cross-check the monotone chain.
    """
    k = petals
    psi = math.pi / k
    th = np.linspace(0.0, psi, 200001)
    f = (1 + A * np.cos(k * th)) * np.cos(th - psi)
    i = int(np.argmax(f))
    # refine with a few Newton steps on f'(θ) = r' cos - r sin
    t = th[i]
    for _ in range(30):
        r = 1 + A * math.cos(k * t)
        r1 = -A * k * math.sin(k * t)
        r2 = -A * k * k * math.cos(k * t)
        g = r1 * math.cos(t - psi) - r * math.sin(t - psi)
        dg = r2 * math.cos(t - psi) - 2 * r1 * math.sin(t - psi) - r * math.cos(t - psi)
        if dg == 0:
            break
        t_new = t - g / dg
        if not (0.0 <= t_new <= psi):
            break
        t = t_new
    if t >= psi - 1e-12:
        return 1.0

    def sector(t0):  # (1/2)∫_0^t0 r² dθ
        return 0.5 * (t0 + 2 * A * math.sin(k * t0) / k + A * A * (0.5 * t0 + math.sin(2 * k * t0) / (4 * k)))

    rs = 1 + A * math.cos(k * t)
    hull = k * (2 * sector(t) + 0.5 * rs * rs * math.sin(2 * (psi - t)))
    area = math.pi * (1 + 0.5 * A * A)
    return area / hull


class Polygon(Shape):
    """Simple polygon; stored CCW with its area centroid at the origin."""

    kind = "polygon"

    def __init__(self, vertices):
        v = _check_vertices(vertices)
        if polygon_area(v) < 0:
            v = v[::-1].copy()
        c = polygon_centroid(v)
        if np.abs(c).max() > 8 * np.finfo(float).eps * np.abs(v).max():
            v = v - c  # (skipped when already centred, so spec() round-trips exactly)
        self.vertices = v

    def area(self) -> float:
        return polygon_area(self.vertices)

    def contains(self, xy) -> np.ndarray:
        return points_in_polygon(xy, self.vertices)

    def _edges(self):
        v = self.vertices
        e = np.roll(v, -1, axis=0) - v
        return v, e, np.hypot(e[:, 0], e[:, 1])

    def perimeter(self) -> float:
        return float(self._edges()[2].sum())

    def outline(self, spacing: float) -> np.ndarray:
        """Boundary points <= ``spacing`` apart; every vertex is included."""
        spacing = _check_positive("spacing", spacing)
        v, e, L = self._edges()
        pts = []
        for i in range(len(v)):
            m = max(1, int(math.ceil(L[i] / spacing)))
            f = np.arange(m)[:, None] / m
            pts.append(v[i] + f * e[i])
        return np.concatenate(pts)

    def polygon(self, n_vertices: int | None = None, tol: float = 1e-3) -> np.ndarray:
        return self.vertices.copy()

    def _fine_outline(self) -> np.ndarray:
        return self.vertices

    def bounding_radius(self) -> float:
        return float(np.hypot(self.vertices[:, 0], self.vertices[:, 1]).max())

    def second_moments(self):
        return polygon_second_moments(self.vertices)

    def convexity(self) -> float:
        return float(min(1.0, self.area() / polygon_area(convex_hull(self.vertices))))

    def scaled(self, factor: float) -> "Polygon":
        f = _check_positive("factor", factor)
        v = self.vertices * f
        a = abs(polygon_area(v))
        if not (np.all(np.isfinite(v)) and np.abs(v).max() <= _R_MAX and a >= _R_MIN**2):
            raise ValueError(f"factor {f:g} takes the polygon outside the allowed size range")
        p = object.__new__(Polygon)  # scaling keeps it simple, CCW and centred
        p.vertices = v
        return p

    def spec(self):
        return {"type": "polygon", "vertices": self.vertices.tolist()}


# --------------------------------------------------------------------------
# small geometric utilities used by clumps / packing / tests
# --------------------------------------------------------------------------
def _dist_points_to_polyline(p: np.ndarray, v: np.ndarray, closed: bool = True,
                             chunk: int = 256, cutoff: float | None = None) -> np.ndarray:
    """Euclidean distance from each point p (N,2) to the polyline v (M,2).

    With ``cutoff``, distances larger than it are only guaranteed to be
    reported as >= cutoff (segments farther than that from a chunk's bounding
    box are skipped; pass spatially coherent points for speed).
    """
    p = np.asarray(p, dtype=float).reshape(-1, 2)
    a = np.asarray(v, dtype=float)
    b = np.roll(a, -1, axis=0) if closed else a[1:]
    if not closed:
        a = a[:-1]
    e = b - a
    ee = (e * e).sum(axis=1)
    ee = np.where(ee == 0.0, 1.0, ee)
    smin = np.minimum(a, b)
    smax = np.maximum(a, b)
    out = np.empty(len(p))
    for s in range(0, len(p), chunk):
        q = p[s:s + chunk]
        if cutoff is not None:
            lo = q.min(axis=0) - cutoff
            hi = q.max(axis=0) + cutoff
            sel = np.nonzero(np.all(smax >= lo, axis=1) & np.all(smin <= hi, axis=1))[0]
            if sel.size == 0:
                out[s:s + chunk] = np.inf
                continue
            aa, ea, eea = a[sel], e[sel], ee[sel]
        else:
            aa, ea, eea = a, e, ee
        dx = q[:, None, 0] - aa[None, :, 0]
        dy = q[:, None, 1] - aa[None, :, 1]
        u = np.clip((dx * ea[None, :, 0] + dy * ea[None, :, 1]) / eea[None, :], 0.0, 1.0)
        fx = dx - u * ea[None, :, 0]
        fy = dy - u * ea[None, :, 1]
        out[s:s + chunk] = np.sqrt((fx * fx + fy * fy).min(axis=1))
    return out


def rotation_matrix(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


# --------------------------------------------------------------------------
# validation + make_shape
# --------------------------------------------------------------------------
def _as_float(name: str, x) -> float:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number (got {x!r:.60})")
    try:
        v = float(x)
    except (OverflowError, ValueError, TypeError):
        raise ValueError(f"{name} must be a real number (got {x!r:.60})") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite (got {v!r})")
    return v


def _check_positive(name: str, x) -> float:
    v = _as_float(name, x)
    if not (_R_MIN <= v <= _R_MAX):
        raise ValueError(f"{name} must be > 0 (allowed range [{_R_MIN:g}, {_R_MAX:g}]; got {v!r})")
    return v


def _check_range(name, x, lo, hi, lo_open=False, hi_open=False) -> float:
    v = _as_float(name, x)
    ok_lo = v > lo if lo_open else v >= lo
    ok_hi = v < hi if hi_open else v <= hi
    if not (ok_lo and ok_hi):
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{name} must be in {lb}{lo:.6g}, {hi:.6g}{rb} (got {v!r})")
    return v


def _check_petals(k) -> int:
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer, float, np.floating)):
        raise ValueError(f"petals must be an integer in [3, 64] (got {k!r:.60})")
    if isinstance(k, (float, np.floating)):
        if not (math.isfinite(k) and float(k).is_integer()):
            raise ValueError(f"petals must be an integer in [3, 64] (got {k!r})")
    k = int(k)
    if not 3 <= k <= 64:
        raise ValueError(f"petals must be an integer in [3, 64] (got {k})")
    return k


def _check_vertices(vertices) -> np.ndarray:
    msg = "vertices must be a list of >= 3 [x, y] pairs of finite numbers forming a simple polygon"
    if isinstance(vertices, (str, bytes, dict)):
        raise ValueError(f"{msg} (got {type(vertices).__name__})")
    try:
        rows = list(vertices)
        if any(isinstance(c, (bool, np.bool_, str, bytes)) for r in rows for c in r):
            raise TypeError
        v = np.array(rows, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{msg} (could not read them as numbers)") from None
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"{msg} (got shape {v.shape})")
    if not np.all(np.isfinite(v)) or np.abs(v).max() > _R_MAX:
        raise ValueError(f"{msg} (non-finite or |coordinate| > {_R_MAX:g})")
    d = np.roll(v, -1, axis=0) - v
    if np.any((d[:, 0] == 0) & (d[:, 1] == 0)):
        raise ValueError(f"{msg} (repeated consecutive vertex)")
    ext = float(np.ptp(v, axis=0).max())
    a = abs(polygon_area(v))
    if not (a > 1e-10 * ext * ext) or a < _R_MIN**2:
        raise ValueError(f"{msg} (zero or negligible area)")
    if len(np.unique(v, axis=0)) != len(v):
        raise ValueError(f"{msg} (repeated vertex)")
    if not polygon_is_simple(v):
        raise ValueError(f"{msg} (edges cross or touch)")
    return v


_SPEC_KEYS = {
    "disk": ({"R"}, set()),
    "ellipse": (set(), {"AR", "R", "a", "b"}),
    "sunflower": (set(), {"CV", "R", "petals", "amplitude", "r0"}),
    "polygon": ({"vertices"}, {"R"}),
}


def make_shape(spec: dict) -> Shape:
    """Build a shape from a scene-file style dict.

    * ``{"type": "disk", "R": R}``
    * ``{"type": "ellipse", "AR": AR, "R": R}`` (AR in (0, 1], area π R²) or
      ``{"type": "ellipse", "a": a, "b": b}``
    * ``{"type": "sunflower", "CV": CV, "petals": 13, "R": R}`` (CV in the
      achievable range for the petal count, see
      :meth:`Sunflower.convexity_range`) or ``{"type": "sunflower",
      "amplitude": A, "petals": k, "r0": r0}``; ``R`` may also be combined
      with ``amplitude`` (then r0 is set by the area)
    * ``{"type": "polygon", "vertices": [[x, y], ...], "R": R}`` (R optional:
      rescale to area π R²)

    A ``Shape`` passes through unchanged.  Bad input raises ``ValueError`` with
    a one-line message naming the key and the allowed range.
    """
    if isinstance(spec, Shape):
        return spec
    if not isinstance(spec, dict):
        raise ValueError(f"shape spec must be a dict with a 'type' key (got {type(spec).__name__})")
    typ = spec.get("type")
    if not isinstance(typ, str) or typ.lower() not in _SPEC_KEYS:
        raise ValueError(f"type must be one of {sorted(_SPEC_KEYS)} (got {typ!r:.60})")
    typ = typ.lower()
    required, optional = _SPEC_KEYS[typ]
    keys = set(spec) - {"type"}
    unknown = keys - required - optional
    if unknown:
        art = "an" if typ[0] in "aeiou" else "a"
        raise ValueError(f"unknown key {sorted(map(str, unknown))[0]!r} for {art} {typ}; "
                         f"allowed keys: {sorted(required | optional)}")
    for k in required:
        if k not in spec:
            raise ValueError(f"missing key {k!r} for {'an' if typ[0] in 'aeiou' else 'a'} {typ}")

    if typ == "disk":
        return Disk(_check_positive("R", spec["R"]))

    if typ == "ellipse":
        if "AR" in spec or "R" in spec:
            if "a" in spec or "b" in spec:
                raise ValueError("ellipse: give either AR and R, or a and b (not both)")
            for k in ("AR", "R"):
                if k not in spec:
                    raise ValueError(f"missing key {k!r} for an ellipse (AR in (0, 1], R > 0)")
            AR = _check_range("AR", spec["AR"], 0.0, 1.0, lo_open=True)
            return Ellipse.from_aspect_ratio(AR, _check_positive("R", spec["R"]))
        for k in ("a", "b"):
            if k not in spec:
                raise ValueError(f"missing key {k!r} for an ellipse (give AR and R, or a and b)")
        return Ellipse(_check_positive("a", spec["a"]), _check_positive("b", spec["b"]))

    if typ == "sunflower":
        petals = _check_petals(spec.get("petals", 13))
        if "CV" in spec:
            if "amplitude" in spec or "r0" in spec:
                raise ValueError("sunflower: give CV (with R) or amplitude (with r0 or R), not both")
            if "R" not in spec:
                raise ValueError("missing key 'R' for a sunflower given by CV (R > 0)")
            lo, hi = Sunflower.convexity_range(petals)
            CV = _check_range("CV", spec["CV"], lo, hi)
            return Sunflower.from_convexity(CV, _check_positive("R", spec["R"]), petals)
        if "amplitude" not in spec:
            raise ValueError("missing key 'CV' (or 'amplitude') for a sunflower")
        A = _check_range("amplitude", spec["amplitude"], 0.0, SUNFLOWER_MAX_AMPLITUDE)
        if ("r0" in spec) == ("R" in spec):
            raise ValueError("sunflower with amplitude: give exactly one of r0 or R (> 0)")
        if "r0" in spec:
            return Sunflower(_check_positive("r0", spec["r0"]), A, petals)
        R = _check_positive("R", spec["R"])
        return Sunflower(R / math.sqrt(1.0 + 0.5 * A * A), A, petals)

    # polygon
    poly = Polygon(spec["vertices"])
    if "R" in spec:
        poly = poly.scaled_to_equivalent_radius(_check_positive("R", spec["R"]))
    return poly
