"""The paper's claims checked from aggregated records (campaign/claims.py): synthetic records
built so that each kind of claim (a trend over a sweep, a trend's dependence on another
parameter, one stress part dominating another, the anisotropy of g(r, theta), the layering at
the wall) holds, fails or is not resolved by the error bars; then once through aggregate-results."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml

from hpc_sphdem.campaign import claims as C
from hpc_sphdem.campaign import jobs as J
from hpc_sphdem.campaign.aggregate import Record
from test_campaign_support import campaign_cli
from test_campaign_aggregate import _run_fake


def rec(phi=0.25, re=0.15, rho=2.65, shape="disk", AR=1.0, CV=1.0, profiles=None, pair=None, **q):
    """A record of one case; q: quantity -> (mean, 95 % half-width[, short])."""
    row = {"phi_nominal": phi, "Re_p": re, "density_ratio": rho, "shape": shape, "AR": AR, "CV": CV}
    for name, v in q.items():
        row[f"{name}_mean"], row[f"{name}_ci95"] = v[0], v[1]
        row[f"{name}_short"] = int(len(v) > 2 and v[2])
    return Record(row=row, profiles=profiles or {}, pair=pair or {})


def mu(*values, err=0.05, **case):
    """Disks along phi (case fixed) with mu_r_wall = values."""
    return [rec(phi=p, mu_r_wall=(v, err), **case) for p, v in zip((0.14, 0.25, 0.36, 0.47), values)]


# ------------------------------------------------------------------------------------ trends
@pytest.mark.parametrize("values, expected", [
    ((1.5, 2.0, 3.0), C.HOLDS),           # every step up beyond the errors
    ((1.5, 2.0, 1.6), C.FAILS),           # one step down beyond them sinks it
    ((1.5, 1.52, 3.0), C.UNRESOLVED),     # one step within the combined 95 % intervals
    ((1.5,), C.NO_DATA),                  # a single phi: no step
])
def test_a_trend_holds_fails_or_is_unresolved(values, expected):
    assert C.mu_r_rises_with_phi(mu(*values)).verdict == expected


def test_the_combined_interval_decides_a_step():
    # 0.1 apart with half-widths 0.05 each: sqrt(2) * 0.05 = 0.071 < 0.1, resolved;
    # half-widths 0.08 each: 0.113 > 0.1, not
    assert C.mu_r_rises_with_phi(mu(1.5, 1.6, err=0.05)).verdict == C.HOLDS
    assert C.mu_r_rises_with_phi(mu(1.5, 1.6, err=0.08)).verdict == C.UNRESOLVED


def test_a_short_series_leaves_a_step_unresolved_whatever_its_size():
    recs = [rec(0.14, mu_r_wall=(3.0, 0.01, True)), rec(0.25, mu_r_wall=(1.0, 0.01))]
    res = C.mu_r_rises_with_phi(recs)
    assert res.verdict == C.UNRESOLVED and "series short" in res.evidence


def test_a_mean_without_interval_uses_its_standard_error():
    recs = mu(1.5, 1.6, err=None)
    for r, sem in zip(recs, (0.02, 0.02)):
        r.row["mu_r_wall_sem"] = sem       # 1.96 * 0.02 * sqrt(2) = 0.055 < 0.1
    assert C.mu_r_rises_with_phi(recs).verdict == C.HOLDS
    for r in recs:
        del r.row["mu_r_wall_sem"]
    assert "no error bar" in C.mu_r_rises_with_phi(recs).evidence


def test_steps_hold_the_other_parameters_fixed():
    # phi changes together with Re_p: not a step of either sweep
    recs = [rec(0.14, re=0.15, mu_r_wall=(1.5, 0.01)), rec(0.25, re=0.45, mu_r_wall=(2.5, 0.01))]
    assert C.mu_r_rises_with_phi(recs).verdict == C.NO_DATA
    assert C.shear_thickening(recs).verdict == C.NO_DATA
    # one sweep at each Re_p: both must rise
    recs = mu(1.5, 2.0, re=0.15) + mu(2.0, 1.5, re=0.45)
    res = C.mu_r_rises_with_phi(recs)
    assert res.verdict == C.FAILS and "Re_p=0.45" in res.evidence and "as claimed" in res.evidence


def test_repeats_are_averaged_before_comparing():
    recs = [rec(0.14, mu_r_wall=(1.4, 0.05)), rec(0.14, mu_r_wall=(1.6, 0.05)),
            rec(0.25, mu_r_wall=(1.8, 0.05))]
    res = C.mu_r_rises_with_phi(recs)
    assert res.verdict == C.HOLDS and res.evidence.count("φ 0.14→0.25") == 1 and "1.5±0.035" in res.evidence


def test_rotation_falls_in_magnitude_whatever_its_sign():
    up = [rec(0.14, omega_star=(-0.45, 0.01)), rec(0.36, omega_star=(-0.30, 0.01))]
    assert C.rotation_falls_with_phi(up).verdict == C.HOLDS
    assert C.rotation_falls_with_phi([rec(0.14, omega_star=(0.30, 0.01)),
                                      rec(0.36, omega_star=(0.45, 0.01))]).verdict == C.FAILS


def test_shape_sweeps_put_the_disk_at_one():
    disk = rec(0.36, mu_r_wall=(2.0, 0.05), omega_star=(0.40, 0.01))
    e66 = rec(0.36, shape="ellipse", AR=0.66, mu_r_wall=(2.4, 0.05), omega_star=(0.30, 0.01))
    e33 = rec(0.36, shape="ellipse", AR=0.33, mu_r_wall=(3.0, 0.05), omega_star=(0.10, 0.01))
    assert C.mu_r_rises_as_aspect_ratio_falls([disk, e66, e33]).verdict == C.HOLDS
    assert C.rotation_falls_as_aspect_ratio_falls([disk, e66, e33]).verdict == C.HOLDS
    e33.row["mu_r_wall_mean"] = 2.2        # AR 0.66 -> 0.33 goes the other way
    assert C.mu_r_rises_as_aspect_ratio_falls([disk, e66, e33]).verdict == C.FAILS
    # a sunflower is no step of the AR sweep
    sun = rec(0.36, shape="sunflower", CV=0.84, mu_r_wall=(1.0, 0.05))
    assert C.mu_r_rises_as_aspect_ratio_falls([disk, sun]).verdict == C.NO_DATA
    assert C.mu_r_rises_as_convexity_falls([disk, sun]).verdict == C.FAILS


def test_rotation_falls_faster_in_aspect_ratio_per_unit_descriptor():
    disk = rec(0.36, omega_star=(0.40, 0.01))
    ell = rec(0.36, shape="ellipse", AR=0.5, omega_star=(0.20, 0.01))     # 0.2 / 0.5 = 0.4
    sun = rec(0.36, shape="sunflower", CV=0.8, omega_star=(0.38, 0.01))   # 0.02 / 0.2 = 0.1
    assert C.rotation_falls_faster_in_aspect_ratio([disk, ell, sun]).verdict == C.HOLDS
    sun.row["omega_star_mean"] = 0.2                                      # 1.0 per unit CV
    assert C.rotation_falls_faster_in_aspect_ratio([disk, ell, sun]).verdict == C.FAILS
    assert C.rotation_falls_faster_in_aspect_ratio([disk, ell]).verdict == C.NO_DATA


# ------------------------------------------------------------- a trend against another parameter
def _grid(rise_low_phi, rise_high_phi, err=0.02):
    return [rec(0.25, re=0.15, mu_r_wall=(2.0, err)), rec(0.25, re=0.45, mu_r_wall=(2.0 + rise_low_phi, err)),
            rec(0.36, re=0.15, mu_r_wall=(3.0, err)), rec(0.36, re=0.45, mu_r_wall=(3.0 + rise_high_phi, err))]


@pytest.mark.parametrize("low, high, expected", [(0.1, 0.5, C.HOLDS), (0.5, 0.1, C.FAILS),
                                                 (0.1, 0.12, C.UNRESOLVED)])
def test_shear_thickening_stronger_at_larger_phi(low, high, expected):
    assert C.shear_thickening_stronger_at_larger_phi(_grid(low, high)).verdict == expected


def test_a_mixed_difference_needs_both_parameters_varied():
    assert C.shear_thickening_stronger_at_larger_phi(_grid(0.1, 0.5)[:3]).verdict == C.NO_DATA


# -------------------------------------------------------------------------------- dominance
def _stresses(phi, fluid, hydro, contact, reynolds=0.01, err=0.05):
    return rec(phi, stress_fluid=(fluid, err), stress_hydro=(hydro, err), stress_contact=(contact, err),
               stress_reynolds_grain=(reynolds, err), stress_reynolds_fluid=(reynolds, err),
               mu_r_bulk=(fluid + hydro + contact + 2 * reynolds, err))


@pytest.mark.parametrize("fluid, expected", [(1.0, C.HOLDS), (3.0, C.FAILS), (1.95, C.UNRESOLVED)])
def test_grain_stresslet_dominates_when_dense(fluid, expected):
    assert C.grain_stresslet_dominates_when_dense([_stresses(0.47, fluid, 1.2, 0.8)]).verdict == expected


def test_dominance_claims_keep_to_the_papers_range_of_phi():
    dilute = [_stresses(0.25, 1.0, 0.6, 0.1)]
    assert C.grain_stresslet_dominates_when_dense(dilute).verdict == C.NO_DATA
    assert C.hydrodynamic_leads_contact_below_dense(dilute).verdict == C.HOLDS
    assert C.hydrodynamic_leads_contact_below_dense([_stresses(0.25, 1.0, 0.1, 0.6)]).verdict == C.FAILS
    assert C.hydrodynamic_leads_contact_below_dense([_stresses(0.47, 1.0, 0.1, 0.6)]).verdict == C.NO_DATA


def test_reynolds_stress_bound():
    assert C.reynolds_stress_is_small([_stresses(0.36, 1.0, 1.0, 0.5, reynolds=0.02)]).verdict == C.HOLDS
    assert C.reynolds_stress_is_small([_stresses(0.36, 1.0, 1.0, 0.5, reynolds=0.5)]).verdict == C.FAILS


def test_wall_and_bulk_agree_within_the_intervals():
    assert C.wall_and_bulk_mu_r_agree([rec(mu_r_wall=(2.0, 0.05), mu_r_bulk=(2.05, 0.05))]).verdict == C.HOLDS
    assert C.wall_and_bulk_mu_r_agree([rec(mu_r_wall=(2.0, 0.05), mu_r_bulk=(2.3, 0.05))]).verdict == C.FAILS


# -------------------------------------------------------------------------------- anisotropy
def _pair(extension, compression, samples=100, neff=100, short=False):
    """A pair distribution whose 2R-2.1R shell counts ``extension`` / ``compression`` ordered
    pairs in each bin of its quadrant, against 10 expected in every bin."""
    th = np.arange(0, 180, 10.0) + 5.0
    counts = np.zeros((2, len(th)))
    counts[1] = np.where(th < 90, extension, compression)
    expected = np.full((2, len(th)), 10.0)
    r = rec(0.36, pair={"theta_deg": th, "g": counts[1] / expected[1], "counts": counts,
                        "expected": expected})
    r.row.update({"profile_samples": samples, "stress_contact_neff": neff, "stress_contact_short": int(short)})
    return r


@pytest.mark.parametrize("pairs, expected", [
    (_pair(100, 200), C.HOLDS),                       # g 10 against 20, many pairs
    (_pair(200, 100), C.FAILS),
    (_pair(2, 3), C.UNRESOLVED),                      # few pairs: Poisson's error covers it
    (_pair(100, 200, samples=10000, neff=2), C.UNRESOLVED),   # the same pairs seen over and over
    (_pair(100, 200, short=True), C.UNRESOLVED),
])
def test_compression_quadrant(pairs, expected):
    assert C.pairs_gather_in_compression([pairs]).verdict == expected


def test_pairs_without_counts_have_no_error_bar():
    r = _pair(100, 200)
    del r.pair["counts"]
    res = C.pairs_gather_in_compression([r])
    assert res.verdict == C.UNRESOLVED and "no error bar" in res.evidence
    assert C.pairs_gather_in_compression([rec()]).verdict == C.NO_DATA


def test_asymmetry_rises_with_density():
    light, heavy = _pair(100, 200), _pair(100, 400)
    heavy.row["density_ratio"] = 10.0
    assert C.heavier_grains_magnify_asymmetry([light, heavy]).verdict == C.HOLDS
    assert C.heavier_grains_magnify_asymmetry([_pair(100, 400), _rho(_pair(100, 200), 10.0)]).verdict == C.FAILS


def _rho(r, rho):
    r.row["density_ratio"] = rho
    return r


# -------------------------------------------------------------------------------- layering
def _profile(peak, noise=0.0, h_over_r=50.0, phi=0.47, seed=0, dip=0.0):
    """A solid-fraction profile: bulk phi, a layer one radius off the stationary wall standing
    ``peak`` above it, ``dip`` less within 4R of the wall, and layer-to-layer noise."""
    z = (np.arange(250) + 0.5) / 250
    r_over_h = 1.0 / h_over_r
    prof = phi + peak * np.exp(-((z - r_over_h) / (0.5 * r_over_h)) ** 2) - dip * (z < 4 * r_over_h)
    prof = prof + noise * np.random.default_rng(seed).standard_normal(len(z))
    r = rec(phi, profiles={"z": z, "phi": prof})
    r.row["H_over_R"] = h_over_r
    return r


@pytest.mark.parametrize("profile, expected", [
    (_profile(0.2), C.HOLDS),
    (_profile(0.0, dip=0.2), C.FAILS),               # depleted at the wall
    (_profile(0.2, noise=1.0), C.UNRESOLVED),        # the bulk wanders as much as the peak
])
def test_layering_at_the_wall(profile, expected):
    assert C.grains_layer_at_the_wall([profile]).verdict == expected


def test_layering_needs_a_bulk_and_the_cell_height():
    assert C.grains_layer_at_the_wall([_profile(0.2, h_over_r=6.0)]).verdict == C.NO_DATA
    r = _profile(0.2)
    del r.row["H_over_R"]
    assert C.grains_layer_at_the_wall([r]).verdict == C.NO_DATA


def test_layering_is_judged_at_the_densest_phi_only():
    assert C.grains_layer_at_the_wall([_profile(0.0, dip=0.1, phi=0.14),
                                       _profile(0.2, phi=0.47)]).verdict == C.HOLDS


def test_near_wall_peak_against_the_disk():
    disk, ell = _profile(0.1, phi=0.36), _profile(0.3, phi=0.36)
    ell.row.update(shape="ellipse", AR=0.33)
    assert C.near_wall_peak_rises_off_the_disk([disk, ell]).verdict == C.HOLDS
    disk.profiles["phi"] = _profile(0.5, phi=0.36).profiles["phi"]
    assert C.near_wall_peak_rises_off_the_disk([disk, ell]).verdict == C.FAILS


# ---------------------------------------------------------------------------- the whole table
def test_every_claim_says_no_data_without_records_and_names_its_section():
    results = C.evaluate([])
    assert len(results) == len(C.CLAIMS) >= 30
    assert all(r.verdict == C.NO_DATA and r.evidence.startswith("needs ") for r in results)
    assert all(r.section.startswith("IV") and r.statement for r in results)
    assert len({r.name for r in results}) == len(results)


def test_table_and_markdown_list_every_claim():
    results = C.evaluate(mu(1.5, 2.0))
    text, md = C.table(results), C.markdown(results, "Small.", "../docs/x.md")
    assert "1 hold" in text and all(r.name in text and r.name in md for r in results)
    assert "[docs/table2_reduced/README.md](../docs/x.md)" in md
    assert md.count("\n| ") == len(results) + 2        # the header, its rule, a row a claim


def test_small_cells_get_a_note_and_large_ones_none():
    small = [{"L_over_R": 12.0, "H_over_R": 8.0, "D_over_dp": 6.0, "mu_r_wall_short": 1}]
    note = C.small_cell_note(small, C.evaluate([]))
    assert "8R apart" in note and "12R long" in note and "6 particles" in note and "1 of 1" in note
    assert C.small_cell_note([{"L_over_R": 100.0, "H_over_R": 50.0, "D_over_dp": 30.0}], []) is None
    assert C.small_cell_note([{"id": "x"}], []) is None      # cell unknown: say nothing
    # means that go against the paper but within their error bars are named as such
    against = C.evaluate(mu(2.0, 1.5, err=1.0))
    assert "go against the paper (μr rises with φ at every Re_p), none beyond" in C.small_cell_note(small, against)
    only_coarse = C.small_cell_note([{"L_over_R": 100.0, "H_over_R": 50.0, "D_over_dp": 10.0}], [])
    assert "10 particles" in only_coarse and "apart" not in only_coarse


# -------------------------------------------------------------------- through aggregate-results
def test_aggregate_writes_the_claims_and_the_small_cell_note(tmp_path, capsys):
    doc = {"campaign": "cl", "base": {"scene": "couette_suspension", "time": {"max_steps": 10},
                                      "params": {"L_over_R": 12, "H_over_R": 8}, "resolution": {"n": 6}},
           "axes": {"params.phi": [0.14, 0.36], "params.Re_p": [0.15, 0.45]}}
    p = tmp_path / "cl.yaml"
    p.write_text(yaml.safe_dump(doc))
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    for job in J.load_index(root, "cl")["jobs"]:
        _run_fake(root / "cl" / job["id"])
    capsys.readouterr()
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    res = root / "cl" / "results"
    rows = {r["name"]: r for r in csv.DictReader(open(res / "claims.csv"))}
    assert len(rows) == len(C.CLAIMS)
    # the fake solver's mu_r rises with phi and Re_p, its |Omega*| falls with phi
    assert rows["mu_r_rises_with_phi"]["verdict"] == C.HOLDS
    assert rows["rotation_falls_with_phi"]["verdict"] == C.HOLDS
    assert rows["rotation_falls_as_aspect_ratio_falls"]["verdict"] == C.NO_DATA
    assert "mu_r_rises_with_phi" in out and "paper's claims (Sec. IV)" in out
    html = (res / "index.html").read_text()
    assert "The paper's claims, checked" in html and "class='caveat'" in html
    assert "8R apart" in html and "table2_reduced/README.md" in html
    assert "8R apart" in (res / "claims.md").read_text()
    summary = list(csv.DictReader(open(res / "summary.csv")))
    assert {tuple(float(r[k]) for k in ("L_over_R", "H_over_R", "D_over_dp")) for r in summary} == {(12, 8, 6)}
