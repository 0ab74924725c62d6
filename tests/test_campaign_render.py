"""Golden-file tests of the rendered sbatch array scripts (tests/golden/*.sbatch).
Regenerate after an intended template change: UPDATE_GOLDEN=1 pytest tests/test_campaign_render.py"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from hpc_sphdem.campaign.executors import slurm as SL
from hpc_sphdem.campaign.spec import load_campaign, parse_time

GOLDEN = Path(__file__).resolve().parent / "golden"
CAMPAIGNS = Path(__file__).resolve().parents[1] / "campaigns"
FIXED = {"python": "/opt/venv/bin/python", "root": "/opt/hpc_sphdem"}


def spec(campaign, n, res, sub="sub-0001", **kw):
    jobs = Path("/scratch/jobs") / campaign
    return SL.ArraySpec(campaign=campaign, submission=sub, job_ids=[f"{i:012x}" for i in range(n)],
                        resources=res, jobs_dir=jobs, manifest=jobs / "submissions" / sub / "manifest.txt",
                        log_dir=jobs / "logs", **kw)


RES = {"ranks": 1, "threads": 1, "gpus": 0, "nodes": 1, "time": 600, "partition": None, "mem": None}
CASES = {
    "demo-local-cpu": (spec("demo", 6, RES), "local"),
    "demo-local-mpirun": (spec("demo", 2, {**RES, "ranks": 2}, sub="sub-0002"), "local-mpirun"),
    "table2-cluster-cpu": (spec("table2", 24, {**RES, "ranks": 16, "threads": 2, "time": parse_time("24:00:00")},
                                throttle=8, signal_minutes=10), "example-cluster"),
    "table2-cluster-gpu": (spec("table2", 10, {**RES, "ranks": 4, "gpus": 4, "time": parse_time("12:00:00"),
                                               "mem": "64G"}, sub="sub-0003", throttle=4,
                                signal_minutes=15, extra_directives=("--exclusive",)), "example-cluster"),
}


def _profile(name):
    if name == "local-mpirun":
        p = SL.load_profile("local")
        p["launcher"] = "mpirun"
        return p
    return SL.load_profile(name)


@pytest.mark.parametrize("name", sorted(CASES))
def test_rendered_script_matches_golden(name):
    sp, prof = CASES[name]
    text = SL.render(sp, _profile(prof), **FIXED)
    path = GOLDEN / f"{name}.sbatch"
    if os.environ.get("UPDATE_GOLDEN"):
        path.write_text(text)
    assert path.exists(), f"missing golden file {path}; run with UPDATE_GOLDEN=1"
    assert text == path.read_text()
    r = subprocess.run(["bash", "-n"], input=text, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_script_essentials():
    sp, prof = CASES["table2-cluster-gpu"]
    text = SL.render(sp, _profile(prof), **FIXED)
    for line in ("#SBATCH --array=0-9%4", "#SBATCH --time=12:00:00", "#SBATCH --ntasks=4",
                 "#SBATCH --signal=B:USR1@900", "#SBATCH --partition=gpu", "#SBATCH --gpus-per-task=1",
                 "#SBATCH --output=/scratch/jobs/table2/logs/%A_%a.out", "#SBATCH --exclusive",
                 "#SBATCH --mem=64G", "module load gcc/12.2.0", "trap 'forward USR1' USR1",
                 "--resume &"):
        assert line in text, line
    assert "{{" not in text and "}}" not in text


def test_signal_lead_is_clamped_to_half_the_limit():
    assert SL.signal_seconds(5, 60) == 30
    assert SL.signal_seconds(5, 3600) == 300


def test_campaign_files_name_existing_profiles_and_templates():
    for f in CAMPAIGNS.glob("*.yaml"):
        c = load_campaign(f)
        SL.load_profile(c.slurm["profile"])
    for t in ("cpu", "gpu"):
        assert (SL.slurm_dir() / f"{t}.sbatch.tmpl").exists()


def test_unknown_profile_lists_the_available_ones():
    from hpc_sphdem.campaign.errors import CampaignError
    with pytest.raises(CampaignError, match="available: .*local"):
        SL.load_profile("atlantis")


def test_a_warning_before_the_run_starts_ends_as_a_resumable_timeout(tmp_path):
    """The rendered script outside Slurm: a SIGUSR1 that reaches the batch shell while `task
    begin` is still starting Python (here held 3 s by a slow interpreter) must neither kill the
    shell (Slurm FAILED, exit 0:10: the job lost) nor start the run: the attempt ends as a
    resumable timeout, exit 75."""
    import signal
    import sys
    import time

    import yaml

    from hpc_sphdem.campaign import jobs as J
    from test_campaign_support import ROOT, campaign_cli

    p = tmp_path / "early.yaml"
    p.write_text(yaml.safe_dump({"campaign": "early", "base": {"scene": "couette",
                                                               "time": {"max_steps": 5}}}))
    root = tmp_path / "jobs"
    assert campaign_cli("campaign", "expand", p, "--jobs-root", root) == 0
    jid = J.load_index(root, "early")["jobs"][0]["id"]
    slow = tmp_path / "slow-python"
    slow.write_text(f"#!/bin/bash\nsleep 3\nexec {sys.executable} \"$@\"\n")
    slow.chmod(0o755)
    manifest = tmp_path / "manifest.txt"
    manifest.write_text(jid + "\n")
    sp = SL.ArraySpec(campaign="early", submission="sub-0001", job_ids=[jid], resources=RES,
                      jobs_dir=root / "early", manifest=manifest, log_dir=tmp_path / "logs")
    script = tmp_path / "job.sbatch"
    script.write_text(SL.render(sp, _profile("local-mpirun"), python=str(slow), root=ROOT))
    env = dict(os.environ, SLURM_ARRAY_TASK_ID="0", SLURM_ARRAY_JOB_ID="7", SLURM_JOB_ID="7")
    proc = subprocess.Popen(["bash", str(script)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    time.sleep(1.0)
    proc.send_signal(signal.SIGUSR1)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 75, out
    assert "got SIGUSR1 before the run started: not starting it" in out
    st = J.read_state(root / "early" / jid)
    assert st["state"] == "timeout" and st["resumable"], st
    assert not (root / "early" / jid / "run.h5").exists()
