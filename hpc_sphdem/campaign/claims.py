"""The seed paper's qualitative claims (Sec. IV, Figs. 15-28), each checked against a campaign.

Every claim is one function below. It picks the cases it needs from the aggregated records and
returns the comparisons the claim makes: a step of a sweep (neighbouring cases, the other
parameters held), one stress part against another, the compression quadrant of g(r, theta)
against the extension quadrant, the near-wall concentration against the bulk. A comparison goes
*as claimed* or *against* only where the difference clears the combined 95 % intervals (the
two half-widths in quadrature: independent runs); it is *within errors* where it does not, and
undecided where a series is too short for its correlation time or has no error bar. A claim

    holds         where every comparison goes as claimed,
    fails         where at least one goes against it,
    not resolved  where neither (some within errors or undecided),
    no data       where the campaign lacks the cases it needs.

Repeats of a case (other seeds) are averaged before comparing. Nothing here knows the paper's
numbers, only the directions it reports; the only numbers taken from it are the ranges of phi a
statement is made for (Sec. IV B) and its bound on the Reynolds stress (15 %).
"""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Optional

import numpy as np

from hpc_sphdem.diagnostics.stats import t_quantile

HOLDS, FAILS, UNRESOLVED, NO_DATA = "holds", "fails", "not resolved", "no data"
AS_CLAIMED, AGAINST, WITHIN = "as claimed", "against", "within errors"
SHORT, NO_BAR = "series short", "no error bar"
Z95 = t_quantile(0.975, math.inf)   # a mean with a standard error but no interval: normal quantile

SWEPT = ("phi_nominal", "Re_p", "density_ratio")     # the disk parameters of Table II
NAMES = {"phi_nominal": "φ", "Re_p": "Re_p", "density_ratio": "ρs/ρf", "AR": "AR", "CV": "CV",
         "shape": "shape"}
DILUTE_PHI, DENSE_PHI = 0.14, 0.36   # Sec. IV B: "dominant ... when φ ≥ 36 %", "for 14 % ≤ φ ≤ 36 %"
REYNOLDS_BOUND = 0.15   # Sec. IV B (Fig. 19): the Reynolds stress "generally below 15 %"
REDUCED_STUDY = Path("docs") / "table2_reduced" / "README.md"
COLUMNS = ("name", "section", "statement", "verdict", "evidence")


# ------------------------------------------------------------------------ estimates and verdicts
@dataclass(frozen=True)
class Estimate:
    """A measured value, its 95 % half-width (NaN: none) and whether its series is too short."""
    value: float
    err: float = math.nan
    short: bool = False

    def __add__(self, other: "Estimate") -> "Estimate":
        return Estimate(self.value + other.value, math.hypot(self.err, other.err),
                        self.short or other.short)

    def __sub__(self, other: "Estimate") -> "Estimate":
        return self + other.scaled(-1.0)

    def scaled(self, k: float) -> "Estimate":
        return Estimate(k * self.value, abs(k) * self.err, self.short)

    def __str__(self) -> str:
        bar = f"±{self.err:.2g}" if math.isfinite(self.err) else "±?"
        return f"{self.value:.4g}{bar}" + (" (short)" if self.short else "")


@dataclass(frozen=True)
class Comparison:
    """What a claim says of two estimates: ``left relation right``, relation '<', '>' or '≈'."""
    what: str
    left: Estimate
    relation: str
    right: Estimate

    def outcome(self) -> str:
        d = self.right - self.left
        if d.short:             # no interval exists for a series shorter than its correlation time
            return SHORT
        if not math.isfinite(d.err):
            return NO_BAR
        if self.relation == "≈":
            return AS_CLAIMED if abs(d.value) <= d.err else AGAINST
        gap = d.value if self.relation == "<" else -d.value
        return AS_CLAIMED if gap > d.err else AGAINST if gap < -d.err else WITHIN

    def leans_against(self) -> bool:
        """Whether the means alone, error bars aside, go the other way."""
        d = (self.right - self.left).value
        return d < 0 if self.relation == "<" else d > 0 if self.relation == ">" else False

    def __str__(self) -> str:
        return f"{self.what}: {self.left} {self.relation} {self.right}: {self.outcome()}"


def verdict(comparisons: list) -> str:
    outcomes = [c.outcome() for c in comparisons]
    if not outcomes:
        return NO_DATA
    if AGAINST in outcomes:
        return FAILS
    return HOLDS if all(o == AS_CLAIMED for o in outcomes) else UNRESOLVED


@dataclass(frozen=True)
class ClaimResult:
    name: str
    section: str
    statement: str
    verdict: str
    evidence: str
    comparisons: tuple = ()


CLAIMS: list = []


def claim(section: str, statement: str, needs: str):
    """Register a claim: the decorated function maps records to its comparisons; the registered
    one returns the ClaimResult (``needs``: the cases it takes, the evidence when none exist)."""
    def register(fn: Callable[[list], list]) -> Callable[[list], ClaimResult]:
        @functools.wraps(fn)
        def evaluated(records: list) -> ClaimResult:
            comps = fn(records)
            evidence = "; ".join(str(c) for c in comps) if comps else f"needs {needs}"
            return ClaimResult(fn.__name__, section, statement, verdict(comps), evidence, tuple(comps))
        CLAIMS.append(evaluated)
        return evaluated
    return register


def evaluate(records: list) -> list[ClaimResult]:
    """Every claim below, in the paper's order."""
    return [c(records) for c in CLAIMS]


# ------------------------------------------------------------------------------ records and cases
def _number(x) -> Optional[float]:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def kind(rec) -> str:
    return str(rec.row.get("shape") or "disk")


def coordinate(rec, name: str):
    """The value of a case parameter (rounded: equal cases compare equal); AR and CV of a disk
    are 1, which puts the disk at the end of both shape sweeps; 'shape' is a label."""
    if name == "shape":
        return kind(rec) if kind(rec) == "disk" else f"{kind(rec)} {_shape_parameters(rec)}"
    if name in ("AR", "CV") and kind(rec) == "disk":
        return 1.0
    v = _number(rec.row.get(name))
    return None if v is None else round(v, 9)


def _shape_parameters(rec) -> str:
    return " ".join(f"{k}={rec.row.get(k):g}" for k in ("AR", "CV")
                    if _number(rec.row.get(k)) is not None and _number(rec.row.get(k)) != 1.0)


def disks(records: list) -> list:
    return [r for r in records if kind(r) == "disk"]


def shape_sweep(records: list, variant: str) -> list:
    """The disks and the ``variant`` grains ('ellipse' or 'sunflower'): one sweep of AR or CV."""
    return [r for r in records if kind(r) in ("disk", variant)]


def _mean(estimates: list) -> Estimate:
    """Repeats of one case: the mean of their means, its half-width from theirs (independent)."""
    n = len(estimates)
    return Estimate(sum(e.value for e in estimates) / n,
                    math.sqrt(sum(e.err ** 2 for e in estimates)) / n,
                    any(e.short for e in estimates))


def cases(records: list, fields: tuple, measure: Callable) -> dict:
    """{(values of fields): Estimate} of ``measure`` over the records that have it."""
    found: dict = {}
    for r in records:
        key = tuple(coordinate(r, f) for f in fields)
        est = measure(r)
        if None not in key and est is not None:
            found.setdefault(key, []).append(est)
    return {k: _mean(v) for k, v in found.items()}


def _split(table: dict, n: int) -> dict:
    """{first n key values: {the rest of the key (one value: bare): Estimate}}."""
    out: dict = {}
    for key, est in table.items():
        rest = key[n:]
        out.setdefault(key[:n], {})[rest[0] if len(rest) == 1 else rest] = est
    return out


def _at(fields: tuple, values: tuple) -> str:
    return ", ".join(f"{NAMES[f]}={v:g}" if isinstance(v, float) else str(v)
                     for f, v in zip(fields, values))


def steps(records: list, along: str, measure: Callable, rising: bool, held=SWEPT) -> list:
    """Neighbouring cases along ``along``, the parameters ``held`` fixed: ``measure`` rises (or
    falls) at every step."""
    held = tuple(f for f in held if f != along)
    out = []
    for key, series in sorted(_split(cases(records, (*held, along), measure), len(held)).items()):
        xs = sorted(series)
        for a, b in zip(xs, xs[1:]):
            out.append(Comparison(f"{NAMES[along]} {a:g}→{b:g} at {_at(held, key)}",
                                  series[a], "<" if rising else ">", series[b]))
    return out


def increases(records: list, along: str, across: str, measure: Callable, held=SWEPT) -> list:
    """(label, increase at y1, increase at y2): for neighbouring values y1 < y2 of ``across``,
    the increase of ``measure`` between neighbouring values of ``along`` that both have."""
    held = tuple(f for f in held if f not in (along, across))
    out = []
    for key, grid in sorted(_split(cases(records, (*held, across, along), measure),
                                   len(held)).items()):
        ys = sorted({y for y, _ in grid})
        for y1, y2 in zip(ys, ys[1:]):
            xs = sorted({x for y, x in grid if y == y1} & {x for y, x in grid if y == y2})
            for x1, x2 in zip(xs, xs[1:]):
                label = (f"rise over {NAMES[along]} {x1:g}→{x2:g} at {NAMES[across]} {y1:g} and "
                         f"{y2:g}" + (f", {_at(held, key)}" if held else ""))
                out.append((label, grid[y1, x2] - grid[y1, x1], grid[y2, x2] - grid[y2, x1]))
    return out


def each_case(records: list, left: Callable, relation: str, right: Callable) -> list:
    """One comparison per case (repeats averaged) of two measures of the same runs."""
    fields = (*SWEPT, "shape")
    lefts, rights = cases(records, fields, left), cases(records, fields, right)
    return [Comparison(_at(fields, k), lefts[k], relation, rights[k])
            for k in sorted(lefts) if k in rights]


def against_disk(records: list, variant: str, measure: Callable, relation: str) -> list:
    """Each ``variant`` grain's case against the disks' at the same (phi, Re_p, rho_s/rho_f)."""
    table = _split(cases(shape_sweep(records, variant), (*SWEPT, "shape"), measure), len(SWEPT))
    out = []
    for key, by_shape in sorted(table.items()):
        if "disk" not in by_shape:
            continue
        out += [Comparison(f"{shape} against disk at {_at(SWEPT, key)}", by_shape["disk"], relation,
                           est) for shape, est in sorted(by_shape.items()) if shape != "disk"]
    return out


# ------------------------------------------------------------------------------------- measures
def quantity(*names: str) -> Callable:
    """The sum of summary quantities of a record: its steady mean with the 95 % interval (a
    standard error without an interval: the normal quantile times it)."""
    def measure(rec) -> Optional[Estimate]:
        parts = [_summary(rec, q) for q in names]
        return None if None in parts else functools.reduce(lambda a, b: a + b, parts)
    return measure


def _summary(rec, q: str) -> Optional[Estimate]:
    mean = _number(rec.row.get(f"{q}_mean"))
    if mean is None:
        return None
    ci, sem = _number(rec.row.get(f"{q}_ci95")), _number(rec.row.get(f"{q}_sem"))
    err = ci if ci is not None else (Z95 * sem if sem is not None else math.nan)
    return Estimate(mean, err, bool(_number(rec.row.get(f"{q}_short"))))


def mapped(measure: Callable, fn: Callable[[Estimate], Estimate]) -> Callable:
    """The measure with ``fn`` applied to its estimate (where a record has one)."""
    def of(rec) -> Optional[Estimate]:
        e = measure(rec)
        return None if e is None else fn(e)
    return of


def magnitude(measure: Callable) -> Callable:
    """|measure|: Omega*'s sign is a convention (grains turn with the vorticity), its size is not."""
    return mapped(measure, lambda e: Estimate(abs(e.value), e.err, e.short))


def fraction(measure: Callable, k: float) -> Callable:
    """k times a measure (a bound stated as a share of it)."""
    return mapped(measure, lambda e: e.scaled(k))


MU_R = quantity("mu_r_wall")          # Eq. 19, the figures' mu_r
OMEGA = magnitude(quantity("omega_star"))
GRAIN_STRESSLET = quantity("stress_hydro", "stress_contact")                      # s_xz + sigma^c
REYNOLDS = quantity("stress_reynolds_grain", "stress_reynolds_fluid")
GRAIN_INDUCED = quantity("stress_hydro", "stress_contact", "stress_reynolds_grain",
                         "stress_reynolds_fluid")                                   # Eq. 21
NOT_GRAIN_STRESSLET = quantity("stress_fluid", "stress_reynolds_grain", "stress_reynolds_fluid")

PAIR_SHELL = 1   # rows of g_r_theta: 0 the contact shell, 1 the paper's 2R < r < 2.1R


def quadrant_g(lo: float, hi: float) -> Callable:
    """g(r, theta) of the 2R-2.1R shell over lo < theta < hi (degrees): pairs counted over
    pairs expected. Its interval is Poisson's on the pairs (ordered pairs count each pair
    twice) with the samples taken as correlated over as many independent configurations as
    the contact stress has effective samples (the contact stress is a function of the same
    near-contact pairs); without the counts (older files) it has no interval."""
    def measure(rec) -> Optional[Estimate]:
        th, g = rec.pair.get("theta_deg"), rec.pair.get("g")
        if th is None or g is None or len(th) != len(g):
            return None
        sel = (th > lo) & (th < hi)
        counted = _counted(rec, sel)
        if counted is None:
            return Estimate(float(np.nanmean(g[sel])), math.nan)
        pairs, expected = counted
        # no pair seen: the error of one, not of none
        spread = math.sqrt(_samples_per_configuration(rec) * max(pairs, 1.0))
        return Estimate(2.0 * pairs / expected, Z95 * 2.0 * spread / expected,
                        bool(_number(rec.row.get("stress_contact_short"))))
    return measure


def _counted(rec, sel) -> Optional[tuple]:
    counts, expected = rec.pair.get("counts"), rec.pair.get("expected")
    if counts is None or expected is None or np.ndim(counts) != 2 or len(counts) <= PAIR_SHELL:
        return None
    pairs, exp = 0.5 * float(np.sum(counts[PAIR_SHELL][sel])), float(np.sum(expected[PAIR_SHELL][sel]))
    return (pairs, exp) if exp > 0 else None


def _samples_per_configuration(rec) -> float:
    ns, neff = _number(rec.row.get("profile_samples")), _number(rec.row.get("stress_contact_neff"))
    if ns is None or neff is None or neff <= 0:
        return math.nan
    return max(1.0, ns / neff)


EXTENSION_G, COMPRESSION_G = quadrant_g(0.0, 90.0), quadrant_g(90.0, 180.0)


def fore_aft(rec) -> Optional[Estimate]:
    """Compression minus extension quadrant: the fore-aft asymmetry of g(r, theta)."""
    c, e = COMPRESSION_G(rec), EXTENSION_G(rec)
    return None if c is None or e is None else c - e


def layering(rec) -> Optional[tuple]:
    """(near-wall peak, bulk level, bulk spread) of the solid-fraction profile at the stationary
    wall (z = 0, Fig. 21), the profile smoothed over one grain radius. The peak is the highest
    smoothed value within 3R of the wall; the bulk is the middle half of the gap; its spread,
    the largest excursion of the smoothed profile there, is the noise scale a peak must clear
    (the profiles carry no error bars). None where the bulk is narrower than two diameters."""
    z, phi = rec.profiles.get("z"), rec.profiles.get("phi")
    h_over_r = _number(rec.row.get("H_over_R"))
    if (z is None or phi is None or len(z) != len(phi) or not np.all(np.isfinite(phi))
            or h_over_r is None or 0.5 * h_over_r < 4):
        return None                  # nothing sampled (NaN layers), or no bulk to set a peak against
    width = max(1, int(round(len(z) / h_over_r)))          # layers per grain radius
    smooth = np.convolve(phi, np.ones(width) / width, mode="same")
    near, bulk = z < min(3.0 / h_over_r, 0.25), (z >= 0.25) & (z <= 0.75)
    level = float(np.mean(phi[bulk]))
    return float(np.max(smooth[near])), level, float(np.max(np.abs(smooth[bulk] - level)))


def near_wall_peak(rec) -> Optional[Estimate]:
    lay = layering(rec)
    return None if lay is None else Estimate(lay[0], lay[2])


def bulk_level(rec) -> Optional[Estimate]:
    lay = layering(rec)
    return None if lay is None else Estimate(lay[1], 0.0)


def phi_between(records: list, lo: float, hi: float) -> list:
    """The records whose nominal phi lies in [lo, hi]: the range a statement is made for."""
    return [r for r in records
            if coordinate(r, "phi_nominal") is not None and lo <= coordinate(r, "phi_nominal") <= hi]


def _densest(records: list) -> list:
    phis = [coordinate(r, "phi_nominal") for r in records if coordinate(r, "phi_nominal") is not None]
    return [r for r in records if phis and coordinate(r, "phi_nominal") == max(phis)]


def _stronger_at_larger(pairs: list) -> list:
    return [Comparison(label, low, "<", high) for label, low, high in pairs]


def _weaker_at_larger(pairs: list) -> list:
    return [Comparison(label, low, ">", high) for label, low, high in pairs]


# ----------------------------------------------------------------- Sec. IV A: relative viscosity
@claim("IV A, Fig. 15", "shear thickening: μr rises with γ̇ (Re_p), disks",
       "disks at two Re_p or more with the same φ and ρs/ρf")
def shear_thickening(records):
    return steps(disks(records), "Re_p", MU_R, rising=True)


@claim("IV A, Figs. 15-16", "shear thickening is stronger at larger φ (μr rises faster with φ at "
       "larger Re_p)", "disks at two φ and two Re_p each, same ρs/ρf")
def shear_thickening_stronger_at_larger_phi(records):
    return _stronger_at_larger(increases(disks(records), "Re_p", "phi_nominal", MU_R))


@claim("IV A, Fig. 15; V (1)", "ρs/ρf = 10 shifts the flow curves up (μr higher than at 2.65)",
       "disks at two density ratios with the same φ and Re_p")
def heavier_grains_raise_mu_r(records):
    return steps(disks(records), "density_ratio", MU_R, rising=True)


@claim("IV A, Fig. 16", "μr rises with φ at every Re_p", "disks at two φ or more, same Re_p and ρs/ρf")
def mu_r_rises_with_phi(records):
    return steps(disks(records), "phi_nominal", MU_R, rising=True)


@claim("IV A, Fig. 16; IV B, Fig. 20a", "μr rises as AR decreases",
       "disks and ellipses at the same φ, Re_p and ρs/ρf")
def mu_r_rises_as_aspect_ratio_falls(records):
    return steps(shape_sweep(records, "ellipse"), "AR", MU_R, rising=False)


@claim("IV A, Fig. 16; IV B, Fig. 20b", "μr rises as CV decreases",
       "disks and sunflowers at the same φ, Re_p and ρs/ρf")
def mu_r_rises_as_convexity_falls(records):
    return steps(shape_sweep(records, "sunflower"), "CV", MU_R, rising=False)


# ------------------------------------------------------------------ Sec. IV B: stress contributions
@claim("IV B, Fig. 17", "μr from the wall stress (Eq. 19) and from the bulk stress (Eq. 20) agree",
       "jobs with both μr")
def wall_and_bulk_mu_r_agree(records):
    return each_case(records, MU_R, "≈", quantity("mu_r_bulk"))


@claim("IV B, Fig. 18", "the hydrodynamic and the contact contributions both rise with φ, at every Re_p",
       "disks at two φ or more with stress parts, same Re_p and ρs/ρf")
def grain_stresses_rise_with_phi(records):
    return [c for q in ("stress_hydro", "stress_contact")
            for c in _named(q, steps(disks(records), "phi_nominal", quantity(q), rising=True))]


def _named(q: str, comps: list) -> list:
    return [Comparison(f"{q}, {c.what}", c.left, c.relation, c.right) for c in comps]


@claim("IV B, Fig. 18", f"the grain stresslet (hydrodynamic + contact) dominates for φ ≥ {DENSE_PHI:.0%}",
       f"disks at φ ≥ {DENSE_PHI:.0%} with stress parts")
def grain_stresslet_dominates_when_dense(records):
    dense = phi_between(disks(records), DENSE_PHI, 1.0)
    return each_case(dense, NOT_GRAIN_STRESSLET, "<", GRAIN_STRESSLET)


@claim("IV B, Fig. 18", f"for {DILUTE_PHI:.0%} ≤ φ ≤ {DENSE_PHI:.0%} the hydrodynamic part leads the "
       "contact part", f"disks at {DILUTE_PHI:.0%} ≤ φ ≤ {DENSE_PHI:.0%} with stress parts")
def hydrodynamic_leads_contact_below_dense(records):
    dilute = phi_between(disks(records), DILUTE_PHI, DENSE_PHI)
    return each_case(dilute, quantity("stress_contact"), "<", quantity("stress_hydro"))


@claim("IV B, Fig. 18", "the hydrodynamic and the contact contributions both rise with Re_p",
       "disks at two Re_p or more with stress parts, same φ and ρs/ρf")
def grain_stresses_rise_with_re_p(records):
    return [c for q in ("stress_hydro", "stress_contact")
            for c in _named(q, steps(disks(records), "Re_p", quantity(q), rising=True))]


@claim("IV B, Fig. 18", "the contact part's rise with Re_p is stronger at larger φ",
       "disks at two φ and two Re_p each with stress parts")
def contact_rise_with_re_p_stronger_at_larger_phi(records):
    return _stronger_at_larger(increases(disks(records), "Re_p", "phi_nominal",
                                         quantity("stress_contact")))


@claim("IV B, Fig. 19", "heavier grains raise the contact, hydrodynamic and grain Reynolds parts",
       "disks at two density ratios with stress parts, same φ and Re_p")
def heavier_grains_raise_grain_stresses(records):
    return [c for q in ("stress_contact", "stress_hydro", "stress_reynolds_grain")
            for c in _named(q, steps(disks(records), "density_ratio", quantity(q), rising=True))]


@claim("IV B, Fig. 19", f"the Reynolds stress stays below {REYNOLDS_BOUND:.0%} of the total",
       "jobs with the Reynolds parts and the bulk μr")
def reynolds_stress_is_small(records):
    return each_case(records, REYNOLDS, "<", fraction(quantity("mu_r_bulk"), REYNOLDS_BOUND))


@claim("IV B, Fig. 20a", "the grain stresslet (hydrodynamic + contact) grows as AR decreases",
       "disks and ellipses with stress parts at the same φ, Re_p and ρs/ρf")
def grain_stresslet_rises_as_aspect_ratio_falls(records):
    return steps(shape_sweep(records, "ellipse"), "AR", GRAIN_STRESSLET, rising=False)


@claim("IV B, Fig. 20b", "the grain-induced stress (Eq. 21) grows as CV decreases",
       "disks and sunflowers with stress parts at the same φ, Re_p and ρs/ρf")
def grain_stress_rises_as_convexity_falls(records):
    return steps(shape_sweep(records, "sunflower"), "CV", GRAIN_INDUCED, rising=False)


# -------------------------------------------------------------------------- Sec. IV C: profiles
@claim("IV C, Fig. 21", "a near-wall concentration peak (grain layering) at the densest φ",
       "profiles of disks with the walls 8R apart or more")
def grains_layer_at_the_wall(records):
    return each_case(_densest(disks(records)), bulk_level, "<", near_wall_peak)


@claim("IV C, Fig. 22", "the near-wall peak rises with Re_p and with ρs/ρf",
       "profiles of disks at two Re_p or two density ratios, the rest the same")
def near_wall_peak_rises_with_inertia(records):
    return [c for along in ("Re_p", "density_ratio")
            for c in steps(disks(records), along, near_wall_peak, rising=True)]


@claim("IV C, Fig. 23", "the near-wall peak is higher for ellipses and sunflowers than for disks",
       "profiles of disks and of shaped grains at the same φ, Re_p and ρs/ρf")
def near_wall_peak_rises_off_the_disk(records):
    return [c for variant in ("ellipse", "sunflower")
            for c in against_disk(records, variant, near_wall_peak, "<")]


# ------------------------------------------------------------------- Sec. IV D: pair microstructure
@claim("IV D, Figs. 25-26", "g(r, θ) is higher in the compression quadrant (θ > 90°) than in the "
       "extension quadrant", "jobs with a pair distribution")
def pairs_gather_in_compression(records):
    return each_case(records, EXTENSION_G, "<", COMPRESSION_G)


@claim("IV D, Fig. 25", "g in the compression quadrant rises with φ",
       "pair distributions of disks at two φ, same Re_p and ρs/ρf")
def compression_pairs_rise_with_phi(records):
    return steps(disks(records), "phi_nominal", COMPRESSION_G, rising=True)


@claim("IV D, Fig. 25", "g in the compression quadrant rises with Re_p",
       "pair distributions of disks at two Re_p, same φ and ρs/ρf")
def compression_pairs_rise_with_re_p(records):
    return steps(disks(records), "Re_p", COMPRESSION_G, rising=True)


@claim("IV D, Fig. 25", "the Re_p effect on the compression quadrant weakens at larger φ",
       "pair distributions of disks at two φ and two Re_p each")
def re_p_pair_effect_weakens_with_phi(records):
    return _weaker_at_larger(increases(disks(records), "Re_p", "phi_nominal", COMPRESSION_G))


@claim("IV D, Fig. 25a-c", "heavier grains magnify the fore-aft asymmetry of g(r, θ)",
       "pair distributions of disks at two density ratios, same φ and Re_p")
def heavier_grains_magnify_asymmetry(records):
    return steps(disks(records), "density_ratio", fore_aft, rising=True)


@claim("IV D, Fig. 26", "g near contact in the compression quadrant falls as CV decreases",
       "pair distributions of disks and sunflowers at the same φ, Re_p and ρs/ρf")
def compression_pairs_fall_as_convexity_falls(records):
    return steps(shape_sweep(records, "sunflower"), "CV", COMPRESSION_G, rising=True)


# ----------------------------------------------------------------------- Sec. IV E: grain rotation
@claim("IV E, Fig. 27", "Ω* falls with φ at every Re_p", "disks at two φ, same Re_p and ρs/ρf")
def rotation_falls_with_phi(records):
    return steps(disks(records), "phi_nominal", OMEGA, rising=False)


@claim("IV E, Fig. 27", "Ω* falls with ρs/ρf", "disks at two density ratios, same φ and Re_p")
def rotation_falls_with_density(records):
    return steps(disks(records), "density_ratio", OMEGA, rising=False)


@claim("IV E, Fig. 27", "Ω* falls with Re_p", "disks at two Re_p, same φ and ρs/ρf")
def rotation_falls_with_re_p(records):
    return steps(disks(records), "Re_p", OMEGA, rising=False)


@claim("IV E, Fig. 28a", "Ω* falls as AR decreases", "disks and ellipses at the same φ, Re_p and ρs/ρf")
def rotation_falls_as_aspect_ratio_falls(records):
    return steps(shape_sweep(records, "ellipse"), "AR", OMEGA, rising=True)


@claim("IV E, Fig. 28b", "Ω* falls as CV decreases", "disks and sunflowers at the same φ, Re_p and ρs/ρf")
def rotation_falls_as_convexity_falls(records):
    return steps(shape_sweep(records, "sunflower"), "CV", OMEGA, rising=True)


@claim("IV E, Fig. 28", "Ω* falls faster with decreasing AR than with decreasing CV (per unit of "
       "the descriptor, disk to the most elongated / least convex grain)",
       "disks, ellipses and sunflowers at the same φ, Re_p and ρs/ρf")
def rotation_falls_faster_in_aspect_ratio(records):
    by_ar = _split(cases(shape_sweep(records, "ellipse"), (*SWEPT, "AR"), OMEGA), len(SWEPT))
    by_cv = _split(cases(shape_sweep(records, "sunflower"), (*SWEPT, "CV"), OMEGA), len(SWEPT))
    out = []
    for key in sorted(set(by_ar) & set(by_cv)):
        ar, cv = _drop_rate(by_ar[key]), _drop_rate(by_cv[key])
        if ar is not None and cv is not None:
            out.append(Comparison(f"Ω* drop per unit CV < per unit AR at {_at(SWEPT, key)}",
                                  cv, "<", ar))
    return out


def _drop_rate(series: dict) -> Optional[Estimate]:
    """(Omega* of the disk - of the grain furthest from it) / (1 - its descriptor)."""
    lowest = min(series)
    if 1.0 not in series or lowest >= 1.0:
        return None
    return (series[1.0] - series[lowest]).scaled(1.0 / (1.0 - lowest))


@claim("IV E, Fig. 28", "the shape-driven drop of Ω* is flatter at larger Re_p",
       "disks and shaped grains at two Re_p, same φ and ρs/ρf")
def rotation_drop_flatter_at_larger_re_p(records):
    return [c for variant, along in (("ellipse", "AR"), ("sunflower", "CV"))
            for c in _weaker_at_larger(increases(shape_sweep(records, variant), along, "Re_p", OMEGA))]


# ----------------------------------------------------------------------------------- the outputs
def as_rows(results: Iterable[ClaimResult]) -> list[dict]:
    return [{k: getattr(r, k) for k in COLUMNS} for r in results]


def counts(results: list) -> dict:
    return {v: sum(r.verdict == v for r in results) for v in (HOLDS, FAILS, UNRESOLVED, NO_DATA)}


def tally(results: list) -> str:
    c = counts(results)
    return (f"{c[HOLDS]} hold, {c[FAILS]} fail, {c[UNRESOLVED]} not resolved, "
            f"{c[NO_DATA]} without the cases they need")


def table(results: list) -> str:
    """The verdicts as plain text, one claim a line."""
    width = max((len(r.name) for r in results), default=0)
    lines = [f"paper's claims (Sec. IV): {tally(results)}"]
    lines += [f"  {r.name:<{width}}  {r.verdict:<12}  {r.section}" for r in results]
    return "\n".join(lines)


def markdown(results: list, note: Optional[str] = None, reduced_study: str = "") -> str:
    lines = ["# The paper's claims (Sec. IV), checked", ""]
    if note:
        lines += [f"{note} See the reduced study: [{REDUCED_STUDY.as_posix()}]({reduced_study}).", ""]
    lines += [f"{tally(results)}. A comparison decides only where its difference clears the "
              "combined 95 % intervals; see hpc_sphdem/campaign/claims.py for each rule.", "",
              "| claim | paper | verdict | evidence |", "| --- | --- | --- | --- |"]
    lines += [f"| {_md(r.statement)} (`{r.name}`) | {r.section} | **{r.verdict}** | {_md(r.evidence)} |"
              for r in results]
    return "\n".join(lines) + "\n"


def _md(text: str) -> str:
    return text.replace("|", "\\|")


# ----------------------------------------------------------------------- what small cells can show
PAPER_CELL = {"H_over_R": 50.0, "L_over_R": 100.0, "D_over_dp": 30.0}   # Sec. IV: L = 2H = 100R, D/30
# Below these a cell is small: fewer than 10 diameters between the walls leave no bulk beside the
# wall layers (Fig. 21: a layer at each wall); fewer than 20 along the flow hold only a handful of
# grains; under D/15 is coarser than the coarsest resolution of the convergence study (Fig. 14).
SMALL_BELOW = {"H_over_R": 20.0, "L_over_R": 40.0, "D_over_dp": 15.0}


def smallest_cell(rows: list) -> dict:
    """The smallest value of each cell dimension over the rows that record it (none: absent)."""
    out = {}
    for k in SMALL_BELOW:
        vals = [v for v in (_number(r.get(k)) for r in rows) if v is not None]
        if vals:
            out[k] = min(vals)
    return out


def small_cell_note(rows: list, results: list) -> Optional[str]:
    """A plain paragraph on what cells this small can and cannot show; None for larger cells
    (or where no row records its cell)."""
    cell = smallest_cell(rows)
    reasons = [_WHY_SMALL[k](v) for k, v in cell.items() if v < SMALL_BELOW[k]]
    if not reasons:
        return None
    flags = [v for r in rows for k, v in r.items() if k.endswith("_short") and v is not None]
    short = sum(bool(_number(v)) for v in flags)
    return (f"These cells are small: {'; '.join(reasons)}"
            + (f"; and {short} of {len(flags)} means come from series too short for their "
               f"correlation time (no 95 % interval)" if short else "") + ". "
            "Such cells show that every stage runs and writes every table and figure, the sizes "
            "of μr, of its stress parts and of Ω*, and effects larger than their own noise. They "
            "cannot show the paper's trends that are smaller than that noise (the effects of "
            "Re_p, of ρs/ρf and of the grain shape, the trends of Ω*), nor the layering at the "
            "walls or the pair microstructure: a result below that goes against the paper is "
            "no evidence against it, and one that agrees is no evidence for it. "
            f"Of the {len(results)} claims checked below: {tally(results)}."
            + _leaning(results))


def _leaning(results: list) -> str:
    """The unresolved claims whose means alone go against the paper: what a reader of the
    tables would otherwise take for contradictions."""
    against = [r.statement for r in results if r.verdict == UNRESOLVED
               and any(c.leans_against() for c in r.comparisons)]
    if not against:
        return ""
    return (f" The means of {len(against)} of the unresolved ones go against the paper (" +
            "; ".join(against) + "), none beyond its error bars.")


_WHY_SMALL = {
    "H_over_R": lambda v: (f"the walls are {v:g}R apart ({v / 2:g} grain diameters; the paper: "
                           f"{PAPER_CELL['H_over_R']:g}R), so the grain layers at the walls take "
                           f"much of the gap and μr mixes wall slip with the bulk"),
    "L_over_R": lambda v: (f"the cell is {v:g}R long (the paper: {PAPER_CELL['L_over_R']:g}R) and "
                           f"holds a handful of grains, so their fluctuations are large and "
                           f"g(r, θ) counts few pairs"),
    "D_over_dp": lambda v: (f"a grain diameter is {v:g} particles (the paper: "
                            f"{PAPER_CELL['D_over_dp']:g}), coarser than the coarsest case of its "
                            f"convergence study (Fig. 14: D/15), so the gaps between grains are "
                            f"barely resolved"),
}


def reduced_study_link(out: Path) -> str:
    """The reduced study's page relative to the results folder ``out`` (a link that works from
    index.html or claims.md wherever the results are written on this machine)."""
    target = Path(__file__).resolve().parents[2] / REDUCED_STUDY
    try:
        return Path(os.path.relpath(target, Path(out).resolve())).as_posix()
    except ValueError:          # another drive (Windows): no relative path
        return target.as_uri()
