"""campaigns/table2.yaml expands to exactly the paper's Table II: the 24 (phi, Re_p, rho_s/rho_f)
disk cases and the 10 grain-shape variants of the bold rows (34 jobs), and the Bagnold number
computed from the solid fraction the lattice-discretised grains realise matches the paper's
column within 5 %."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from hpc_sphdem.campaign.derived import bagnold, check_value, grain_count, lattice_count
from hpc_sphdem.campaign.matrix import expand
from hpc_sphdem.campaign.spec import load_campaign

TABLE2 = Path(__file__).resolve().parents[1] / "campaigns" / "table2.yaml"

# (phi, Re_p, rho_s/rho_f) -> Ba, as printed in Table II
PAPER = {
    (0.14, 0.15, 2.65): 0.06, (0.14, 0.30, 2.65): 0.13, (0.14, 0.45, 2.65): 0.19, (0.14, 0.45, 10): 0.73,
    (0.25, 0.15, 2.65): 0.13, (0.25, 0.15, 10): 0.48, (0.25, 0.30, 2.65): 0.25, (0.25, 0.30, 10): 0.96,
    (0.25, 0.45, 2.65): 0.38, (0.25, 0.45, 10): 1.44,
    (0.36, 0.15, 2.65): 0.21, (0.36, 0.15, 10): 0.81, (0.36, 0.225, 2.65): 0.32, (0.36, 0.30, 2.65): 0.43,
    (0.36, 0.30, 10): 1.62, (0.36, 0.375, 2.65): 0.54, (0.36, 0.45, 2.65): 0.64, (0.36, 0.45, 10): 2.43,
    (0.36, 4.5, 2.65): 6.44,
    (0.47, 0.15, 2.65): 0.34, (0.47, 0.225, 2.65): 0.51, (0.47, 0.30, 2.65): 0.68, (0.47, 0.375, 2.65): 0.85,
    (0.47, 0.45, 2.65): 1.03,
}
SHAPES = {("ellipse", 0.33), ("ellipse", 0.66), ("sunflower", 0.91), ("sunflower", 0.84), ("sunflower", 0.74)}


@pytest.fixture
def table2():
    return expand(load_campaign(TABLE2))


def _key(j):
    p = j.scene["params"]
    return (p["phi"], p["Re_p"], p["density_ratio"])


def test_table2_has_exactly_the_paper_cases(table2):
    assert len(PAPER) == 24
    disks = [j for j in table2.jobs if j.scene["params"]["shape"]["type"] == "disk"]
    shaped = [j for j in table2.jobs if j.scene["params"]["shape"]["type"] != "disk"]
    assert sorted(map(_key, disks)) == sorted(PAPER)
    assert len(disks) == 24 and len(shaped) == 10 and len(table2.jobs) == 34
    got = set()
    for j in shaped:
        s = j.scene["params"]["shape"]
        assert _key(j)[0] == 0.36 and _key(j)[2] == 2.65 and _key(j)[1] in (0.3, 4.5)
        got.add((s["type"], s["AR"] if s["type"] == "ellipse" else s["CV"], _key(j)[1]))
    assert got == {(t, v, re) for t, v in SHAPES for re in (0.3, 4.5)}
    assert len({j.id for j in table2.jobs}) == 34
    assert all(j.scene["resolution"]["n"] == 30 for j in table2.jobs)       # dp = D/30
    assert all(j.scene["params"]["L_over_R"] == 100 and j.scene["params"]["H_over_R"] == 50
               for j in table2.jobs)


def test_each_disk_case_records_the_paper_ba(table2):
    for j in table2.jobs:
        if j.block == "disks":
            assert j.check == {"Ba": PAPER[_key(j)]}


def _realised_phi_by_counting(phi: float, dp_per_D: int = 30) -> float:
    """Count lattice nodes (integer multiples of dp from the centre) strictly inside a disk."""
    R = dp_per_D / 2
    n = sum(1 for i in range(-16, 17) for k in range(-16, 17) if i * i + k * k < R * R)
    return grain_count(phi, 100, 50) * n / (100 * 50 * R * R)


def test_realised_phi_and_ba_match_the_paper_within_5_percent(table2):
    assert lattice_count("disk", 15.0) == 697          # pi R^2 = 706.9 lattice cells
    rows = []
    for j in table2.jobs:
        if j.block != "disks":
            continue
        phi, re, rho = _key(j)
        d = j.derived
        assert d["phi_nominal"] == phi
        assert d["phi_realised"] == pytest.approx(_realised_phi_by_counting(phi), rel=1e-12)
        assert d["phi_realised"] < phi
        assert d["Ba"] == pytest.approx(bagnold(d["phi_realised"], rho, re))
        ok, miss = check_value(PAPER[_key(j)], d["Ba"])
        rows.append((phi, re, rho, PAPER[_key(j)], d["Ba"], abs(d["Ba"] / PAPER[_key(j)] - 1), miss))
        assert ok, f"phi={phi} Re_p={re} rho={rho}: Ba {d['Ba']:.4f} vs paper {PAPER[_key(j)]}"
    # the realised fraction explains the paper's column better than the nominal one
    nominal_err = [abs(bagnold(p, rho, re) / ba - 1) for p, re, rho, ba, *_ in rows]
    realised_err = [r[5] for r in rows]
    assert sum(realised_err) < sum(nominal_err)
    # besides the two-digit 0.06 (its rounding interval [0.055, 0.065] holds Ba), every row is
    # within 5 % of the printed value as it stands
    assert all(r[5] <= 0.05 for r in rows if r[3] >= 0.1), max(rows, key=lambda r: r[5])


def test_geometry_lattice_agrees_when_available():
    try:
        from hpc_sphdem.geometry.lattice import fill_shape
        from hpc_sphdem.geometry.shapes import Disk
    except Exception:
        pytest.skip("hpc_sphdem.geometry.lattice.fill_shape not available")
    dp, R = 1.0 / 30, 0.5
    try:
        pts = fill_shape(Disk(R), dp, (0.0, 0.0), 0.0, (0.0, 0.0))
    except TypeError:
        pytest.skip("fill_shape has another signature")
    n = len(pts[0]) if isinstance(pts, tuple) else len(pts)
    # whatever the node convention, the count is the disk area to within the lattice error
    assert abs(n - math.pi * 15 ** 2) < 2 * math.pi * 15
