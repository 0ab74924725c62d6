"""aggregate-results: one row per finished job (unfinished ones listed as skipped), CSV + HDF5
summary, the paper's figures, index.html; scenes without some diagnostics skip only the figures
that need them."""
from __future__ import annotations

import csv
import json
import os
import subprocess

import h5py
import numpy as np
import pytest
import yaml

from hpc_sphdem.campaign import jobs as J
from hpc_sphdem.campaign import states as S
from hpc_sphdem.campaign.figures import FIGURES
from test_campaign_support import FAKE, PY, campaign_cli


@pytest.fixture
def expanded(tmp_path):
    doc = {"campaign": "agg", "base": {"scene": "couette_suspension", "time": {"max_steps": 10}},
           "axes": {"params.phi": [0.14, 0.25, 0.36], "params.Re_p": [0.15, 0.45]},
           "repeats": {"count": 2, "base_seed": 3}}
    p = tmp_path / "agg.yaml"
    p.write_text(yaml.safe_dump(doc))
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    return p, root, J.load_index(root, "agg")["jobs"]


def _run_fake(jdir, **env):
    r = subprocess.run([PY, FAKE, "run", str(jdir / "scene.yaml"), "--out", str(jdir)],
                       env=dict(os.environ, FAKE_STEP_S="0", **env))
    assert r.returncode == 0
    S.end_attempt(jdir, 0)


def test_rows_skips_tables_and_figures(expanded, capsys):
    p, root, recs = expanded
    cdir = root / "agg"
    assert len(recs) == 12
    for rec in recs[:-2]:
        _run_fake(cdir / rec["id"])
    J.update_state(cdir / recs[-1]["id"], lambda c: {**c, "state": "failed", "reason": "NaN in density"})
    capsys.readouterr()
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    assert "10 finished job(s)" in out and "skipped 2 unfinished" in out
    assert f"skipped {recs[-1]['id']}" in out and "NaN in density" in out
    assert f"skipped {recs[-2]['id']}" in out and "pending" in out
    res = cdir / "results"
    with open(res / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["id"] for r in rows] == [r["id"] for r in recs[:-2]]
    r0 = rows[0]
    for q in ("mu_r_wall", "stress_contact", "omega_star"):
        assert float(r0[f"{q}_mean"]) == pytest.approx(
            h5py.File(cdir / r0["id"] / "run.h5")["diagnostics/summary"].attrs[f"{q}_mean"])
        assert float(r0[f"{q}_sem"]) > 0
    assert float(r0["phi_nominal"]) == 0.14 and float(r0["phi_realised"]) < 0.14
    with h5py.File(res / "summary.h5") as f:
        assert f.attrs["n_rows"] == 10
        assert [x.decode() for x in f["summary/id"][...]] == [r["id"] for r in rows]
        assert np.allclose(f["summary/mu_r_wall_mean"][...], [float(r["mu_r_wall_mean"]) for r in rows])
        assert sorted(x.decode() for x in f["skipped/id"][...]) == sorted(r["id"] for r in recs[-2:])
    grouped = list(csv.DictReader(open(res / "summary_by_case.csv")))
    assert [int(g["n_repeats"]) for g in grouped] == [2] * 5      # 2 seeds each
    # every figure but the convergence one: this campaign varies neither resolution nor cell
    for fname, _, _ in FIGURES[1:]:
        assert (res / fname).exists(), fname
    assert FIGURES[0][0] == "fig14_convergence.png" and not (res / FIGURES[0][0]).exists()
    assert "figure fig14_convergence.png not written" in out
    html = (res / "index.html").read_text()
    assert "Skipped (2 unfinished)" in html and html.count("<img ") == len(FIGURES) - 1
    # a second aggregate gives the same table: no duplicated rows
    before = (res / "summary.csv").read_text()
    assert campaign_cli("aggregate-results", p, "--jobs-root", root, "-q") == 0
    assert (res / "summary.csv").read_text() == before


def test_missing_diagnostics_skip_only_their_figures(expanded, capsys):
    p, root, recs = expanded
    cdir = root / "agg"
    for rec in recs[:3]:
        jdir = cdir / rec["id"]
        with h5py.File(jdir / "run.h5", "w") as f:
            f.attrs["scene"] = "couette_suspension"
            t = np.linspace(0, 1, 40)
            f["timeseries/t"] = t
            f["timeseries/mu_r_wall"] = 2 + 0.01 * np.sin(40 * t)
        (jdir / "status.json").write_text(json.dumps({"state": "done", "reason": None, "step": 40}))
    capsys.readouterr()
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    assert "3 finished job(s)" in out
    assert "fig21_phi_profiles_by_phi.png not written: no finished job has /diagnostics/profiles/phi" in out
    assert "fig25_pair_distribution.png not written" in out
    res = cdir / "results"
    assert "fig15_flow_curves.png not written: no finished job has gamma_dot" in out
    assert (res / "fig16_mu_vs_phi.png").exists()             # phi from the campaign's record
    rows = list(csv.DictReader(open(res / "summary.csv")))
    assert rows[0]["stats"].startswith("timeseries") and float(rows[0]["mu_r_wall_mean"]) == pytest.approx(2, abs=0.02)
    # error bars from the series' correlation time, with n_eff and the short flag beside the mean
    assert float(rows[0]["mu_r_wall_neff"]) > 0 and rows[0]["mu_r_wall_short"] in ("0", "1")
    with h5py.File(res / "summary.h5") as f:
        assert all(f"{q}_{k}" in f["summary"] for q in ("mu_r_wall", "omega_star")
                   for k in ("mean", "sem", "ci95", "neff", "short"))
        assert "mu_r_wall_bulk_agree" in f["summary"]


def test_nothing_finished(expanded, capsys):
    p, root, recs = expanded
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 1
    out = capsys.readouterr().out
    assert "0 finished job(s)" in out and "skipped 12 unfinished" in out
    assert (root / "agg" / "results" / "index.html").exists()


def test_convergence_figure_and_cost_columns(tmp_path, capsys):
    """Fig. 14 from jobs that differ only in resolution or cell; the table carries each run's
    wall seconds and steps (from its status.json) beside its mu_r."""
    doc = {"campaign": "conv", "base": {"scene": "couette_suspension", "time": {"max_steps": 10},
                                        "params": {"phi": 0.47, "Re_p": 0.15}},
           "blocks": [{"name": "resolution", "set": {"params.L_over_R": 24, "params.H_over_R": 12},
                       "axes": {"resolution.n": [6, 8]}},
                      {"name": "cell", "set": {"resolution.n": 6},
                       "cases": [{"params.L_over_R": 36, "params.H_over_R": 18}]}]}
    p = tmp_path / "conv.yaml"
    p.write_text(yaml.safe_dump(doc))
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    recs = J.load_index(root, "conv")["jobs"]
    for rec in recs:
        _run_fake(root / "conv" / rec["id"])
    capsys.readouterr()
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    res = root / "conv" / "results"
    assert (res / "fig14_convergence.png").exists()
    rows = list(csv.DictReader(open(res / "summary.csv")))
    assert sorted(float(r["D_over_dp"]) for r in rows) == [6, 6, 8]
    assert sorted(float(r["L_over_R"]) for r in rows) == [24, 24, 36]
    for r in rows:
        st = json.load(open(root / "conv" / r["id"] / "status.json"))
        assert int(r["steps"]) == st["step"]
