"""One rank and N ranks compute the same run: the real CLI relaunched under ``mpirun -n 2`` and
``-n 3`` (oversubscribed, one numba thread per rank) for 200 steps of Couette, Poiseuille, a free
disk in shear and a box of colliding grains that drift across slab boundaries and the periodic
seam, compared with the 1-rank run; SlabDomain's migration, rebalancing and halos unit-tested
under mpirun; a failure on one rank takes the job down; checkpoint/resume is exact.

Differences between rank counts come only from the summation order (the cell grid of a rank
starts at its own leftmost particle): measured <= 5e-12 relative after 200 steps."""
from __future__ import annotations

import json
import os
import shutil
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest
from conftest import ROOT, run_cli

from hpc_sphdem.io.hdf5 import read_snapshot

pytestmark = pytest.mark.mpi

ENV = {"NUMBA_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}
TOL = 1e-10
FLOAT_FIELDS = ("x", "y", "vx", "vy", "rho", "p")
INT_FIELDS = ("kind", "body", "gid")

# 200 steps each; snapshots on a schedule that puts several of them inside the 200 steps
SCENES = {
    "couette": ["resolution.n=20", "time.t_end=0.2", "output.snapshots=100"],
    "poiseuille": ["resolution.n=20", "time.t_end=0.2", "output.snapshots=100"],
    "shear_disk": ["resolution.n=8", "params.H_over_D=4", "params.L_over_H=1", "time.t_end=0.01",
                   "output.snapshots=20"],
    # grain 0 starts right of the seam and drifts across it; on 2 ranks grain 1 sits on the slab
    # boundary, on 3 ranks grains 0 and 2 do; grains 1 and 2 collide from step ~70
    "periodic_box": ["params.seed=2", "params.x_offset_over_W=-0.26875", "params.drift=-0.02",
                     "time.t_end=0.004", "output.snapshots=20", "output.timeseries_every=5"],
}
COMMON_SETS = ["time.max_steps=200", "output.progress_every_s=0"]
PROVENANCE = {"version", "git_commit", "host", "ranks", "backend", "slurm_job_id",
              "slurm_array_job_id", "slurm_array_task_id", "provenance_ranks_last"}


def run(scene, out, ranks=1, sets=(), resume=False, timeout=300):
    yml = os.path.join(os.path.dirname(str(out)), f"{scene}.yaml")
    with open(yml, "w") as fh:
        fh.write(f"scene: {scene}\n")
    args = ["run", yml, "--out", str(out)]
    for s in list(SCENES[scene]) + COMMON_SETS + list(sets):
        args += ["--set", s]
    if resume:
        args.append("--resume")
    r = run_cli(args, env=ENV, ranks=ranks if ranks > 1 else None, timeout=timeout)
    assert r.returncode == 0, f"{scene} on {ranks} ranks: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return out


def _rel(a, b):
    den = max(float(np.abs(a).max(initial=0.0)), float(np.abs(b).max(initial=0.0)))
    return float(np.abs(a - b).max(initial=0.0)) / den if den > 0 else 0.0


def checkpoint_state(out):
    with h5py.File(os.path.join(out, "checkpoint.h5"), "r") as f:
        pg = f["particles"]
        order = np.argsort(pg["gid"][...], kind="stable")
        state = {k: pg[k][...][order] for k in pg}
        meta = dict(f.attrs)
        rep = {k: f["replicated"][k][...] for k in f["replicated"]}
        counts = f["rank_counts"][...]
    return state, meta, rep, counts


def _scale(family):
    return max(float(np.abs(v).max(initial=0.0)) for v in family)


def _ts_family(ts, k):
    """The columns a timeseries column is measured against: its own, or all wall forces/stresses
    (tau_wall of a Poiseuille flow is the difference of two equal wall stresses: pure round-off)."""
    if k.startswith(("wall_f", "tau_")):
        return [ts[c][...] for c in ts if c.startswith(("wall_f", "tau_"))]
    if k.startswith("momentum_"):
        return [ts["momentum_max_particle"][...]]
    if k.startswith("grain") and k[-2:] in ("_x", "_y", "vx", "vy"):
        # a grain's vector quantity: both components (grain_vy is 1e-20 for a disk at mid-gap)
        stem = k[:-1]
        return [np.hypot(ts[stem + "x"][...], ts[stem + "y"][...])]
    return [ts[k][...]]


def compare_runs(a, b, tol=TOL, exact=False):
    """Snapshots (after the gid sort), timeseries and the final checkpoint of two run folders.

    A difference is relative to the scale of its quantity: a velocity component to the largest
    speed of its snapshot, the pressure to the largest |p| of the run, a wall force to the
    largest wall force/stress column, any other column or field to its own largest value."""
    worst = {}
    ra, rb = os.path.join(a, "run.h5"), os.path.join(b, "run.h5")
    with h5py.File(ra, "r") as fa, h5py.File(rb, "r") as fb:
        na, nb = sorted(fa["snapshots"]), sorted(fb["snapshots"])
        assert na == nb and len(na) >= 3
        ta, tb = fa["timeseries"], fb["timeseries"]
        assert sorted(ta) == sorted(tb)
        assert ta["step"][-1] == 200 and len(ta["step"]) == len(tb["step"])
        for k in ta:
            x, y = ta[k][...], tb[k][...]
            assert x.shape == y.shape, k
            if exact:
                assert np.array_equal(x, y), f"timeseries {k}"
            else:
                den = _scale(_ts_family(ta, k))
                worst["ts:" + k] = float(np.abs(x - y).max(initial=0.0)) / den if den > 0 else 0.0
        p_scale = _scale(fa["snapshots"][n]["p"][...] for n in na)
    for i in range(len(na)):
        sa, sb = read_snapshot(ra, i), read_snapshot(rb, i)
        assert sa["step"] == sb["step"]
        for k in INT_FIELDS:
            assert np.array_equal(sa[k], sb[k]), (i, k)
        speed = _scale([np.hypot(sa["vx"], sa["vy"])])
        for k in FLOAT_FIELDS:
            if exact:
                assert np.array_equal(sa[k], sb[k]), (i, k)
                continue
            den = {"vx": speed, "vy": speed, "p": p_scale}.get(k) or _scale([sa[k]])
            worst[f"snap{i}:{k}"] = float(np.abs(sa[k] - sb[k]).max()) / den if den > 0 else 0.0
    ca, ma, repa, _ = checkpoint_state(a)
    cb, mb, repb, _ = checkpoint_state(b)
    assert ma["step"] == mb["step"] == 200
    assert np.array_equal(ca["gid"], cb["gid"])
    speed = _scale([np.hypot(ca["vx"], ca["vy"])])
    for k in ca:
        if exact:
            assert np.array_equal(ca[k], cb[k]), f"checkpoint {k}"
        elif ca[k].dtype.kind == "f":
            den = speed if k in ("vx", "vy") else _scale([ca[k]])
            worst["ckpt:" + k] = float(np.abs(ca[k] - cb[k]).max()) / den if den > 0 else 0.0
        else:
            assert np.array_equal(ca[k], cb[k]), f"checkpoint {k}"
    for k in repa:
        if k in ("bounds", "grain_hist_keys"):
            continue  # slab bounds differ by design; the contact keys are compared exactly below
        if exact:
            assert np.array_equal(repa[k], repb[k]), k
            continue
        x, y = repa[k], repb[k]
        den = _scale([x])
        if k in ("grain_vel", "grain_acc"):
            # a steadily moving grain has an acceleration of round-off size: measure it against
            # the one that would build its speed over the run
            den = max(den, _scale([repa["grain_vel"]]) / ma["t"] if k == "grain_acc" else 0.0)
        if k == "grain_alpha":
            den = max(den, _scale([repa["grain_omega"]]) / ma["t"])
        worst["grains:" + k] = float(np.abs(x - y).max(initial=0.0)) / den if den > 0 else 0.0
    if "grain_hist_keys" in repa:
        assert np.array_equal(repa["grain_hist_keys"], repb["grain_hist_keys"])
    if not exact:
        bad = {k: v for k, v in worst.items() if v > tol}
        assert not bad, f"relative differences above {tol}: {bad}"
    return max(worst.values(), default=0.0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(scene, ranks) -> run folder, each run made once, when a test first asks for it."""
    base = tmp_path_factory.mktemp("mpi")
    cache = {}

    def get(scene, ranks):
        key = (scene, ranks)
        if key not in cache:
            cache[key] = run(scene, base / f"{scene}-{ranks}", ranks)
        return str(cache[key])
    return get


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_two_ranks_match_one(runs, scene):
    compare_runs(runs(scene, 1), runs(scene, 2))


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_three_ranks_match_one(runs, scene):
    compare_runs(runs(scene, 1), runs(scene, 3))


def _grain_ranks(out):
    """For each grain, the set of ranks that own some of its particles (final checkpoint)."""
    with h5py.File(os.path.join(out, "checkpoint.h5"), "r") as f:
        counts = f["rank_counts"][...]
        kind = f["particles/kind"][...]
        body = f["particles/body"][...]
    rank_of = np.repeat(np.arange(len(counts)), counts)
    g = kind == 2
    return {int(b): set(rank_of[g & (body == b)].tolist()) for b in np.unique(body[g])}


def test_grains_cut_by_slab_boundaries_and_the_seam(runs):
    one, two = runs("periodic_box", 1), runs("periodic_box", 2)
    split = _grain_ranks(two)
    assert any(len(r) == 2 for r in split.values()), split  # a grain owned by two ranks at once
    with h5py.File(os.path.join(one, "run.h5"), "r") as f:
        ts = f["timeseries"]
        gx = ts["grain_x"][...]
        W = f["info"].attrs["W"]
        contact = ts["contact_force_max"][...]
        mom = np.stack([ts["momentum_x"][...], ts["momentum_y"][...]], 1)
        pmax = ts["momentum_max_particle"][...].max()
    assert gx[0] < 0.1 * W and gx[-1] > 0.9 * W  # grain 0's centroid crossed the seam
    assert contact.max() > 0  # grains collided
    # the momentum columns of the timeseries (reduced over the ranks) are conserved too
    with h5py.File(os.path.join(two, "run.h5"), "r") as f:
        mom2 = np.stack([f["timeseries/momentum_x"][...], f["timeseries/momentum_y"][...]], 1)
    for m in (mom, mom2):
        assert np.abs(m - m[0]).max() < 1e-10 * pmax


def _walk(f):
    items = {}

    def visit(name, obj):
        kind = "dataset" if isinstance(obj, h5py.Dataset) else "group"
        items[name] = (kind, obj.shape if kind == "dataset" else None,
                       str(obj.dtype) if kind == "dataset" else None,
                       {k: v for k, v in obj.attrs.items()})
    f.visititems(visit)
    items["/"] = ("group", None, None, {k: v for k, v in f.attrs.items() if k not in PROVENANCE})
    return items


@pytest.mark.parametrize("scene", ["couette", "periodic_box"])
def test_hdf5_layout_does_not_depend_on_the_rank_count(runs, scene):
    a, b = runs(scene, 1), runs(scene, 2)
    with h5py.File(os.path.join(a, "run.h5"), "r") as fa, h5py.File(os.path.join(b, "run.h5"), "r") as fb:
        ia, ib = _walk(fa), _walk(fb)
        assert sorted(ia) == sorted(ib)
        for name in ia:
            ka, sa, da, attrs_a = ia[name]
            kb, sb, db, attrs_b = ib[name]
            assert (ka, sa, da) == (kb, sb, db), name
            assert sorted(attrs_a) == sorted(attrs_b), name
            for k in attrs_a:
                va, vb = attrs_a[k], attrs_b[k]
                if k in ("sha256", "sha256_slices", "slice_rows"):
                    continue  # checksums of each rank's slice: per layout by design (io/hdf5.py)
                if isinstance(va, (float, np.floating)):
                    assert va == pytest.approx(vb, rel=TOL, abs=1e-300), (name, k)
                else:
                    assert np.array_equal(va, vb), (name, k, va, vb)
        # every dataset's values, after the gid sort for the particle arrays
        for name, (kind, *_rest) in ia.items():
            if kind != "dataset":
                continue
            x, y = fa[name][...], fb[name][...]
            if name.startswith("snapshots/"):
                grp = name.rsplit("/", 1)[0]
                x = x[np.argsort(fa[grp + "/gid"][...], kind="stable")]
                y = y[np.argsort(fb[grp + "/gid"][...], kind="stable")]
            if x.dtype.kind == "f":
                assert _rel(x, y) <= TOL, name
            else:
                assert np.array_equal(x, y), name
        assert fa.attrs["ranks"] == 1 and fb.attrs["ranks"] == 2


# -- SlabDomain under mpirun ---------------------------------------------------------------------
def test_slab_migration_rebalance_and_halos_under_mpirun():
    import subprocess

    script = os.path.join(ROOT, "tests", "mpi_slabs_check.py")
    env = dict(os.environ, **ENV)
    t0 = time.time()
    r = subprocess.run(["mpirun", "-n", "3", "--oversubscribe", sys.executable, script],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    # ranks share one pipe: their lines may interleave, so look for the tokens, not lines
    import re

    assert sorted(re.findall(r"SLABS-OK \d", r.stdout)) == [f"SLABS-OK {i}" for i in range(3)], r.stdout
    assert time.time() - t0 < 120


# -- a failure on one rank -----------------------------------------------------------------------
def test_one_rank_failing_takes_the_job_down(tmp_path):
    import subprocess

    prog = tmp_path / "fail_on_rank1.py"
    prog.write_text(textwrap.dedent("""
        import sys
        from mpi4py import MPI
        from hpc_sphdem import cli, solver

        _advance = solver.Solver.advance

        def advance(self):
            # rank 1 fails mid-run; rank 0 is then waiting in the next halo exchange
            if MPI.COMM_WORLD.Get_rank() == 1 and self.step == 20:
                raise RuntimeError("injected failure on rank 1")
            return _advance(self)

        solver.Solver.advance = advance
        sys.exit(cli.main(sys.argv[1:]))
    """))
    (tmp_path / "c.yaml").write_text("scene: couette\n")
    out = tmp_path / "out"
    env = dict(os.environ, **ENV)
    t0 = time.time()
    r = subprocess.run(["mpirun", "-n", "2", "--oversubscribe", sys.executable, str(prog), "run",
                        str(tmp_path / "c.yaml"), "--out", str(out), "--set", "resolution.n=20",
                        "--set", "output.progress_every_s=0"],
                       env=env, capture_output=True, text=True, timeout=90, cwd=tmp_path)
    wall = time.time() - t0
    assert r.returncode != 0, r.stdout + r.stderr
    assert wall < 60, wall
    assert "[rank 1] ERROR RuntimeError: injected failure on rank 1" in r.stderr
    assert "Traceback" not in r.stderr
    st = json.loads((out / "status.json").read_text())
    assert st["state"] == "failed" and st["reason"].startswith("rank 1: RuntimeError"), st


# -- checkpoint / resume -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def resumed(runs, tmp_path_factory):
    """periodic_box: 100 steps on 2 ranks, then --resume to 200 on 2 ranks and (a copy) on 1."""
    base = tmp_path_factory.mktemp("resume")
    half = base / "half"
    run("periodic_box", half, 2, sets=["time.max_steps=100"])
    st = json.loads((half / "status.json").read_text())
    assert st["state"] == "done" and st["step"] == 100 and st["end"] == "max_steps"
    other = base / "other"
    shutil.copytree(half, other)
    run("periodic_box", half, 2, resume=True)
    run("periodic_box", other, 1, resume=True)
    return {"2->2": str(half), "2->1": str(other), "first_status": st}


def test_resume_is_bit_exact_on_the_same_rank_count(runs, resumed):
    straight = runs("periodic_box", 2)
    # grains are in contact at the restart, so the contact history crosses the checkpoint
    with h5py.File(os.path.join(straight, "run.h5"), "r") as f:
        ts = f["timeseries"]
        at100 = np.flatnonzero(ts["step"][...] == 100)[0]
        assert ts["contact_force_max"][at100] > 0
    compare_runs(straight, resumed["2->2"], exact=True)
    with h5py.File(os.path.join(resumed["2->2"], "run.h5"), "r") as f:
        steps = f["timeseries/step"][...]
        assert np.array_equal(steps, np.arange(5, 201, 5))  # no row lost or repeated at the seam
        assert f["status"].attrs["state"] == "done"
    # the run's wall seconds add up over its attempts (the checkpoint carries the first's), where
    # wall_s is the last attempt's alone
    first = resumed["first_status"]
    last = json.loads(open(os.path.join(resumed["2->2"], "status.json")).read())
    assert first["wall_s_run"] == pytest.approx(first["wall_s"], rel=1e-9)
    # (the first attempt's final checkpoint, written after its status time, adds its own write)
    assert last["wall_s_run"] == pytest.approx(first["wall_s_run"] + last["wall_s"], rel=0.1)
    assert last["wall_s_run"] > last["wall_s"] + 0.5 * first["wall_s_run"]


def test_resume_on_another_rank_count(runs, resumed):
    compare_runs(runs("periodic_box", 1), resumed["2->1"])
    with h5py.File(os.path.join(resumed["2->1"], "run.h5"), "r") as f:
        assert f.attrs["provenance_ranks_last"] == 1


def test_resume_of_a_one_rank_run_on_two(tmp_path):
    """A timeseries that a 1-rank run (a serial file: no mpio driver) created keeps growing on 2
    ranks past a chunk boundary (256 rows). Its chunks must be allocated by every rank alike: a
    serial file's default, allocation at the first write (rank 0's), made the first flush on 2
    ranks fail in MPI_File_set_size."""
    out = tmp_path / "serial"
    every = ["output.timeseries_every=1"]
    run("couette", out, 1, sets=every)  # 200 rows
    run("couette", out, 2, sets=every + ["time.max_steps=300"], resume=True)
    with h5py.File(out / "run.h5", "r") as f:
        assert np.array_equal(f["timeseries/step"][...], np.arange(1, 301))
        assert f.attrs["provenance_ranks_last"] == 2 and f["status"].attrs["state"] == "done"


def test_resume_of_a_finished_run_does_nothing(runs, tmp_path):
    out = tmp_path / "again"
    shutil.copytree(runs("couette", 1), out)
    before = os.path.getmtime(out / "run.h5")
    yml = tmp_path / "c.yaml"
    yml.write_text("scene: couette\n")
    args = ["run", str(yml), "--out", str(out), "--resume"]
    for s in SCENES["couette"] + COMMON_SETS:
        args += ["--set", s]
    r = run_cli(args, env=ENV, timeout=120)
    assert r.returncode == 0 and "already done" in r.stdout, r.stdout + r.stderr
    assert os.path.getmtime(out / "run.h5") == before


# -- issue 16, item 8: SIGTERM of a 2-rank run -------------------------------------------------
def test_sigterm_of_a_two_rank_run_exits_75_with_a_checkpoint(tmp_path):
    """`run --ranks 2` stands between mpirun and SIGTERM (OpenMPI's mpirun exits 1 after a
    SIGTERM, and kills the ranks 1 s after passing it on): the ranks checkpoint, the exit code
    is 75 (timeout, resumable), status.json says why, and --resume continues the run."""
    import re
    import signal
    import subprocess

    from hpc_sphdem.campaign.states import session_pids

    (tmp_path / "c.yaml").write_text("scene: couette\n")
    out = tmp_path / "out"
    sets = ["--set", "resolution.n=20", "--set", "output.timeseries_every=5", "--set", "time.max_steps=4000"]
    cmd = [sys.executable, "-m", "hpc_sphdem", "run", str(tmp_path / "c.yaml"), "--out", str(out),
           "--ranks", "2", *sets, "--set", "output.progress_every_s=0.2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, **ENV}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    for line in proc.stdout:
        m = re.search(r"\] step (\d+) ", line)
        if m and int(m.group(1)) >= 20:
            break
    proc.send_signal(signal.SIGTERM)
    rest = proc.stdout.read()
    assert proc.wait(timeout=120) == 75, rest
    assert session_pids(proc.pid) == []  # no rank outlives its launcher
    st = json.loads((out / "status.json").read_text())
    assert st["state"] == "timeout" and st["end"] == "signal" and st["ranks"] == 2, st
    with h5py.File(out / "checkpoint.h5", "r") as f:
        assert f.attrs["step"] == st["step"] >= 20
    r = run_cli(["run", str(tmp_path / "c.yaml"), "--out", str(out), *sets, "--set",
                 f"time.max_steps={st['step'] + 10}", "--resume"], env=ENV, ranks=2, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    with h5py.File(out / "run.h5", "r") as f:
        assert np.array_equal(f["timeseries/step"][...], np.arange(5, st["step"] + 11, 5))
