"""Shapes, lattice fill and DEM clumps against analytic values."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpc_sphdem.geometry import clumps, lattice
from hpc_sphdem.geometry.shapes import (
    Disk,
    Ellipse,
    Polygon,
    Shape,
    Sunflower,
    convex_hull,
    make_shape,
    polygon_area,
    polygon_centroid,
    sunflower_convexity_analytic,
)

PI = math.pi
R = 1.0


def star(n=5, ro=1.0, ri=0.45, phase=0.0):
    a = phase + PI * np.arange(2 * n) / n
    r = np.where(np.arange(2 * n) % 2 == 0, ro, ri)
    return np.stack([r * np.cos(a), r * np.sin(a)], 1)


def paper_shapes():
    return {
        "disk": Disk(R),
        "ellipse33": Ellipse.from_aspect_ratio(0.33, R),
        "ellipse66": Ellipse.from_aspect_ratio(0.66, R),
        "sun91": Sunflower.from_convexity(0.91, R),
        "sun84": Sunflower.from_convexity(0.84, R),
        "sun74": Sunflower.from_convexity(0.74, R),
    }


# ----------------------------------------------------------------------------- areas / moments
def test_disk_exact():
    d = Disk(0.3)
    assert d.area() == pytest.approx(PI * 0.09, rel=1e-15)
    assert d.second_moment() == pytest.approx(PI * 0.3**4 / 2, rel=1e-15)
    assert d.equivalent_radius() == pytest.approx(0.3, rel=1e-15)
    assert d.bounding_radius() == d.inscribed_radius() == 0.3
    assert d.aspect_ratio() == 1.0 and d.convexity() == 1.0
    # the generic (polygon) moments agree with the analytic override
    assert Shape.second_moments(d)[0] == pytest.approx(PI * 0.3**4 / 4, rel=1e-6)


def test_ellipse_exact():
    a, b = 2.0, 0.5
    e = Ellipse(a, b)
    assert e.area() == pytest.approx(PI * a * b, rel=1e-15)
    ixx, iyy, ixy = e.second_moments()
    assert ixx == pytest.approx(PI * a**3 * b / 4, rel=1e-15)
    assert iyy == pytest.approx(PI * a * b**3 / 4, rel=1e-15)
    assert ixy == 0.0
    assert e.second_moment() == pytest.approx(PI * a * b * (a * a + b * b) / 4, rel=1e-15)
    assert e.aspect_ratio() == pytest.approx(0.25, rel=1e-15)
    # generic polygon-based moments and aspect ratio agree
    gx, gy, gxy = Shape.second_moments(e)
    assert gx == pytest.approx(ixx, rel=1e-5) and gy == pytest.approx(iyy, rel=1e-5)
    assert abs(gxy) < 1e-9
    assert Shape.aspect_ratio(e) == pytest.approx(0.25, rel=1e-5)


@pytest.mark.parametrize("AR", [0.33, 0.66, 1.0])
def test_ellipse_from_aspect_ratio(AR):
    e = Ellipse.from_aspect_ratio(AR, 0.01)
    assert e.aspect_ratio() == pytest.approx(AR, rel=1e-12)
    assert e.area() == pytest.approx(PI * 1e-4, rel=1e-12)
    assert e.a >= e.b


def test_polygon_shoelace_centroid_and_orientation():
    # L-shape of three unit squares, given clockwise and shifted
    L = np.array([[0, 0], [0, 2], [1, 2], [1, 1], [2, 1], [2, 0]], float) + [5.0, -3.0]
    assert polygon_area(L) == pytest.approx(-3.0)  # CW -> negative
    c = polygon_centroid(L)
    # centroid of the L: squares at (0.5,0.5), (0.5,1.5), (1.5,0.5)
    assert c == pytest.approx([5.0 + 2.5 / 3, -3.0 + 2.5 / 3], abs=1e-12)
    p = Polygon(L)
    assert p.area() == pytest.approx(3.0, rel=1e-14)
    assert polygon_area(p.vertices) > 0  # CCW enforced
    assert polygon_centroid(p.vertices) == pytest.approx([0, 0], abs=1e-12)
    assert p.convexity() == pytest.approx(3.0 / 3.5, rel=1e-12)  # hull = square minus a half unit


def test_rectangle_moments_and_aspect_ratio():
    w, h = 2.0, 1.0
    p = Polygon([[0, 0], [w, 0], [w, h], [0, h]])
    ixx, iyy, ixy = p.second_moments()
    assert ixx == pytest.approx(h * w**3 / 12, rel=1e-12)
    assert iyy == pytest.approx(w * h**3 / 12, rel=1e-12)
    assert ixy == pytest.approx(0.0, abs=1e-12)
    assert p.aspect_ratio() == pytest.approx(h / w, rel=1e-12)
    assert p.bounding_radius() == pytest.approx(math.hypot(1, 0.5))


def test_convexity_of_convex_shapes_is_one():
    for s in (Disk(1.0), Ellipse(3.0, 1.0), Sunflower(1.0, 0.004, 13)):
        assert s.convexity() == 1.0
        assert Shape.convexity(s) == pytest.approx(1.0, abs=1e-12)  # generic hull route


@pytest.mark.parametrize("n,ri", [(5, 0.45), (4, 0.3), (8, 0.6)])
def test_star_polygon_convexity_by_hand(n, ri):
    p = Polygon(star(n, 1.0, ri))
    # star area n*ro*ri*sin(pi/n); hull is the regular n-gon of radius ro
    assert p.area() == pytest.approx(n * ri * math.sin(PI / n), rel=1e-12)
    assert p.convexity() == pytest.approx(ri / math.cos(PI / n), rel=1e-12)
    h = convex_hull(p.vertices)
    assert len(h) == n and polygon_area(h) == pytest.approx(0.5 * n * math.sin(2 * PI / n))


def test_convex_hull_many_points():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(5000, 2))
    h = convex_hull(pts)
    # every point inside or on the hull, hull CCW and convex
    e = np.roll(h, -1, 0) - h
    cross = e[None, :, 0] * (pts[:, None, 1] - h[None, :, 1]) - e[None, :, 1] * (
        pts[:, None, 0] - h[None, :, 0])
    assert (cross >= -1e-12).all()
    assert polygon_area(h) > 0


# ----------------------------------------------------------------------------- sunflowers
SUN_AMPLITUDES = {0.91: 0.06759, 0.84: 0.11455, 0.74: 0.19554}


@pytest.mark.parametrize("CV", [0.91, 0.84, 0.74])
def test_sunflower_from_convexity(CV):
    s = Sunflower.from_convexity(CV, R, petals=13)
    assert s.petals == 13
    assert abs(s.convexity() - CV) < 1e-4
    assert abs(sunflower_convexity_analytic(s.amplitude, 13) - CV) < 1e-4  # independent route
    assert s.area() == pytest.approx(PI * R * R, rel=1e-6)
    assert s.equivalent_radius() == pytest.approx(R, rel=1e-6)
    assert s.amplitude == pytest.approx(SUN_AMPLITUDES[CV], abs=2e-5)  # as documented
    # analytic area / second moment vs a fine polygon
    v = s.polygon(n_vertices=20000)
    assert polygon_area(v) == pytest.approx(s.area(), rel=1e-6)
    assert Shape.second_moment(s) == pytest.approx(s.second_moment(), rel=1e-5)
    assert s.aspect_ratio() == 1.0
    assert Shape.aspect_ratio(s) == pytest.approx(1.0, abs=1e-6)
    assert polygon_centroid(v) == pytest.approx([0, 0], abs=1e-9)


def test_sunflower_convexity_range_and_monotone():
    lo, hi = Sunflower.convexity_range(13)
    assert hi == 1.0 and 0.3 < lo < 0.5
    cvs = [Sunflower(1.0, A, 13).convexity() for A in np.linspace(0.0, 0.95, 12)]
    assert all(b < a + 1e-12 for a, b in zip(cvs, cvs[1:]))
    with pytest.raises(ValueError, match="CV"):
        Sunflower.from_convexity(lo - 0.01, 1.0)
    assert Sunflower.from_convexity(1.0, 2.0).amplitude == 0.0


def test_sunflower_geometry():
    s = Sunflower(2.0, 0.2, 13)
    assert s.bounding_radius() == pytest.approx(2.4)
    assert s.inscribed_radius() == pytest.approx(1.6)
    tip = np.array([[2.399, 0.0], [2.401, 0.0]])
    assert s.contains(tip).tolist() == [True, False]
    valley = 1.6 * np.array([[math.cos(PI / 13), math.sin(PI / 13)]])
    assert s.contains(valley * 0.999)[0] and not s.contains(valley * 1.001)[0]


# ----------------------------------------------------------------------------- generic interface
@pytest.mark.parametrize("name", list(paper_shapes()) + ["star", "L"])
def test_outline_scaling_and_bounds(name):
    if name == "star":
        s = Polygon(star())
    elif name == "L":
        s = Polygon([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]])
    else:
        s = paper_shapes()[name]
    sp = 0.02 * s.equivalent_radius()
    out = s.outline(sp)
    steps = np.hypot(*(np.roll(out, -1, 0) - out).T)
    assert steps.max() <= sp * 1.05
    if not isinstance(s, Polygon):
        assert steps.min() >= sp * 0.8  # evenly spaced along the arc
    assert polygon_area(out) > 0  # CCW ordered
    assert polygon_area(out) == pytest.approx(s.area(), rel=2e-3)
    r = np.hypot(out[:, 0], out[:, 1])
    assert r.max() <= s.bounding_radius() * (1 + 1e-12)
    assert r.max() >= s.bounding_radius() * (1 - 1e-3)
    # points just inside / outside the outline along the radius
    assert s.contains(out * (1 - 1e-3)).mean() > 0.99
    assert not s.contains(out * (1 + 1e-2)).any() or isinstance(s, Polygon)
    t = s.scaled_to_equivalent_radius(0.01)
    assert t.area() == pytest.approx(PI * 1e-4, rel=1e-9)
    assert t.equivalent_radius() == pytest.approx(0.01, rel=1e-9)
    assert t.convexity() == pytest.approx(s.convexity(), abs=1e-6)
    assert t.aspect_ratio() == pytest.approx(s.aspect_ratio(), abs=1e-9)
    assert make_shape(s.spec()) == s


def test_contains_vectorised_area_monte_carlo():
    rng = np.random.default_rng(0)
    for s in paper_shapes().values():
        rb = s.bounding_radius()
        p = rng.uniform(-rb, rb, size=(200_000, 2))
        frac = s.contains(p).mean() * (2 * rb) ** 2
        assert frac == pytest.approx(s.area(), rel=0.01)


# ----------------------------------------------------------------------------- lattice
@pytest.mark.parametrize("name", list(paper_shapes()))
def test_fill_shape_count_matches_area(name):
    s = paper_shapes()[name]
    dp = 2 * R / 30  # the paper's dp = D/30
    rng = np.random.default_rng(7)
    counts = []
    for _ in range(8):
        c = rng.uniform(-5, 5, size=2)
        a = rng.uniform(0, 2 * PI)
        pts = lattice.fill_shape(s, dp, c, a, origin=(0.3, -0.1))
        counts.append(len(pts))
        # on the lattice, inside the placed grain
        ij = (pts - [0.3, -0.1]) / dp - 0.5
        assert np.allclose(ij, np.round(ij), atol=1e-9)
        assert s.contains(lattice.body_frame(pts, c, a)).all()
    # realised area fraction = N dp^2 / area: within 2 % each, within 0.5 % on average
    ratio = np.array(counts) * dp * dp / s.area()
    assert np.all(np.abs(ratio - 1) < 0.02), ratio
    assert abs(ratio.mean() - 1) < 0.005


def test_fill_shape_complement_and_large():
    s = Ellipse.from_aspect_ratio(0.33, 1.0)
    dp = 1.0 / 178.0  # ~1e5 points
    import time

    t0 = time.perf_counter()
    pts = lattice.fill_shape(s, dp, (0.0, 0.0), 0.4)
    assert time.perf_counter() - t0 < 2.0
    assert len(pts) == pytest.approx(s.area() / dp**2, rel=2e-3)
    assert len(pts) > 90_000
    # the fluid lattice is the complement: box lattice minus grain points
    box_i = np.arange(-400, 400)
    X, Y = np.meshgrid((box_i + 0.5) * dp, (box_i + 0.5) * dp, indexing="ij")
    allp = np.stack([X.ravel(), Y.ravel()], 1)
    inside = s.contains(lattice.body_frame(allp, (0.0, 0.0), 0.4))
    assert inside.sum() == len(pts)


def test_body_frame_roundtrip_and_rotation():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(50, 2))
    c, a = (1.5, -2.0), 0.7
    b = lattice.body_frame(p, c, a)
    assert np.allclose(lattice.world_frame(b, c, a), p)
    # body x axis maps to direction angle a
    w = lattice.world_frame([[1.0, 0.0]], c, a)[0] - c
    assert w == pytest.approx([math.cos(a), math.sin(a)])


def test_fill_shape_periodic_wrap():
    s = Disk(0.5)
    dp = 0.05
    pts = lattice.fill_shape(s, dp, (0.1, 1.0), 0.0, origin=(0.0, 0.0), period_x=4.0)
    assert pts[:, 0].min() >= 0 and pts[:, 0].max() < 4.0
    ref = lattice.fill_shape(s, dp, (2.1, 1.0), 0.0)  # same grain, away from the seam
    assert len(pts) == len(ref)
    with pytest.raises(ValueError, match="period_x"):
        lattice.fill_shape(s, dp, (0.1, 1.0), 0.0, period_x=4.01)


# ----------------------------------------------------------------------------- clumps
@pytest.mark.parametrize("name", list(paper_shapes()))
def test_clump_envelope_follows_outline(name):
    s = paper_shapes()[name]
    dp = 2 * R / 30
    centres, r = clumps.clump_spheres(s, dp)
    assert r == pytest.approx(dp / 2)
    q = clumps.clump_quality(s, centres, r)
    assert q["max_spacing"] <= r * (1 + 1e-9)  # no gap lets a sphere through
    assert q["protrusion"] <= 2e-3 * r  # no sphere sticks out
    assert q["gap_to_centre_line"] <= 0.05 * r  # outline within r_s of the centre line
    # scallops between spheres spaced s apart: sqrt(r^2 + s^2/4) - r
    assert q["gap_to_union"] <= (math.sqrt(1 + 0.25) - 1) * r + 2e-3 * r
    # finer spacing -> tighter envelope
    c2, _ = clumps.clump_spheres(s, dp, spacing=r / 4)
    q2 = clumps.clump_quality(s, c2, r)
    assert q2["gap_to_union"] <= 0.01 * r and q2["protrusion"] <= 2e-3 * r


def test_clump_polygon_corners():
    sq = Polygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    c, r = clumps.clump_spheres(sq, 0.1)
    q = clumps.clump_quality(sq, c, r)
    assert q["protrusion"] <= 1e-9 and q["max_spacing"] <= r * (1 + 1e-9)
    # a right-angle corner stays r (sqrt 2 - 1) outside the envelope, nothing worse
    assert q["gap_to_union"] == pytest.approx((math.sqrt(2) - 1) * r, rel=1e-3)
    Lp = Polygon([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]])  # one reflex corner
    c, r = clumps.clump_spheres(Lp, 0.1)
    q = clumps.clump_quality(Lp, c, r)
    assert q["protrusion"] <= 3e-3 * r
    assert q["gap_to_union"] <= (math.sqrt(2) - 1) * r * 1.001


def test_clump_bad_radius():
    with pytest.raises(ValueError, match="radius"):
        clumps.clump_spheres(Disk(1.0), 0.1, radius=1.5)
    with pytest.raises(ValueError, match="spacing"):
        clumps.clump_spheres(Disk(1.0), 0.1, spacing=0.2)


# ----------------------------------------------------------------------------- make_shape
def test_make_shape_valid_specs():
    d = make_shape({"type": "disk", "R": 0.01})
    assert isinstance(d, Disk) and d.R == 0.01
    e = make_shape({"type": "ellipse", "AR": 0.33, "R": 0.01})
    assert e.aspect_ratio() == pytest.approx(0.33) and e.equivalent_radius() == pytest.approx(0.01)
    s = make_shape({"type": "sunflower", "CV": 0.84, "petals": 13, "R": 0.01})
    assert abs(s.convexity() - 0.84) < 1e-4 and s.equivalent_radius() == pytest.approx(0.01)
    p = make_shape({"type": "polygon", "vertices": star().tolist(), "R": 0.01})
    assert p.equivalent_radius() == pytest.approx(0.01)
    assert make_shape({"type": "ELLIPSE", "a": 2, "b": 1}) == Ellipse(2, 1)
    assert make_shape(d) is d


@pytest.mark.parametrize("spec,key", [
    ({"type": "disk", "R": -1}, "R"),
    ({"type": "disk", "R": float("nan")}, "R"),
    ({"type": "disk"}, "R"),
    ({"type": "disk", "R": 1, "AR": 0.5}, "AR"),
    ({"type": "ellipse", "AR": 0.0, "R": 1}, "AR"),
    ({"type": "ellipse", "AR": 1.5, "R": 1}, "AR"),
    ({"type": "ellipse", "AR": "0.3", "R": 1}, "AR"),
    ({"type": "sunflower", "CV": 0.2, "R": 1}, "CV"),
    ({"type": "sunflower", "CV": 0.8, "R": 1, "petals": 2}, "petals"),
    ({"type": "sunflower", "CV": 0.8, "R": 1, "petals": 13.5}, "petals"),
    ({"type": "polygon", "vertices": [[0, 0], [1, 0]]}, "vertices"),
    ({"type": "polygon", "vertices": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "vertices"),  # bow tie
    ({"type": "polygon", "vertices": [[0, 0], [1, 0], [2, 0]]}, "vertices"),  # collinear
    ({"type": "polygon", "vertices": [[0, 0], [1, 0], [0, 1]], "R": 0}, "R"),
    ({"type": "hexagon"}, "type"),
    ("disk", "spec"),
])
def test_make_shape_bad_specs(spec, key):
    with pytest.raises(ValueError) as ei:
        make_shape(spec)
    msg = str(ei.value)
    assert "\n" not in msg and key in msg


_junk = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-5, max_value=20),
    st.just(True), st.none(), st.text(max_size=3), st.lists(st.integers(), max_size=2),
)
_pos = st.one_of(st.floats(1e-6, 1e3), st.floats(1e-6, 1e3), _junk)
_unit = st.one_of(st.floats(-0.2, 1.2), st.floats(0.3, 1.0), _junk)


@st.composite
def _star_vertices(draw):
    """Star-shaped (hence simple) polygons, sometimes with junk mixed in."""
    n = draw(st.integers(3, 9))
    ang = sorted(draw(st.lists(st.floats(0, 2 * PI - 1e-3), min_size=n, max_size=n, unique=True)))
    rad = draw(st.lists(st.floats(0.05, 5.0), min_size=n, max_size=n))
    v = [[r * math.cos(a), r * math.sin(a)] for a, r in zip(ang, rad)]
    if draw(st.booleans()) and draw(st.booleans()):
        v[draw(st.integers(0, n - 1))] = draw(st.lists(_junk, min_size=1, max_size=3))
    return v


_vertices = st.one_of(
    _star_vertices(),
    st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), max_size=8),
    st.lists(st.lists(_junk, max_size=3), max_size=5),
    _junk,
)


def _with(base, **optional):
    return st.fixed_dictionaries(base, optional=optional)


_spec = st.one_of(
    _with({"type": st.just("disk"), "R": _pos}),
    _with({"type": st.just("ellipse"), "AR": _unit, "R": _pos}),
    _with({"type": st.just("ellipse"), "a": _pos, "b": _pos}),
    _with({"type": st.just("sunflower"), "CV": _unit, "R": _pos},
          petals=st.one_of(st.integers(1, 70), st.integers(1, 70), _junk)),
    _with({"type": st.just("sunflower"), "amplitude": _unit},
          r0=_pos, R=_pos, petals=st.integers(1, 70)),
    _with({"type": st.just("polygon"), "vertices": _vertices}, R=_pos),
    st.fixed_dictionaries({"type": st.one_of(st.sampled_from(["Disk", "blob"]), _junk)},
                          optional={"R": _pos, "AR": _unit, "colour": st.just("red")}),
    _junk,
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_spec)
def test_make_shape_fuzz(spec):
    try:
        s = make_shape(spec)
    except ValueError as e:
        msg = str(e)
        assert msg and "\n" not in msg
        return
    assert isinstance(s, Shape)
    a = s.area()
    assert math.isfinite(a) and a > 0
    assert math.isfinite(s.bounding_radius()) and s.bounding_radius() > 0
    assert s.contains(np.zeros((1, 2))).shape == (1,)
    assert 0 < s.aspect_ratio() <= 1 + 1e-12


_R = st.floats(1e-4, 1e2)
_valid_spec = st.one_of(
    st.fixed_dictionaries({"type": st.just("disk"), "R": _R}),
    st.fixed_dictionaries({"type": st.just("ellipse"), "AR": st.floats(-0.1, 1.1), "R": _R}),
    st.fixed_dictionaries({"type": st.just("sunflower"), "CV": st.floats(0.35, 1.0), "R": _R,
                           "petals": st.integers(2, 30)}),
    st.fixed_dictionaries({"type": st.just("polygon"), "vertices": _star_vertices()},
                          optional={"R": _R}),
)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_valid_spec)
def test_make_shape_descriptors_fuzz(spec):
    """Near-valid specs: either ValueError, or a shape with the asked descriptors."""
    try:
        s = make_shape(spec)
    except ValueError as e:
        assert "\n" not in str(e)
        typ = spec["type"]
        if typ == "ellipse":
            assert not 0 < spec["AR"] <= 1 or "AR" in str(e)
        elif typ == "sunflower":
            k = spec["petals"]
            assert not (3 <= k <= 64 and spec["CV"] >= Sunflower.convexity_range(k)[0])
        elif typ == "disk":
            raise AssertionError(f"valid disk rejected: {e}")
        return
    if "R" in spec:
        assert s.equivalent_radius() == pytest.approx(spec["R"], rel=1e-9)
    if spec["type"] == "ellipse":
        assert s.aspect_ratio() == pytest.approx(spec["AR"], rel=1e-9)
    if spec["type"] == "sunflower":
        assert abs(s.convexity() - spec["CV"]) < 1e-4
    if spec["type"] == "polygon":
        assert polygon_centroid(s.vertices) == pytest.approx([0, 0], abs=1e-9 * s.bounding_radius())
        assert 0 < s.convexity() <= 1
