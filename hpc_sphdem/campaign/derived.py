"""Dimensionless numbers a campaign records next to each case, before anything runs.

For the paper's suspensions (scene ``couette_suspension``) the grains are discretised on the SPH
lattice, so the solid fraction the particles realise is the lattice count of a grain times the
grain number, not the nominal one; the paper's Bagnold numbers (Table II, Eq. 18) are consistent
with such realised fractions. Here the count is made with lattice nodes at integer multiples of dp
from the grain centre, strictly inside the shape (disk: 697 nodes for R = 15 dp against
pi R^2 = 706.9). The solver records the fraction it actually realised in ``run.h5``
(``/diagnostics/summary`` attr ``phi_realised``); aggregation uses that one.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

from hpc_sphdem.diagnostics.dimensionless import bagnold  # noqa: F401  (the campaign's tables use it)


def grain_count(phi: float, L_over_R: float, H_over_R: float) -> int:
    """Number of equal-area grains of radius R giving solid fraction phi in an L x H domain."""
    return int(round(phi * L_over_R * H_over_R / math.pi))


@lru_cache(maxsize=256)
def lattice_count(shape: str, R_over_dp: float, AR: float = 1.0, CV: float = 1.0,
                  petals: int = 13) -> int | None:
    """Lattice nodes (integer multiples of dp from the centre) strictly inside a grain of
    equivalent radius R; ellipses keep the disk's area (a = R/sqrt(AR), b = R sqrt(AR));
    sunflowers are counted with hpc_sphdem.geometry (grain centre on a node). None for shapes
    this estimate cannot count (the solver's own count is authoritative)."""
    if shape == "sunflower":
        return _geometry_count(R_over_dp, CV, petals)
    if shape == "disk":
        a = b = R_over_dp
    elif shape == "ellipse":
        if not AR or AR <= 0:
            return None
        a, b = R_over_dp / math.sqrt(AR), R_over_dp * math.sqrt(AR)
    else:
        return None
    n = 0
    ia = int(math.ceil(a)) + 1
    for i in range(-ia, ia + 1):
        # nodes j with (i/a)^2 + (j/b)^2 < 1
        rem = 1.0 - (i / a) ** 2
        if rem <= 0:
            continue
        jmax = b * math.sqrt(rem)
        j = int(math.floor(jmax))
        if j == jmax:  # strictly inside
            j -= 1
        n += 2 * j + 1
    return n


def _geometry_count(R_over_dp: float, CV: float, petals: int) -> int | None:
    try:
        from hpc_sphdem.geometry.lattice import fill_shape
        from hpc_sphdem.geometry.shapes import Sunflower
        grain = Sunflower.from_convexity(CV, R_over_dp, petals)
        return int(len(fill_shape(grain, 1.0, (0.5, 0.5), 0.0, (0.0, 0.0))))
    except Exception:
        return None


def derived_numbers(scene: dict) -> dict[str, Any]:
    """phi_nominal, phi_realised (lattice estimate), grain count, Ba_nominal and Ba (from the
    realised fraction) for couette_suspension scenes; {} for scenes without these parameters."""
    if not isinstance(scene, dict) or scene.get("scene") != "couette_suspension":
        return {}
    p = scene.get("params") or {}
    try:
        phi = float(p["phi"])
        Re_p = float(p["Re_p"])
        rho = float(p["density_ratio"])
    except (KeyError, TypeError, ValueError):
        return {}
    out: dict[str, Any] = {"phi_nominal": phi, "Re_p": Re_p, "density_ratio": rho}
    if phi < 1:
        out["Ba_nominal"] = bagnold(phi, rho, Re_p)
    res = scene.get("resolution") or {}
    shape = p.get("shape") or {}
    stype = shape.get("type", "disk") if isinstance(shape, dict) else "disk"
    try:
        dp_per_D = float(res.get("dp_per_D") or res.get("n") or 30)
        L = float(p.get("L_over_R", 100))
        H = float(p.get("H_over_R", 50))
        AR = float(shape.get("AR") or 1.0) if isinstance(shape, dict) else 1.0
        CV = float(shape.get("CV") or 1.0) if isinstance(shape, dict) else 1.0
        petals = int(shape.get("petals") or 13) if isinstance(shape, dict) else 13
    except (TypeError, ValueError):
        return out
    R_over_dp = dp_per_D / 2.0
    n_grains = grain_count(phi, L, H)
    n_nodes = lattice_count(stype, R_over_dp, AR, CV, petals) if R_over_dp <= 500 else None
    out["n_grains"] = n_grains
    if n_nodes is not None:
        realised = n_grains * n_nodes / (L * H * R_over_dp ** 2)
        out["grain_nodes"] = n_nodes
        out["phi_realised"] = realised
        if realised < 1:
            out["Ba"] = bagnold(realised, rho, Re_p)
    elif "Ba_nominal" in out:
        out["Ba"] = out["Ba_nominal"]
    return out


def check_value(expected: float, actual: float, rel: float = 0.05) -> tuple[bool, float]:
    """Is ``actual`` within ``rel`` of a value printed as ``expected``? The printed value stands
    for the interval its last digit rounds (0.06 -> [0.055, 0.065]); returns (ok, relative miss
    from that interval, 0 inside it)."""
    half = 0.5 * 10.0 ** (-_decimals(expected))
    lo, hi = expected - half, expected + half
    if lo <= actual <= hi:
        return True, 0.0
    edge = lo if actual < lo else hi
    miss = abs(actual - edge) / abs(expected) if expected else math.inf
    return miss <= rel, miss


def _decimals(x: float) -> int:
    s = repr(float(x))
    if "e" in s or "E" in s:
        return 6
    frac = s.split(".")[1].rstrip("0") if "." in s else ""
    return len(frac)
