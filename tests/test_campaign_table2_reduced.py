"""campaigns/table2_reduced.yaml: the paper's Table II matrix at the reduced cell and resolution.

The matrix itself is checked against campaigns/table2.yaml (the same 34 cases, the same Table II
Ba checks; only the cell, the resolution and the resources differ), and a two-case slice of it
(one disk case, one shape variant) runs end to end through the real single-node Slurm to
aggregate-results' tables and claims, with its strain end cut so that it takes a minute."""
from __future__ import annotations

import csv
import json

import pytest
import yaml

from hpc_sphdem.campaign.matrix import expand
from hpc_sphdem.campaign.spec import load_campaign
from test_campaign_support import (ROOT, campaign_cli, ensure_slurm, real_solver_ready,
                                   status_json)

REDUCED = ROOT / "campaigns" / "table2_reduced.yaml"
FULL = ROOT / "campaigns" / "table2.yaml"


def _matrix(path):
    """{(phi, Re_p, density ratio, shape): the Table II Ba check} of a campaign's jobs."""
    out = {}
    for job in expand(load_campaign(path)).jobs:
        p = job.scene["params"]
        shape = tuple(sorted((k, v) for k, v in p["shape"].items() if v is not None))
        key = (p["phi"], p["Re_p"], p["density_ratio"], shape)
        assert key not in out, key
        out[key] = job.check.get("Ba")
    return out


def test_reduced_campaign_is_table2_at_the_reduced_size():
    full = expand(load_campaign(FULL)).jobs
    reduced = expand(load_campaign(REDUCED)).jobs
    assert _matrix(REDUCED) == _matrix(FULL)
    assert len(_matrix(REDUCED)) == 34
    for job in reduced:
        p = job.scene["params"]
        assert (p["L_over_R"], p["H_over_R"], job.scene["resolution"]["n"]) == (24, 12, 8)
        assert p["steady_detect"] is True and p["strain_end"] == 30.0
    # the paper's own size stays in table2.yaml
    p = full[0].scene["params"]
    assert (p["L_over_R"], p["H_over_R"], full[0].scene["resolution"]["n"]) == (100, 50, 30)


@pytest.mark.slow
@pytest.mark.slurm
def test_two_case_slice_through_slurm_then_aggregate(tmp_path, capsys, monkeypatch):
    why = real_solver_ready()
    if why:
        pytest.skip(f"waiting on the solver: {why}")
    monkeypatch.delenv("HPC_SPHDEM_RUN_COMMAND", raising=False)
    ensure_slurm()
    doc = yaml.safe_load(REDUCED.read_text())
    doc["campaign"] = "t2slice"
    disks, _, shapes = doc["blocks"]          # the disks, the shapes at Re_p 0.3 and at 4.5
    # one disk case and one shape variant, as the campaign writes them, each cut to a short run
    disks["cases"] = [c for c in disks["cases"]
                      if (c["params.phi"], c["params.Re_p"], c["params.density_ratio"]) == (0.36, 0.45, 10)]
    shapes["cases"] = [c for c in shapes["cases"] if c.get("params.shape.AR") == 0.33]
    doc["blocks"] = [disks, shapes]
    doc["base"]["params"].update({"strain_end": 0.4, "steady_detect": False, "strain_window": 0.2})
    doc["resources"]["time"] = "00:20:00"
    p = tmp_path / "t2slice.yaml"
    p.write_text(yaml.safe_dump(doc))
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root) == 0
    capsys.readouterr()
    rc = campaign_cli("campaign", "status", p, "--jobs-root", root, "--wait", "--interval", "5",
                      "--timeout", "900")
    views = status_json(p, root, capsys)
    assert rc == 0 and [v["state"] for v in views] == ["done", "done"], views
    for v in views:  # through Slurm, not a local run
        status = json.loads((root / "t2slice" / v["id"] / "status.json").read_text())
        assert status["slurm_job_id"], status
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    assert "2 finished job(s)" in out
    res = root / "t2slice" / "results"
    rows = list(csv.DictReader(open(res / "summary.csv")))
    assert sorted(r["id"] for r in rows) == sorted(v["id"] for v in views)
    assert {r["shape"] for r in rows} >= {"disk"} and len({r["shape"] for r in rows}) == 2, rows
    for r in rows:
        assert float(r["mu_r_wall_mean"]) > 1.0 and int(float(r["steps"])) > 0 and float(r["wall_s"]) > 0, r
    claims = list(csv.DictReader(open(res / "claims.csv")))
    assert claims and all(c["verdict"] for c in claims)
