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
