"""Crash-resume determinism with a cold numba cache (issue 16).

For each rank count: with NUMBA_CACHE_DIR empty, a run is killed with SIGKILL (its whole process
group: mpirun and the ranks) at random steps and resumed each time with --resume, then run to
its end (it checkpoints every wall second, so the kills land before, during and after
checkpoints); an uninterrupted run of the same scene follows (its kernels now come from the cache the
first attempt compiled). The two run folders must agree bit for bit: every timeseries column,
every snapshot field and the final checkpoint. So the check covers both a resume after a crash
and a kernel compiled in-process against one loaded from the cache.

    python benchmarks/crash_resume_cold_cache.py [--ranks 1 2] [--kills 4] [--steps 200] [--seed 1]

Prints one line per rank count and exits 1 if any differs.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = """scene: couette_suspension
resolution: {n: 8}
params: {L_over_R: 16, H_over_R: 12, phi: 0.3, seed: 3}
output: {timeseries_every: 5, snapshots: 8, progress_every_s: 0.05, checkpoint_every_s: 1.0}
"""


def command(ranks, scene, out, steps):
    cmd = [sys.executable, "-m", "hpc_sphdem", "run", scene, "--out", out, "--resume",
           "--set", f"time.max_steps={steps}"]
    # the launcher's own flags (hpc_sphdem.launch.mpirun_prefix): no core binding on a shared node
    return (["mpirun", "-n", str(ranks), "--oversubscribe", "--bind-to", "none"] if ranks > 1 else []) + cmd


def session_gone(sid, timeout=60.0):
    from hpc_sphdem.campaign.states import session_pids

    t0 = time.time()
    while session_pids(sid) and time.time() - t0 < timeout:
        time.sleep(0.05)
    return not session_pids(sid)


def step_of(out):
    try:
        return int(json.loads(status_of(out, limit=None)).get("step") or 0)
    except ValueError:  # unreadable or not JSON (yet)
        return 0


def killed_chain(ranks, scene, out, steps, kills, rng, env, log):
    """Start, SIGKILL at a random step, resume ... kills times; then run to the end. The kill
    steps are drawn in (0, steps) and sorted, so every attempt gets past its checkpoint."""
    targets = sorted(rng.sample(range(3, steps - 3), kills))
    for k, target in enumerate(targets):
        proc = subprocess.Popen(command(ranks, scene, out, steps), cwd=ROOT, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                start_new_session=True)
        reached, t_start = None, time.time()
        for line in proc.stdout:  # progress lines: "... step N  t=..."
            log.write(line)
            m = re.search(rb"\] step (\d+) ", line)
            if m and int(m.group(1)) >= target:
                reached = int(m.group(1))
                break
        if reached is None:
            rc = proc.wait()
            log.write(f"\n### attempt {k + 1} ended by itself: exit {rc} after "
                      f"{time.time() - t_start:.1f} s (status.json: {status_of(out)})\n".encode())
            if rc != 0:
                log.flush()
                raise AssertionError(f"attempt {k + 1} exited {rc} before its kill; the log's end:\n"
                                     f"{log_tail(log)}")
            break  # it finished before this kill: the chain is shorter
        time.sleep(rng.uniform(0.0, 0.3))  # anywhere in the step, the output or a checkpoint
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        assert session_gone(proc.pid), "processes of a killed attempt survived"
        log.write(f"\n### killed attempt {k + 1} at step >= {reached} (status.json: step "
                  f"{step_of(out)})\n".encode())
        log.flush()
    log.flush()
    rc = subprocess.call(command(ranks, scene, out, steps), cwd=ROOT, env=env, stdout=log,
                         stderr=subprocess.STDOUT)
    if rc != 0:
        raise AssertionError(f"final resume exited {rc} (status.json: {status_of(out)}); the log's "
                             f"end:\n{log_tail(log)}")


def status_of(out, limit=600):
    try:
        with open(os.path.join(out, "status.json")) as fh:
            return fh.read().strip()[:limit]
    except OSError as e:
        return f"unreadable ({e.strerror})"


def log_tail(log):
    log.flush()
    with open(log.name, "rb") as fh:
        return fh.read()[-3000:].decode(errors="replace")


def same_bits(x, y):
    x, y = np.ascontiguousarray(x), np.ascontiguousarray(y)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()  # NaN too


def differences(a, b):
    bad = []
    with h5py.File(os.path.join(a, "run.h5"), "r") as fa, h5py.File(os.path.join(b, "run.h5"), "r") as fb:
        if sorted(fa["timeseries"]) != sorted(fb["timeseries"]):
            bad.append("timeseries columns")
        for k in fa["timeseries"]:
            if not same_bits(fa["timeseries"][k][...], fb["timeseries"][k][...]):
                bad.append(f"timeseries/{k}")
        if sorted(fa["snapshots"]) != sorted(fb["snapshots"]):
            bad.append("snapshot list")
        for s in fa["snapshots"]:
            ga, gb = fa["snapshots"][s], fb["snapshots"][s]
            oa, ob = np.argsort(ga["gid"][...]), np.argsort(gb["gid"][...])
            for k in ga:
                if not same_bits(ga[k][...][oa], gb[k][...][ob]):
                    bad.append(f"snapshots/{s}/{k}")
        rows = len(fa["timeseries/step"])
    with h5py.File(os.path.join(a, "checkpoint.h5"), "r") as fa, \
            h5py.File(os.path.join(b, "checkpoint.h5"), "r") as fb:
        oa, ob = np.argsort(fa["particles/gid"][...]), np.argsort(fb["particles/gid"][...])
        for k in fa["particles"]:
            if not same_bits(fa["particles"][k][...][oa], fb["particles"][k][...][ob]):
                bad.append(f"checkpoint particles/{k}")
        for k in fa["replicated"]:
            if k != "bounds" and not same_bits(fa["replicated"][k][...], fb["replicated"][k][...]):
                bad.append(f"checkpoint replicated/{k}")
    return bad, rows


def check(ranks, kills, steps, seed, keep=None):
    rng = random.Random(seed + ranks)
    work = tempfile.mkdtemp(prefix=f"crash_resume_{ranks}r_", dir=keep)
    cache = os.path.join(work, "numba_cache")
    os.makedirs(cache)  # empty: the first attempt compiles every kernel
    # without the PMIX_/OMPI_ variables of an enclosing MPI process (a test process that imported
    # mpi4py passes them on; an mpirun started with them exits 1 at once, silently)
    from hpc_sphdem.campaign.environment import clean_env

    env = dict(clean_env(), NUMBA_CACHE_DIR=cache, NUMBA_NUM_THREADS="1", PYTHONPATH=ROOT)
    scene = os.path.join(work, "scene.yaml")
    with open(scene, "w") as fh:
        fh.write(SCENE)
    a, b = os.path.join(work, "killed"), os.path.join(work, "straight")
    t0 = time.time()
    with open(os.path.join(work, "log.txt"), "wb") as log:
        killed_chain(ranks, scene, a, steps, kills, rng, env, log)
        rc = subprocess.call(command(ranks, scene, b, steps) + ["--set", "output.checkpoint_every_s=600"],
                             cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
        assert rc == 0, f"uninterrupted run exited {rc}"
    n_killed = open(os.path.join(work, "log.txt"), "rb").read().count(b"### killed attempt")
    bad, rows = differences(a, b)
    return {"ranks": ranks, "kills": n_killed, "steps": steps, "rows": rows, "differences": bad,
            "wall_s": time.time() - t0, "folder": work}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--kills", type=int, default=4)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", help="make the work folders under this folder and keep them")
    args = ap.parse_args(argv)
    ok = True
    for r in args.ranks:
        res = check(r, args.kills, args.steps, args.seed, args.keep)
        same = not res["differences"]
        ok &= same
        print(f"{r} rank(s): {res['kills']} SIGKILLs + resumes vs uninterrupted, cold numba cache, "
              f"{res['steps']} steps, {res['rows']} timeseries rows: "
              f"{'bit-identical' if same else 'DIFFERENT: ' + ', '.join(res['differences'][:8])} "
              f"({res['wall_s']:.0f} s)", flush=True)
        if same and not args.keep:
            shutil.rmtree(res["folder"], ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
