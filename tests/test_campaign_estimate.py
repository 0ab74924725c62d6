"""`campaign estimate`: the steps it predicts for two stand-in Table II cells (small
couette_suspension jobs, one where the viscous limit sets dt and one where the sound speed does)
against the steps the same jobs take when they run, and the CLI's table, total and bad input."""
import subprocess
import sys

import pytest

from hpc_sphdem.campaign.estimate import estimate_jobs, table
from hpc_sphdem.campaign.matrix import expand
from hpc_sphdem.campaign.spec import load_campaign

CAMPAIGN = """\
campaign: estimate_standins
base:
  scene: couette_suspension
  params: {L_over_R: 8, H_over_R: 6, phi: 0.36, density_ratio: 2.65, seed: 1,
           steady_detect: false, strain_end: STRAIN}
  resolution: {n: 6}
  fluid: {nu: 1.0e-5}
  dem: {E: 1.0e6}
  output: {snapshots: 1, progress_every_s: 0, timeseries_every: 20}
  backend: {threads: 1}
blocks:
  - name: cells
    cases:
      - {params.Re_p: 0.15}
      - {params.Re_p: 4.5, params.strain_end: STRAIN45}
"""


def _campaign(tmp_path, strain=0.3, strain45=1.0):
    path = tmp_path / "c.yaml"
    path.write_text(CAMPAIGN.replace("STRAIN45", str(strain45)).replace("STRAIN", str(strain)))
    return path


def test_estimated_steps_within_10_percent_of_the_steps_taken(tmp_path):
    """`campaign submit --local` prints the estimate's total first, then runs the two jobs; each
    took within 10 % of the steps estimated for it (measured: 399 estimated / 399 taken where the
    viscous limit sets dt; 1668 / 1640 where the sound speed does, run to strain 3)."""
    import h5py

    path = _campaign(tmp_path)
    jobs = expand(load_campaign(path)).jobs
    est = estimate_jobs(jobs)
    assert sorted(e.binding for e in est) == ["sound", "viscous"], [e.binding for e in est]
    root = tmp_path / "jobs"
    r = subprocess.run([sys.executable, "-m", "hpc_sphdem", "campaign", "submit", str(path),
                        "--local", "-j", "1", "--jobs-root", str(root)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout.splitlines()
    first = next(i for i, ln in enumerate(out) if ln.startswith("estimate: total: 2 job(s)"))
    assert first < next(i for i, ln in enumerate(out) if ln.startswith("running 2 job(s) locally"))
    assert f"{sum(e.steps for e in est)} steps" in out[first]
    for e in est:
        with h5py.File(root / "estimate_standins" / e.id / "run.h5", "r") as f:
            assert f["status"].attrs["state"] == "done"
            taken = int(f["status"].attrs["step"])
            assert e.particles == int(f["snapshots"][sorted(f["snapshots"])[0]]["x"].shape[0])
        assert abs(e.steps - taken) <= 0.10 * taken, (e.label, e.binding, e.steps, taken)


def test_cli_table_total_and_rates(tmp_path):
    path = _campaign(tmp_path)
    run = [sys.executable, "-m", "hpc_sphdem", "campaign", "estimate", str(path),
           "--jobs-root", str(tmp_path / "jobs")]
    out = subprocess.run(run + ["--gpu-rate", "1e7"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    total = [ln for ln in lines if ln.startswith("total: 2 job(s)")]
    assert total and "core-hours" in total[0] and "n/a" not in total[0], out.stdout
    # core-hours at the default 6e5 per core-second and GPU-hours at the stated 1e7 per second
    jobs = expand(load_campaign(path)).jobs
    est = estimate_jobs(jobs, gpu_rate=1e7)
    assert est[0].core_hours == pytest.approx(est[0].particle_steps / 6e5 / 3600)
    assert est[0].gpu_hours == pytest.approx(est[0].particle_steps / 1e7 / 3600)
    assert "n/a" in table(estimate_jobs(jobs), 6e5, None).splitlines()[-2]
    assert not (tmp_path / "jobs").exists()  # an estimate writes nothing
    assert lines[-1].startswith("measured: no finished job of this campaign yet"), out.stdout
    bad = subprocess.run(run + ["--cpu-rate", "-3"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--cpu-rate" in bad.stderr and "Traceback" not in bad.stderr


def test_a_scene_that_cannot_be_built_is_a_config_error_naming_its_key():
    """The scenes are built in a child (python -m hpc_sphdem.scenes.cost); its one-line error
    comes back as the campaign's ConfigError, not a traceback."""
    from hpc_sphdem.campaign.estimate import estimate_scenes
    from hpc_sphdem.config import ConfigError, resolve_scene

    ok = resolve_scene({"scene": "couette", "resolution": {"n": 8}})
    bad = resolve_scene({"scene": "couette_suspension", "resolution": {"n": 6},
                         "params": {"phi": 0.6, "L_over_R": 6, "H_over_R": 6}})
    (n, dt, binding, steps), = estimate_scenes([ok])
    assert n > 0 and dt > 0 and steps > 0 and binding in ("force", "sound", "viscous", "dem")
    with pytest.raises(ConfigError, match=r"^params\.phi"):
        estimate_scenes([ok, bad])


def test_measured_rate_from_the_campaigns_finished_jobs():
    """The rate a campaign's own finished jobs ran at: particle-steps over core-seconds of the
    whole path (wall_s_run), only jobs that are done; a run written before wall_s_run existed
    counts only if it ran in one attempt (its wall_s is then the whole run's)."""
    from hpc_sphdem.campaign.estimate import JobEstimate, measured_line, measured_rate

    def job(i, n):
        return JobEstimate(i, i, n, 1e-3, "viscous", 1000, n * 1000.0, 1.0, None, 1.0, None)

    est = [job("a", 5000), job("b", 8000), job("c", 3000), job("d", 4000), job("e", 9000)]
    statuses = {"a": {"state": "done", "step": 60000, "wall_s": 100.0, "wall_s_run": 2000.0},
                "b": {"state": "done", "step": 90000, "wall_s": 3000.0, "attempts": 1},
                "c": {"state": "timeout", "step": 500, "wall_s": 10.0, "wall_s_run": 10.0},
                "d": {"state": "done", "step": 7000, "wall_s": 5.0, "attempts": 3}}
    cores = {"a": 1, "b": 2, "c": 1, "d": 1, "e": 1}
    rate, n = measured_rate(est, statuses, cores)
    assert n == 2
    assert rate == pytest.approx((5000 * 60000 + 8000 * 90000) / (2000.0 * 1 + 3000.0 * 2))
    line = measured_line(est, (rate, n))
    total = sum(e.particle_steps for e in est) / rate / 3600.0
    assert f"{total:.4g} core-hours" in line and "2 finished job(s)" in line
    assert measured_rate(est, {"c": statuses["c"]}, cores) is None
