"""Random packings: no overlap (independent check on the true shapes), target
fraction, walls, periodicity, reproducibility and failure modes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hpc_sphdem.geometry.lattice import body_frame, fill_shape, world_frame
from hpc_sphdem.geometry.packing import (
    PackingError,
    find_overlaps,
    max_packable_fraction,
    pack,
)
from hpc_sphdem.geometry.shapes import Disk, Ellipse, Polygon, Sunflower, _dist_points_to_polyline

R = 1.0
BOX = (0.0, 100 * R, 0.0, 50 * R)  # L = 2H = 100 R, as in the paper


def true_shape_violations(shape, centres, angles, box, periodic=True, min_gap=0.0, wall_gap=0.0,
                          dp_fine=None):
    """Independent check on the *true* shapes (not the packer's polygons).

    For every pair closer than the bounding circles allow: a fine outline of
    grain i (and, for min_gap = 0, its interior lattice points) must lie
    outside grain j; with min_gap > 0 the outline of i must keep min_gap from
    the outline of j.  Walls: the fine outline keeps wall_gap from the walls.
    Returns a list of offending (i, j) / ("wall", i) entries.
    """
    x0, x1, y0, y1 = box
    Lx = x1 - x0
    req = shape.equivalent_radius()
    out_b = shape.outline(req / 150)
    rb = shape.bounding_radius()
    bad = []
    for i in range(len(centres)):
        wi = world_frame(out_b, centres[i], angles[i])
        tol = 1e-9 * req
        if wi[:, 1].min() < y0 + wall_gap - tol or wi[:, 1].max() > y1 - wall_gap + tol:
            bad.append(("wall", i))
        if not periodic and (wi[:, 0].min() < x0 + wall_gap - tol or wi[:, 0].max() > x1 - wall_gap + tol):
            bad.append(("wall", i))
        fill = None
        for img in ((-1, 0, 1) if periodic else (0,)):
            dx = centres[:, 0] + img * Lx - centres[i, 0]
            dy = centres[:, 1] - centres[i, 1]
            for j in np.nonzero(np.hypot(dx, dy) < 2 * rb + min_gap)[0]:
                if j == i and img == 0:
                    continue
                cj = (centres[j, 0] + img * Lx, centres[j, 1])
                if shape.contains(body_frame(wi, cj, angles[j])).any():
                    bad.append((i, j))
                    continue
                if min_gap > 0:
                    wj = world_frame(out_b, cj, angles[j])
                    near = np.hypot(*(wi - cj).T) < rb + min_gap
                    if near.any() and _dist_points_to_polyline(
                            wi[near], wj, cutoff=min_gap).min() < min_gap * (1 - 1e-6):
                        bad.append((i, j))
                elif dp_fine:
                    if fill is None:
                        fill = fill_shape(shape, dp_fine, centres[i], angles[i])
                    if shape.contains(body_frame(fill, cj, angles[j])).any():
                        bad.append((i, j))
    return bad


def min_pair_distance_disks(c, box, periodic=True):
    Lx = box[1] - box[0]
    d = c[:, None, :] - c[None, :, :]
    if periodic:
        d[..., 0] -= Lx * np.round(d[..., 0] / Lx)
    dist = np.hypot(d[..., 0], d[..., 1])
    np.fill_diagonal(dist, np.inf)
    return dist.min()


SHAPES = {
    "disk": Disk(R),
    "ellipse33": Ellipse.from_aspect_ratio(0.33, R),
    "sunflower74": Sunflower.from_convexity(0.74, R),
}


@pytest.fixture(scope="module")
def packs():
    """The three paper packings at phi = 0.47 (computed once)."""
    pack(Ellipse(R, 0.5 * R), n=2, box=BOX)  # numba compilation (or cache load) outside the timing
    out = {}
    for name, s in SHAPES.items():
        c, a, info = pack(s, phi=0.47, box=BOX, seed=1, return_info=True)
        out[name] = (s, c, a, info)
    return out


@pytest.mark.parametrize("name", list(SHAPES))
def test_paper_packing_phi047(packs, name):
    s, c, a, info = packs[name]
    n = len(c)
    assert n == round(0.47 * 5000 / math.pi) == 748
    phi = n * s.area() / (100 * 50)
    assert phi == pytest.approx(0.47, abs=1e-3)
    assert info.phi == pytest.approx(phi)
    assert c.shape == (n, 2) and a.shape == (n,)
    assert (c[:, 0] >= 0).all() and (c[:, 0] < 100).all()
    assert (a >= 0).all() and (a < 2 * math.pi).all()
    assert info.seconds < 10.0
    assert true_shape_violations(s, c, a, BOX, dp_fine=0.1 * R) == []
    assert find_overlaps(s, c, a, box=BOX, periodic_x=True) == []
    # some grains cross the periodic seam (images are really used)
    assert np.any((c[:, 0] < s.bounding_radius()) | (c[:, 0] > 100 - s.bounding_radius()))


def test_disk_packing_analytic_distances(packs):
    s, c, a, _ = packs["disk"]
    assert min_pair_distance_disks(c, BOX) >= 2 * R * (1 - 1e-12)
    assert c[:, 1].min() >= R and c[:, 1].max() <= 50 - R


def test_sunflowers_come_close(packs):
    """Relaxation really compresses: some petals interlock, closer than 2 r_max."""
    s, c, a, info = packs["sunflower74"]
    d = c[:, None, :] - c[None, :, :]
    d[..., 0] -= 100 * np.round(d[..., 0] / 100)
    dist = np.hypot(d[..., 0], d[..., 1])
    np.fill_diagonal(dist, np.inf)
    assert dist.min() < 2 * s.bounding_radius() * 0.97
    assert dist.min() >= 2 * s.inscribed_radius()


def test_reproducible_and_seed_dependent():
    s = SHAPES["ellipse33"]
    box = (0.0, 30.0, 0.0, 15.0)
    c1, a1 = pack(s, phi=0.5, box=box, seed=11)
    c2, a2 = pack(s, phi=0.5, box=box, seed=11)
    c3, a3 = pack(s, phi=0.5, box=box, seed=12)
    assert np.array_equal(c1, c2) and np.array_equal(a1, a2)
    assert not np.allclose(c1, c3)
    # relaxation stage (sunflowers beyond RSA) is reproducible too
    sf = SHAPES["sunflower74"]
    r1 = pack(sf, phi=0.5, box=box, seed=5, return_info=True)
    r2 = pack(sf, phi=0.5, box=box, seed=5, return_info=True)
    assert r1[2].mc_sweeps > 0
    assert np.array_equal(r1[0], r2[0]) and np.array_equal(r1[1], r2[1])
    assert true_shape_violations(sf, r1[0], r1[1], box) == []


def test_walls_gaps_and_nonperiodic():
    s = SHAPES["ellipse33"]
    box = (-5.0, 25.0, 2.0, 17.0)
    c, a = pack(s, n=60, box=box, periodic_x=False, wall_gap=0.3, min_gap=0.1, seed=2)
    assert len(c) == 60
    assert true_shape_violations(s, c, a, box, periodic=False, min_gap=0.1, wall_gap=0.3) == []
    sf = SHAPES["sunflower74"]  # gaps with concave valleys, after relaxation
    box = (0.0, 30.0, 0.0, 15.0)
    c, a, info = pack(sf, phi=0.4, box=box, wall_gap=0.2, min_gap=0.1, seed=1, return_info=True)
    assert info.mc_sweeps > 0
    assert true_shape_violations(sf, c, a, box, min_gap=0.1, wall_gap=0.2) == []
    d = Disk(0.5)
    c, a = pack(d, phi=0.4, box=(0, 20, 0, 10), wall_gap=0.25, min_gap=0.2, seed=3)
    assert min_pair_distance_disks(c, (0, 20, 0, 10)) >= 1.2 - 1e-12
    assert c[:, 1].min() >= 0.75 - 1e-12 and c[:, 1].max() <= 9.25 + 1e-12


def test_high_fraction_disks_relaxation():
    box = (0.0, 30.0, 0.0, 15.0)
    c, a, info = pack(Disk(R), phi=0.7, box=box, seed=0, return_info=True)
    assert info.mc_sweeps > 0  # beyond RSA jamming (0.547)
    assert len(c) * math.pi / (30 * 15) == pytest.approx(0.7, abs=3e-3)
    assert min_pair_distance_disks(c, box) >= 2 * R * (1 - 1e-12)
    assert c[:, 1].min() >= R - 1e-12 and c[:, 1].max() <= 15 - R + 1e-12


def test_mixture_and_polygon():
    shapes = [Disk(R), Polygon([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]).scaled_to_equivalent_radius(R)]
    box = (0.0, 20.0, 0.0, 10.0)
    c, a = pack(shapes, n=20, box=box, seed=4)
    assert len(c) == 20
    # grain i has shape i % 2; check every pair on the true shapes
    Lx = 20.0
    for i in range(20):
        si = shapes[i % 2]
        oi = world_frame(si.outline(0.01), c[i], a[i])
        for j in range(20):
            if i == j:
                continue
            sj = shapes[j % 2]
            for img in (-1, 0, 1):
                assert not sj.contains(body_frame(oi, (c[j, 0] + img * Lx, c[j, 1]), a[j])).any()


def test_packing_errors():
    with pytest.raises(PackingError, match=r"phi=0\.95.*0\.9069") as ei:
        pack(Disk(R), phi=0.95, box=BOX)
    assert "\n" not in str(ei.value)
    assert max_packable_fraction(Ellipse(2, 1)) == pytest.approx(math.pi / math.sqrt(12))
    # beyond what the relaxation can do within a small budget: clear one-line error
    with pytest.raises(PackingError, match=r"reached phi=0\.\d+ .*phi=0\.8800 was asked") as ei:
        pack(SHAPES["sunflower74"], phi=0.88, box=(0, 12, 0, 12), seed=0, max_sweeps=60)
    assert "\n" not in str(ei.value)
    assert isinstance(ei.value, ValueError)
    with pytest.raises(ValueError, match="exactly one"):
        pack(Disk(R), box=BOX)
    with pytest.raises(ValueError, match="exactly one"):
        pack(Disk(R), n=3, phi=0.1, box=BOX)
    with pytest.raises(ValueError, match="box"):
        pack(Disk(R), n=3, box=(0, -1, 0, 1))
    with pytest.raises(ValueError, match="phi"):
        pack(Disk(R), phi=1.2, box=BOX)


def test_small_cases():
    c, a = pack(Disk(R), n=0, box=BOX)
    assert c.shape == (0, 2) and a.shape == (0,)
    c, a = pack({"type": "sunflower", "CV": 0.84, "R": 0.01}, n=5, box=(0, 0.2, 0, 0.1), seed=9)
    assert len(c) == 5
    s = Sunflower.from_convexity(0.84, 0.01)
    assert true_shape_violations(s, c, a, (0, 0.2, 0, 0.1), dp_fine=5e-4) == []


def test_find_overlaps_detects():
    s = SHAPES["sunflower74"]
    c = np.array([[0.0, 0.0], [2.3, 0.0], [5.0, 0.0]])
    tip_to_tip = np.array([0.0, math.pi / 13, 0.0])  # 13 petals: θ = π is a valley
    tip_to_valley = np.zeros(3)
    for a, expected in ((tip_to_tip, [(0, 1)]), (tip_to_valley, [])):
        assert find_overlaps(s, c, a) == expected
        o = world_frame(s.outline(0.01), c[0], a[0])
        assert s.contains(body_frame(o, c[1], a[1])).any() == bool(expected)
    # and across the periodic seam
    c3 = np.array([[0.5, 5.0], [9.6, 5.0]])
    assert find_overlaps(s, c3, tip_to_tip[:2], box=(0, 10, 0, 10), periodic_x=True) == [(0, 1)]
    assert find_overlaps(s, c3, tip_to_tip[:2]) == []
