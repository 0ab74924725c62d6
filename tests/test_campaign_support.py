"""Shared helpers of the campaign tests (imported by the other tests/test_campaign_*.py) and a
contract-conforming *fake solver*, so that the campaign machinery (Slurm arrays, signals,
resume, state detection, aggregation) is tested independently of the real one.

Fake solver, run as ``python tests/test_campaign_support.py run SCENE --out DIR [--resume]``:
deterministic results that depend only on the scene and the number of completed steps; writes
status.json every step, checkpoint.h5 every 5 steps, run.h5 (contract layout) at the end;
SIGUSR1/SIGTERM -> checkpoint, state timeout, exit 75; --resume continues bit-exactly.
Steps: ``time.max_steps`` (default 30); seconds per step: $FAKE_STEP_S (default 0.05).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
FAKE = str(Path(__file__).resolve())
QUANTITIES = ("mu_r_wall", "mu_r_bulk", "stress_fluid", "stress_hydro", "stress_contact",
              "stress_reynolds_grain", "stress_reynolds_fluid", "omega_star")


# ------------------------------------------------------------------------------------ fake solver
def _rank() -> int:
    for k in ("OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID"):
        if os.environ.get(k, "").isdigit():
            return int(os.environ[k])
    return 0


def _atomic_json(path: Path, obj: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj))
    os.replace(tmp, path)


def _values(scene: dict, step: int) -> dict:
    """Deterministic 'measurements' of step ``step``."""
    p = scene.get("params") or {}
    phi = float(p.get("phi", 0.25))
    re = float(p.get("Re_p", 0.15))
    rho = float(p.get("density_ratio", 2.65))
    seed = int(hashlib.sha256(json.dumps(scene, sort_keys=True).encode()).hexdigest()[:8], 16)
    w = math.sin(0.7 * step + seed % 1000) * 0.05
    mu = 1 + 2.5 * phi + 8 * phi ** 2 * (1 + re) * (1 + 0.02 * rho)
    return {"mu_r_wall": mu + w, "mu_r_bulk": 0.93 * mu + w, "stress_fluid": 1.0 + 0.01 * w,
            "stress_hydro": 0.6 * (mu - 1) + w, "stress_contact": 0.3 * (mu - 1) + 0.5 * w,
            "stress_reynolds_grain": 0.07 * (mu - 1) * rho / 2.65, "stress_reynolds_fluid": 0.03 * (mu - 1),
            "omega_star": -0.5 * (1 - phi) + 0.01 * w}


def _write_run(out: Path, scene: dict, rows: dict) -> None:
    import h5py
    p = scene.get("params") or {}
    shape = p.get("shape") or {}
    tmp = out / ".run.h5.tmp"
    with h5py.File(tmp, "w") as f:
        f.attrs["hash"] = "fake"
        f.attrs["scene"] = scene.get("scene", "?")
        f.create_group("config").attrs["yaml"] = yaml.safe_dump(scene)
        ts = f.create_group("timeseries")
        for k, v in rows.items():
            ts.create_dataset(k, data=np.asarray(v, dtype=float))
        d = f.create_group("diagnostics")
        s = d.create_group("summary")
        n = len(rows["t"])
        for q in QUANTITIES:
            x = np.asarray(rows[q][n // 2:])
            s.attrs[f"{q}_mean"] = float(x.mean())
            s.attrs[f"{q}_sem"] = float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else 0.0
        phi = float(p.get("phi", 0.25))
        s.attrs.update({"phi_nominal": phi, "phi_realised": 0.986 * phi,
                        "Re_p": float(p.get("Re_p", 0.15)),
                        "density_ratio": float(p.get("density_ratio", 2.65)),
                        "Ba": 0.986 * phi / (1 - 0.986 * phi) * float(p.get("density_ratio", 2.65))
                        * float(p.get("Re_p", 0.15)),
                        "gamma_dot": 100.0 * float(p.get("Re_p", 0.15)),
                        "shape": str(shape.get("type", "disk")), "AR": float(shape.get("AR", 1.0)),
                        "CV": float(shape.get("CV", 1.0)), "end_reason": "t_end"})
        z = (np.arange(250) + 0.5) / 250
        pr = d.create_group("profiles")
        pr["z"] = z
        pr["phi"] = phi * (1 - np.exp(-z * 40)) * (1 - np.exp(-(1 - z) * 40)) + 0.1 * np.exp(-((z - 0.02) / 0.01) ** 2)
        pr["u_fluid"] = z + 0.03 * np.sin(2 * np.pi * z)
        pr["u_grain"] = z + 0.025 * np.sin(2 * np.pi * z)
        th = np.arange(0, 180, 5.0) + 2.5
        pa = d.create_group("pair")
        pa["theta_deg"] = th
        pa["g"] = 1 + phi * np.sin(np.radians(2 * th)) ** 2 + 0.2 * (th > 90)
    os.replace(tmp, out / "run.h5")


def fake_solver(argv: list[str]) -> int:
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("cmd")
    ap.add_argument("scene")
    ap.add_argument("--out", required=True)
    ap.add_argument("--resume", action="store_true")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rank = _rank()
    scene = yaml.safe_load(Path(a.scene).read_text())
    steps = int((scene.get("time") or {}).get("max_steps") or 30)
    step_s = float(os.environ.get("FAKE_STEP_S", "0.05"))
    fail_at = (scene.get("meta") or {}).get("fake_fail_at")
    stop = {"sig": None}

    def handler(signum, frame):
        stop["sig"] = signum
    signal.signal(signal.SIGUSR1, handler)
    signal.signal(signal.SIGTERM, handler)
    status_path, ck = out / "status.json", out / "checkpoint.json"
    if a.resume:
        try:
            st = json.loads(status_path.read_text())
        except (OSError, ValueError):
            st = {}
        if st.get("state") == "done":
            return 0
    step, rows = 0, {k: [] for k in ("t", "step", *QUANTITIES)}
    if a.resume and ck.exists():
        saved = json.loads(ck.read_text())
        step, rows = saved["step"], saved["rows"]
    t0 = time.time()

    def status(state, reason=None):
        if rank == 0:
            _atomic_json(status_path, {"state": state, "reason": reason, "step": step,
                                       "t": step * 0.01, "wall_s": time.time() - t0})

    def checkpoint():
        if rank == 0:
            _atomic_json(ck, {"step": step, "rows": rows})
    status("running")
    while step < steps:
        if stop["sig"] is not None:
            checkpoint()
            status("timeout", f"signal {signal.Signals(stop['sig']).name}; checkpoint at step {step}")
            return 75
        if fail_at is not None and step == int(fail_at):
            status("failed", f"guard: density error at step {step}")
            return 3
        time.sleep(step_s)
        v = _values(scene, step)
        step += 1
        rows["t"].append(step * 0.01)
        rows["step"].append(step)
        for k in QUANTITIES:
            rows[k].append(v[k])
        if step % 5 == 0:
            checkpoint()
        status("running")
    if rank == 0:
        _write_run(out, scene, rows)
        checkpoint()
    status("done")
    return 0


# ------------------------------------------------------------------------------------ slurm + tools
def slurm_up() -> bool:
    if shutil.which("scontrol") is None:
        return False
    try:
        r = subprocess.run(["scontrol", "ping"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return "UP" in r.stdout


_STARTED = []


def ensure_slurm() -> None:
    """Start the local Slurm (scripts/slurm_start.sh, idempotent) if it is not up; skip if we
    cannot (not root, not installed)."""
    if slurm_up():
        return
    if os.geteuid() != 0 or shutil.which("slurmctld") is None and not Path("/usr/sbin/slurmctld").exists():
        pytest.skip("no local Slurm (needs root and the slurm packages)")
    script = ROOT / "scripts" / "slurm_start.sh"
    if not script.exists():
        script = Path("/work/shared/recipes/slurm_start.sh")
    r = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=120)
    if r.returncode != 0 or not slurm_up():
        pytest.skip(f"could not start the local Slurm: {r.stderr.strip()[-300:]}")
    _STARTED.append(script)


def write_profile(tmp: Path, fake: bool = True, **over) -> Path:
    """A copy of slurm/profiles/local.yaml whose run command is the fake solver (or the real)."""
    prof = yaml.safe_load((ROOT / "slurm" / "profiles" / "local.yaml").read_text())
    if fake:
        prof["run_command"] = f"{PY} {FAKE} run"
    prof.update(over)
    path = tmp / ("profile-fake.yaml" if fake else "profile.yaml")
    path.write_text(yaml.safe_dump(prof))
    return path


def campaign_cli(*args: str) -> int:
    from hpc_sphdem.campaign.cli import main
    return main([str(a) for a in args])


def status_json(camp: Path, root: Path, capsys) -> list[dict]:
    capsys.readouterr()
    rc = campaign_cli("campaign", "status", camp, "--jobs-root", root, "--json")
    assert rc == 0
    return json.loads(capsys.readouterr().out)


def wait_for(pred, timeout: float, interval: float = 0.5, what: str = "condition"):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = pred()
        if v:
            return v
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def real_solver_ready() -> str | None:
    """None when `hpc-sphdem run` with couette_suspension exists, else why not."""
    try:
        from hpc_sphdem.scenes import SCENES
    except Exception as e:  # pragma: no cover
        return f"hpc_sphdem.scenes not importable ({e})"
    if "couette_suspension" not in SCENES:
        return "the solver has no couette_suspension scene yet"
    try:
        import hpc_sphdem.simulation  # noqa: F401
    except Exception as e:
        return f"hpc_sphdem.simulation not importable yet ({type(e).__name__}: {e})"
    return None


def h5_equal(a: Path, b: Path) -> list[str]:
    """Differences between two run.h5 files in timeseries and diagnostics (empty: identical)."""
    import h5py
    diffs = []
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        def visit(name, obj):
            if not (name.startswith("timeseries") or name.startswith("diagnostics")):
                return
            other = fb.get(name)
            if other is None:
                diffs.append(f"{name}: missing")
                return
            if isinstance(obj, h5py.Dataset):
                x, y = obj[...], other[...]
                if x.shape != y.shape or not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                    diffs.append(f"{name}: differs")
            for k, v in obj.attrs.items():
                w = other.attrs.get(k)
                if w is None or not np.array_equal(np.asarray(v), np.asarray(w),
                                                   equal_nan=np.asarray(v).dtype.kind == "f"):
                    diffs.append(f"{name}@{k}: {v!r} != {w!r}")
        fa.visititems(visit)
    return diffs


# ------------------------------------------------------------------------ tests of the fake itself
def test_fake_solver_resume_is_exact(tmp_path):
    scene = {"scene": "couette_suspension", "params": {"phi": 0.3}, "time": {"max_steps": 12}}
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    env = dict(os.environ, FAKE_STEP_S="0.01")
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert subprocess.run([PY, FAKE, "run", tmp_path / "scene.yaml", "--out", ref], env=env).returncode == 0
    p = subprocess.Popen([PY, FAKE, "run", tmp_path / "scene.yaml", "--out", cut], env=dict(env, FAKE_STEP_S="0.2"))
    wait_for(lambda: (cut / "checkpoint.json").exists(), 30, 0.05, "a checkpoint")
    p.send_signal(signal.SIGUSR1)
    assert p.wait(30) == 75
    assert json.loads((cut / "status.json").read_text())["state"] == "timeout"
    assert subprocess.run([PY, FAKE, "run", tmp_path / "scene.yaml", "--out", cut, "--resume"], env=env).returncode == 0
    assert h5_equal(ref / "run.h5", cut / "run.h5") == []


if __name__ == "__main__":
    raise SystemExit(fake_solver(sys.argv[1:]))
