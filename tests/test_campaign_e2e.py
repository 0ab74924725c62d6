"""End to end with the real solver: campaigns/demo.yaml through the real single-node Slurm
(expand -> submit -> wait -> aggregate: every job done, every figure written), and the kill
tests: a job SIGKILLed mid-run and a job that reaches its Slurm time limit both finish after
resubmit with results identical to an uninterrupted run, and the aggregate has no lost or
duplicated rows."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
from pathlib import Path

import pytest
import yaml

from hpc_sphdem.campaign import jobs as J
from hpc_sphdem.campaign import states as S
from hpc_sphdem.campaign.figures import FIGURES
from test_campaign_support import (PY, ROOT, campaign_cli, ensure_slurm, h5_equal,
                                   real_solver_ready, status_json, wait_for)

CONVERGENCE = FIGURES[0][0]  # fig14_convergence.png

pytestmark = pytest.mark.slow
DEMO = ROOT / "campaigns" / "demo.yaml"


@pytest.fixture(autouse=True)
def solver(monkeypatch):
    why = real_solver_ready()
    if why:
        pytest.skip(f"waiting on the solver: {why}")
    monkeypatch.delenv("HPC_SPHDEM_RUN_COMMAND", raising=False)
    monkeypatch.setenv("OMPI_ALLOW_RUN_AS_ROOT", "1")
    monkeypatch.setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")


def _one_job(tmp_path, name, **params) -> Path:
    """A single small demo job (1 rank) with frequent checkpoints."""
    doc = yaml.safe_load(DEMO.read_text())
    doc["campaign"] = name
    doc.pop("blocks")
    doc["base"]["params"].update(params)
    doc["base"]["output"]["checkpoint_every_s"] = 2.0
    doc["cases"] = [{"params.phi": 0.2}]
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _submit_local(p, root, env=None, check=True):
    r = subprocess.run([PY, "-m", "hpc_sphdem.campaign", "campaign", "submit", str(p), "--local",
                        "--jobs-root", str(root), "-q"], cwd=ROOT, capture_output=True, text=True,
                       env=env or dict(os.environ), timeout=1200)
    if check:
        assert r.returncode == 0, r.stdout + r.stderr
    return r


@pytest.mark.slurm
def test_demo_campaign_through_slurm_then_aggregate(tmp_path, capsys):
    ensure_slurm()
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", DEMO, "--jobs-root", root) == 0
    assert campaign_cli("campaign", "submit", DEMO, "--jobs-root", root) == 0
    capsys.readouterr()
    rc = campaign_cli("campaign", "status", DEMO, "--jobs-root", root, "--wait", "--interval", "5",
                      "--timeout", "1000")
    views = status_json(DEMO, root, capsys)
    assert rc == 0 and [v["state"] for v in views] == ["done"] * len(views), views
    assert len(views) == 7
    assert campaign_cli("aggregate-results", DEMO, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    assert "7 finished job(s)" in out and "skipped" not in out
    # every figure but the convergence one (the demo varies neither resolution nor cell)
    assert all(CONVERGENCE in line for line in out.splitlines() if "not written" in line)
    res = root / "demo" / "results"
    for fname, _, _ in FIGURES[1:]:
        assert (res / fname).stat().st_size > 5000, fname
    rows = list(csv.DictReader(open(res / "summary.csv")))
    assert sorted(r["id"] for r in rows) == sorted(v["id"] for v in views)
    for r in rows:   # Ba from the realised fraction, as the solver recorded it
        phi = float(r["phi_realised"])
        assert float(r["Ba"]) == pytest.approx(phi / (1 - phi) * float(r["density_ratio"]) * float(r["Re_p"]))


def test_sigkill_mid_run_then_resubmit_matches_uninterrupted(tmp_path, capsys):
    p = _one_job(tmp_path, "kill9", strain_end=4.0)
    ref = tmp_path / "ref"
    _submit_local(p, ref)
    root = tmp_path / "jobs"
    exlog = open(tmp_path / "executor.log", "w")
    ex = subprocess.Popen([PY, "-m", "hpc_sphdem.campaign", "campaign", "submit", str(p), "--local",
                           "--jobs-root", str(root)], cwd=ROOT, start_new_session=True,
                          stdout=exlog, stderr=exlog)
    cdir = root / "kill9"
    try:
        jid = wait_for(lambda: [j["id"] for j in (J.read_json(cdir / "index.json") or {}).get("jobs", [])],
                       120, what="the index")[0]
        jdir = cdir / jid
        ck = jdir / "checkpoint.h5"
        wait_for(ck.exists, 600, 0.2, "a first checkpoint")
        m0 = ck.stat().st_mtime_ns
        wait_for(lambda: ck.stat().st_mtime_ns != m0, 300, 0.2, "a second checkpoint")   # mid-run
        assert J.read_status(jdir)["state"] == "running", "the run ended before it could be killed"
        launch = J.read_state(jdir)["launch"]
        os.killpg(ex.pid, signal.SIGKILL)                       # the executor: a crashed node
        for pid in S.session_pids(launch["pid"]) or [launch["pid"]]:
            os.kill(pid, signal.SIGKILL)
        ex.wait(60)
        wait_for(lambda: not S.session_pids(launch["pid"]), 30, 0.1, "the killed run to be gone")
    finally:
        if ex.poll() is None:
            os.killpg(ex.pid, signal.SIGKILL)
    assert J.read_status(jdir)["state"] == "running"
    v = status_json(p, root, capsys)[0]
    assert v["state"] == "failed" and v["resumable"] and v["reason"].startswith("killed"), v
    assert campaign_cli("campaign", "resubmit", p, "--jobs-root", root, "--local") == 0
    v = status_json(p, root, capsys)[0]
    assert v["state"] == "done" and v["attempts"] == 2
    assert h5_equal(ref / "kill9" / jid / "run.h5", jdir / "run.h5") == []
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    rows = list(csv.DictReader(open(cdir / "results" / "summary.csv")))
    assert [r["id"] for r in rows] == [jid]


@pytest.mark.slurm
def test_job_reaching_its_time_limit_resumes_exactly(tmp_path, capsys):
    ensure_slurm()
    # ~100 s of work (3e5 particle-steps/s): past the 1-minute limit whenever the warning comes
    # (Slurm sends --signal up to 60 s off its mark; at strain 4 a faster step once let the job
    # finish before the signal came)
    p = _one_job(tmp_path, "limit", Re_p=0.15, strain_end=8.0)
    ref = tmp_path / "ref"
    _submit_local(p, ref)
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--time", "1",
                        "--signal-minutes", "0.5") == 0
    capsys.readouterr()
    campaign_cli("campaign", "status", p, "--jobs-root", root, "--wait", "--interval", "3", "--timeout", "600")
    v = status_json(p, root, capsys)[0]
    assert v["state"] == "timeout" and v["resumable"], v
    jid = v["id"]
    assert campaign_cli("campaign", "resubmit", p, "--jobs-root", root) == 0
    capsys.readouterr()
    assert campaign_cli("campaign", "status", p, "--jobs-root", root, "--wait", "--interval", "3",
                        "--timeout", "900") == 0
    v = status_json(p, root, capsys)[0]
    assert v["state"] == "done" and v["attempts"] >= 2
    assert h5_equal(ref / "limit" / jid / "run.h5", root / "limit" / jid / "run.h5") == []
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    rows = list(csv.DictReader(open(root / "limit" / "results" / "summary.csv")))
    assert [r["id"] for r in rows] == [jid]
