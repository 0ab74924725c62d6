"""The campaign on the real single-node Slurm (slurmctld + slurmd + munge on localhost), with the
fake solver (tests/test_campaign_support.py), so that arrays, the manifest, the USR1 warning
signal, time limits, SIGKILL detection, resubmission and aggregation are tested on their own.
The same flows with the real solver are in test_campaign_e2e.py."""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest
import yaml

from hpc_sphdem.campaign import jobs as J
from hpc_sphdem.campaign.figures import FIGURES
from test_campaign_support import (FAKE, PY, campaign_cli, ensure_slurm, h5_equal,
                                   status_json, wait_for, write_profile)

CONVERGENCE = FIGURES[0][0]  # fig14_convergence.png

pytestmark = pytest.mark.slurm


@pytest.fixture
def slurm(tmp_path, monkeypatch):
    ensure_slurm()
    monkeypatch.setenv("FAKE_STEP_S", "0.02")          # sbatch exports the environment
    monkeypatch.setenv("HPC_SPHDEM_RUN_COMMAND", f"{PY} {FAKE} run")   # for --local references
    return write_profile(tmp_path)


def _yaml(tmp_path, doc, name="c.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def _wait_done(p, root, capsys, timeout=240):
    capsys.readouterr()
    rc = campaign_cli("campaign", "status", p, "--jobs-root", root, "--wait", "--interval", "1",
                      "--timeout", str(timeout))
    return rc, status_json(p, root, capsys)


SUSPENSIONS = {
    "campaign": "fakesusp",
    "base": {"scene": "couette_suspension", "time": {"max_steps": 20}, "params": {"shape": {"type": "disk"}}},
    "blocks": [
        {"name": "disks", "axes": {"params.phi": [0.14, 0.25, 0.36], "params.Re_p": [0.15, 0.45]},
         "set": {"params.density_ratio": 2.65}},
        {"name": "heavy", "cases": [{"params.phi": 0.36, "params.Re_p": 0.45, "params.density_ratio": 10,
                                     "resources": {"ranks": 2}}]},
        {"name": "shapes", "set": {"params.phi": 0.36, "params.Re_p": 0.45, "params.density_ratio": 2.65},
         "cases": [{"params.shape.type": "ellipse", "params.shape.AR": 0.66},
                   {"params.shape.type": "sunflower", "params.shape.CV": 0.84}]},
    ],
    "resources": {"ranks": 1, "time": 5},
}


def test_campaign_through_slurm_arrays_then_aggregate(tmp_path, slurm, monkeypatch, capsys):
    p = _yaml(tmp_path, SUSPENSIONS)
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--profile", slurm) == 0
    out = capsys.readouterr().out
    assert out.count("submitted") == 2 and "array" in out         # 1-rank and 2-rank arrays
    # a second submit while they are queued or running submits nothing
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--profile", slurm) == 0
    assert "nothing to submit" in capsys.readouterr().out
    rc, views = _wait_done(p, root, capsys)
    assert rc == 0 and [v["state"] for v in views] == ["done"] * 9, views
    assert all(v["where"] and "_" in v["where"] for v in views)     # Slurm array task ids
    cdir = root / "fakesusp"
    subs = sorted((cdir / "submissions").iterdir())
    assert [s.name for s in subs] == ["sub-0001", "sub-0002"]
    manifest = (subs[0] / "manifest.txt").read_text().split()
    assert manifest == [v["id"] for v in views if v["id"] in manifest] and len(manifest) == 8
    assert "#SBATCH --array=0-7%2" in (subs[0] / "job.sbatch").read_text()
    assert len(list((cdir / "logs").glob("*_*.out"))) == 9
    capsys.readouterr()
    assert campaign_cli("aggregate-results", p, "--jobs-root", root) == 0
    out = capsys.readouterr().out
    assert "9 finished job(s)" in out
    # every figure but the convergence one (this campaign varies neither resolution nor cell)
    assert all(CONVERGENCE in line for line in out.splitlines() if "not written" in line)
    res = cdir / "results"
    for fname, _, _ in FIGURES[1:]:
        assert (res / fname).stat().st_size > 5000, fname
    html = (res / "index.html").read_text()
    assert all(f"src='{f}'" in html for f, _, _ in FIGURES[1:])
    rows = (res / "summary.csv").read_text().splitlines()
    assert len(rows) == 10 and len({r.split(",")[0] for r in rows[1:]}) == 9


def test_usr1_before_the_limit_gives_timeout_and_resubmit_resumes_exactly(tmp_path, slurm, monkeypatch, capsys):
    doc = {"campaign": "sig", "base": {"scene": "couette", "resolution": {"n": 8}, "time": {"max_steps": 60}},
           "cases": [{"params.U": 1e-5}]}
    p = _yaml(tmp_path, doc)
    ref_root, root = tmp_path / "ref", tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", ref_root, "--local", "--launcher", "none") == 0
    monkeypatch.setenv("FAKE_STEP_S", "0.2")
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--profile", slurm) == 0
    cdir = root / "sig"
    jid = J.load_index(root, "sig")["jobs"][0]["id"]
    wait_for(lambda: (J.read_status(cdir / jid) or {}).get("step", 0) >= 7, 120, 0.2, "the run to progress")
    sid = J.read_state(cdir / jid)["slurm_job_id"]
    # what Slurm does at --signal=B:USR1@T: signal the batch shell only; the script forwards it
    subprocess.run(["scancel", "--batch", "--signal=USR1", sid], check=True)
    rc, views = _wait_done(p, root, capsys, 120)
    assert views[0]["state"] == "timeout" and views[0]["resumable"], views
    assert "SIGUSR1" in views[0]["reason"]
    log = Path(J.read_state(cdir / jid)["launch"]["log"]).read_text()
    assert "got SIGUSR1: forwarding to the run" in log
    monkeypatch.setenv("FAKE_STEP_S", "0.02")
    assert campaign_cli("campaign", "resubmit", p, "--jobs-root", root, "--profile", slurm) == 0
    rc, views = _wait_done(p, root, capsys, 120)
    assert rc == 0 and views[0]["state"] == "done" and views[0]["attempts"] == 2
    assert h5_equal(ref_root / "sig" / jid / "run.h5", cdir / jid / "run.h5") == []


def _solver_pids(jdir: Path) -> list[int]:
    """The solver processes of a job (not srun, not the batch shell), by their command line."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if cmd and Path(cmd[0].decode(errors="replace")).name.startswith("python") \
                and FAKE.encode() in cmd and f"{jdir}/scene.yaml".encode() in cmd:
            out.append(int(d.name))
    return out


@pytest.mark.parametrize("victim", ["run", "run+batch"])
def test_sigkill_under_slurm_is_detected_and_resumed(tmp_path, slurm, monkeypatch, capsys, victim):
    doc = {"campaign": "sk", "base": {"scene": "couette", "resolution": {"n": 8}, "time": {"max_steps": 60}},
           "cases": [{"params.U": 2e-5}]}
    p = _yaml(tmp_path, doc)
    ref_root, root = tmp_path / "ref", tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", ref_root, "--local", "--launcher", "none") == 0
    monkeypatch.setenv("FAKE_STEP_S", "0.2")
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--profile", slurm) == 0
    cdir = root / "sk"
    jid = J.load_index(root, "sk")["jobs"][0]["id"]
    wait_for(lambda: (J.read_status(cdir / jid) or {}).get("step", 0) >= 12, 120, 0.2, "the run to progress")
    # (`scancel --signal=KILL` is a cancellation: Slurm sends SIGTERM first and the run would
    # checkpoint; a real SIGKILL - OOM killer, crash - reaches the solver process itself.)
    st = J.read_state(cdir / jid)
    pids = _solver_pids(cdir / jid)
    assert pids
    if victim == "run+batch":  # solver and batch shell die at once: nobody records an outcome
        pids.append(st["launch"]["pid"])
    for pid in pids:           # "run": only the solver; srun and the batch script record it
        os.kill(pid, signal.SIGKILL)
    rc, views = _wait_done(p, root, capsys, 120)
    assert views[0]["state"] == "failed" and views[0]["resumable"], views
    assert views[0]["reason"].startswith("killed"), views
    assert J.read_status(cdir / jid)["state"] == "running"          # the run said nothing
    monkeypatch.setenv("FAKE_STEP_S", "0.02")
    assert campaign_cli("campaign", "resubmit", p, "--jobs-root", root, "--profile", slurm) == 0
    rc, views = _wait_done(p, root, capsys, 120)
    assert rc == 0 and views[0]["attempts"] == 2
    assert h5_equal(ref_root / "sk" / jid / "run.h5", cdir / jid / "run.h5") == []


@pytest.mark.slow
def test_job_reaching_its_time_limit_resumes_exactly(tmp_path, slurm, monkeypatch, capsys):
    """A 1-minute limit with the warning 30 s before it; the job needs ~100 s."""
    doc = {"campaign": "tl", "base": {"scene": "couette", "resolution": {"n": 8}, "time": {"max_steps": 100}},
           "cases": [{"params.U": 3e-5}]}
    p = _yaml(tmp_path, doc)
    ref_root, root = tmp_path / "ref", tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", ref_root, "--local", "--launcher", "none") == 0
    monkeypatch.setenv("FAKE_STEP_S", "1.0")
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--profile", slurm,
                        "--time", "1", "--signal-minutes", "0.5") == 0
    rc, views = _wait_done(p, root, capsys, 240)
    assert views[0]["state"] == "timeout" and views[0]["resumable"], views
    jid = views[0]["id"]
    assert 0 < (J.read_status(root / "tl" / jid) or {})["step"] < 100
    monkeypatch.setenv("FAKE_STEP_S", "0.02")
    assert campaign_cli("campaign", "resubmit", p, "--jobs-root", root, "--profile", slurm) == 0
    rc, views = _wait_done(p, root, capsys, 120)
    assert rc == 0 and views[0]["state"] == "done"
    assert h5_equal(ref_root / "tl" / jid / "run.h5", root / "tl" / jid / "run.h5") == []


def test_sbatch_failure_leaves_jobs_pending(tmp_path, slurm, capsys):
    doc = {"campaign": "bad", "base": {"scene": "couette", "resolution": {"n": 8}},
           "cases": [{"params.U": 1e-5}], "resources": {"partition": "nosuchpartition"}}
    p = _yaml(tmp_path, doc)
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--profile", slurm) == 2
    assert "sbatch failed" in capsys.readouterr().err
    assert [v["state"] for v in status_json(p, root, capsys)] == ["pending"]


def test_dry_run_prints_and_writes_nothing(tmp_path, capsys):
    doc = {"campaign": "dry", "base": {"scene": "couette", "resolution": {"n": 8}},
           "axes": {"params.U": [1e-5, 2e-5]}, "slurm": {"throttle": 3}}
    p = _yaml(tmp_path, doc)
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "submit", p, "--jobs-root", root, "--dry-run") == 0
    out = capsys.readouterr().out
    assert "#SBATCH --array=0-1%3" in out and "would submit 2 job(s)" in out
    assert not root.exists()
