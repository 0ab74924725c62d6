"""A run: scene → solver → time loop with output handlers on schedules, guards and checkpoints.

Exit codes (the campaign manager reads them and status.json):
    0 done · 2 bad input · 3 failed (reason in status.json and /status) · 75 timed out, resumable
"""
from __future__ import annotations

import json
import logging
import math
import os
import signal
import sys
import time

import numpy as np
from mpi4py import MPI

from hpc_sphdem import architecture
from hpc_sphdem.config import ConfigError, dump_yaml
from hpc_sphdem.diagnostics.base import Diagnostics
from hpc_sphdem.io import hdf5, run_folder
from hpc_sphdem.io.xdmf import write_xdmf
from hpc_sphdem.particles import FLUID, ParticleSet
from hpc_sphdem.solver import Solver

EXIT_DONE, EXIT_CONFIG, EXIT_FAILED, EXIT_TIMEOUT = 0, 2, 3, 75
log = logging.getLogger("hpc_sphdem")


class RunFailed(RuntimeError):
    """A guard tripped: the run stops with this reason (the last checkpoint is kept)."""


def setup_logging(comm):
    rank = comm.Get_rank()
    handler = logging.StreamHandler(sys.stdout)
    handler.setFormatter(logging.Formatter(f"[%(asctime)s rank {rank}] %(message)s", "%H:%M:%S"))
    log.handlers[:] = [handler]
    log.setLevel(logging.INFO if rank == 0 else logging.WARNING)
    log.propagate = False


def write_status(out_dir, comm, state, reason=None, **extra):
    if comm.Get_rank() != 0 or out_dir is None:
        return
    doc = {"state": state, "reason": reason, "pid": os.getpid(), "host": os.uname().nodename,
           "ranks": comm.Get_size(), "slurm_job_id": os.environ.get("SLURM_JOB_ID"),
           "updated": time.time()}
    doc.update(extra)
    tmp = os.path.join(out_dir, "status.json.tmp")
    with open(tmp, "w") as fh:
        json.dump(doc, fh, indent=1)
    os.replace(tmp, os.path.join(out_dir, "status.json"))


def read_status(out_dir):
    try:
        with open(os.path.join(out_dir, "status.json")) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


class Simulation:
    def __init__(self, cfg, out_dir=None, comm=None, resume=False):
        from hpc_sphdem.scenes import SCENES

        self.cfg = cfg
        self.comm = comm or MPI.COMM_WORLD
        self.out_dir = out_dir
        self.resume = resume
        self.arch = architecture.from_config(cfg["backend"], self.comm)
        self.arch.activate()
        self.scene = SCENES[cfg["scene"]].build(cfg)
        from hpc_sphdem.scenes.soundness import check_scene

        check_scene(cfg, self.scene)  # unsound combinations stop here, before any compute
        if isinstance(self.arch.child, architecture.CUDA):  # particles stay on the GPU
            from hpc_sphdem.device_solver import DeviceSolver as solver_cls
        else:
            solver_cls = Solver
        self.solver = solver_cls(cfg, self.scene, self.arch)
        self.solver.distribute(ParticleSet.concat(self.scene.particles))
        # status.json, run.h5 and checkpoint.h5 name the scene they belong to (run_folder)
        self.identity = run_folder.identity(cfg)
        self.hash = self.identity["hash"]
        self.resume_hash = self.identity["resume_hash"]
        self.t_end = self.scene.t_end
        self.max_steps = cfg["time"]["max_steps"]
        diag = getattr(self.scene, "diagnostics", None)
        self.diag = diag if diag is not None else Diagnostics()
        self.stop_signal = 0
        self.run_file = None
        self.snap_index = 0
        self.last_snap_step = -1
        self.ke_scale = None
        # wall seconds of the run's computed path over every attempt (checkpoint to checkpoint):
        # what the run cost, where status.json's wall_s is this attempt's alone
        self.wall_before = 0.0
        self.wall0 = time.time()

    # -- helpers ----------------------------------------------------------------------------
    @property
    def t(self):
        return self.solver.t

    @property
    def step(self):
        return self.solver.step

    def path(self, name):
        return os.path.join(self.out_dir, name) if self.out_dir else None

    def n_global(self):
        return self.comm.allreduce(len(self.solver.p)) if self.comm.Get_size() > 1 else len(self.solver.p)

    def snapshot_fields(self):
        a = self.solver.p.a
        rates = self.solver.rates or self.solver.half_rates
        ph = self.solver.phys
        p = ph.bcoeff * ((a["rho"] / ph.rho0) ** ph.gamma - 1.0)
        if self.solver.half_rates is not None and len(self.solver.p_solid) == len(p):
            solid = a["kind"] != FLUID
            p = np.where(solid, self.solver.p_solid, p)
        del rates
        f = {k: a[k] for k in ("x", "y", "vx", "vy", "rho", "kind", "body", "gid")}
        f["p"] = p
        return f

    def grain_snapshot(self):
        g = getattr(self.solver, "grains", None)
        if g is None or not getattr(g, "n", 0):
            return None
        pos, vel = np.asarray(g.pos), np.asarray(g.vel)
        return {"x": pos[:, 0], "y": pos[:, 1], "angle": np.asarray(g.angle), "vx": vel[:, 0],
                "vy": vel[:, 1], "omega": np.asarray(g.omega)}

    def timeseries_row(self):
        s = self.solver
        a = s.p.a
        fluid = a["kind"] == FLUID
        m = a["mass"][fluid]
        ke = 0.5 * float(np.sum(m * (a["vx"][fluid] ** 2 + a["vy"][fluid] ** 2)))
        drho = float(np.max(np.abs(a["rho"][fluid] / s.phys.rho0 - 1.0))) if fluid.any() else 0.0
        vmax = float(np.sqrt(np.max(a["vx"][fluid] ** 2 + a["vy"][fluid] ** 2))) if fluid.any() else 0.0
        hr = s.half_rates
        wf = hr.wall_force if hr is not None else np.zeros((max(s.n_walls, 1), 2))
        vec = np.concatenate([[ke, float(fluid.sum())], wf.ravel()])
        vec = s.allreduce_sum(vec)
        drho = s.allreduce_max(drho)
        vmax = s.allreduce_max(vmax)
        row = {"t": s.t, "step": s.step, "dt": s.dt, "ke": vec[0], "max_density_error": drho,
               "v_max": vmax}
        wf = vec[2:].reshape(-1, 2)
        for i, w in enumerate(self.scene.walls):
            row[f"wall_fx_{w.name}"] = wf[i, 0]
            row[f"wall_fy_{w.name}"] = wf[i, 1]
            row[f"tau_{w.name}"] = wf[i, 0] / w.length
        names = [w.name for w in self.scene.walls]
        if "bottom" in names and "top" in names and self.scene.periodic_x:
            # fluid drags the fixed bottom wall along +x and holds the top back: average both
            row["tau_wall"] = 0.5 * (row["tau_bottom"] - row["tau_top"])
        row.update(self.diag.row(self, row))
        return row

    # -- guards -----------------------------------------------------------------------------
    def check_guards(self, row):
        g = self.cfg["guards"]
        s = self.solver
        bad = not (np.isfinite(row["ke"]) and np.isfinite(row["max_density_error"]))
        if bad:
            raise RunFailed(f"NaN or Inf in the particle state at step {s.step}, t={s.t:.6g}")
        if row["max_density_error"] > g["density_stop"]:
            raise RunFailed(f"density deviation {row['max_density_error']:.3g} > guards.density_stop="
                            f"{g['density_stop']} at step {s.step}, t={s.t:.6g}: raise sph.c0_factor "
                            f"or lower sph.cfl")
        if row["max_density_error"] > g["density_warn"] and not getattr(self, "_warned", False):
            log.warning("density deviation %.3g exceeds guards.density_warn=%g at step %d",
                        row["max_density_error"], g["density_warn"], s.step)
            self._warned = True
        if s.dt < g["dt_floor"]:
            raise RunFailed(f"time step {s.dt:.3g} fell below guards.dt_floor={g['dt_floor']} at "
                            f"step {s.step}")
        if self.ke_scale is None:
            mass = s.allreduce_sum(np.array([float(s.p.mass[s.p.kind == FLUID].sum())]))[0]
            self.ke_scale = 0.5 * mass * self.scene.v_max ** 2
        if row["ke"] > g["ke_growth"] * self.ke_scale:
            raise RunFailed(f"kinetic energy {row['ke']:.3g} exceeds guards.ke_growth x the expected "
                            f"{self.ke_scale:.3g} at step {s.step}: the run is blowing up")
        lim = self.scene.fluid_ylim
        if lim is not None:
            a = s.p.a
            y = a["y"][a["kind"] == FLUID]
            tol = 0.5 * self.scene.dp
            out = int(np.count_nonzero((y < lim[0] - tol) | (y > lim[1] + tol)))
            out = int(s.allreduce_sum(np.array([float(out)]))[0])
            if out:
                raise RunFailed(f"{out} fluid particles entered a wall at step {s.step}, t={s.t:.6g}: "
                                f"lower sph.cfl or raise sph.c0_factor")
        if s.grains is not None and s.grains.n:
            a = s.p.a
            fl = a["kind"] == FLUID
            inside = s.grains.count_inside(s.domain.wrap(a["x"][fl].copy()), a["y"][fl])
            inside = int(s.allreduce_sum(np.array([float(inside)]))[0])
            if inside:
                raise RunFailed(f"{inside} fluid particles entered a grain at step {s.step}, "
                                f"t={s.t:.6g}: lower sph.cfl or raise sph.c0_factor")
        self.diag.check(self)

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint(self):
        if not self.out_dir:
            return
        s = self.solver
        meta = {"t": s.t, "step": s.step, "dt": s.dt, "hash": self.hash, "snap_index": self.snap_index,
                "ranks": self.comm.Get_size(), "resume_hash": self.resume_hash}
        # the same value on every rank: attributes are written collectively
        meta["wall_s_run"] = self.comm.bcast(self.wall_before + time.time() - self.wall0)
        if self.run_file is not None:  # what run.h5 must hold for a resume from here to be exact
            meta["ts_rows"] = self.run_file.timeseries_rows()
            meta["n_snapshots"] = self.run_file.snapshot_count()
        rep = {"bounds": s.domain.bounds}
        if s.grains is not None:
            rep.update(s.grains.state_arrays())
        rep.update({"diag_" + k: v for k, v in self.diag.state_arrays().items()})
        if self.run_file is not None:
            self.run_file.flush()
        hdf5.write_checkpoint(self.path("checkpoint.h5"), self.comm, dict(s.p.a), meta, rep)
        self.last_checkpoint_wall = time.time()
        self.status("running", step=s.step, t=s.t)  # progress for `status`

    def status(self, state, reason=None, **extra):
        write_status(self.out_dir, self.comm, state, reason, **self.identity, **extra)

    def restore(self):
        """Load checkpoint.h5 after checking that it and run.h5 continue this run exactly;
        raises hdf5.BadFile (bad input: exit 2, nothing written) when they do not."""
        path = self.path("checkpoint.h5")
        fields, same_layout, meta, rep = hdf5.read_checkpoint(path, self.comm)
        same = (meta["resume_hash"] == self.resume_hash) if "resume_hash" in meta else \
            (meta.get("hash") == self.hash)
        if not same:
            raise hdf5.BadFile(f"checkpoint {path} belongs to another scene (hash {meta.get('hash')}, "
                               f"this run {self.hash})")
        hdf5.RunFile.check_resumable(self.path("run.h5"), self.comm, self.cfg["scene"], self.hash,
                                     self.resume_hash, meta)
        s = self.solver
        if same_layout:
            s.domain.bounds = np.asarray(rep["bounds"], dtype=float)
            s.p = ParticleSet(fields)
        else:
            s.p = None
            s.distribute(ParticleSet(fields))
        s.t = float(meta["t"])
        s.step = int(meta["step"])
        s.dt = float(meta["dt"])
        self.snap_index = int(meta["snap_index"])
        self.wall_before = float(meta.get("wall_s_run", 0.0))
        if s.grains is not None:
            s.grains.load_state_arrays(rep)
        self.diag.load_state_arrays({k[5:]: v for k, v in rep.items() if k.startswith("diag_")})
        log.info("resumed from %s at step %d, t=%.6g", path, s.step, s.t)

    # -- the loop ---------------------------------------------------------------------------
    def _on_signal(self, signum, frame):
        self.stop_signal = signum

    def install_signals(self):
        from hpc_sphdem import launch

        for sig in launch.RUN_STOP_SIGNALS:
            try:
                signal.signal(sig, self._on_signal)
            except ValueError:  # not the main thread (tests)
                pass
        if launch.early_stop:  # it came during start-up: stop at the first step
            self.stop_signal = launch.early_stop[0]

    def snapshot_times(self):
        n = self.cfg["output"]["snapshots"]
        if n <= 0:
            return np.array([])
        return np.linspace(0.0, self.t_end, n + 1)

    def run(self):
        from hpc_sphdem.dem.law import DEFAULT_FRICTION_SPEED

        out = self.out_dir
        cfg = self.cfg
        comm = self.comm
        if out:
            self._make_folder()
        resumed = False
        if self.resume and out and os.path.exists(self.path("checkpoint.h5")):
            self.restore()
            resumed = True
        prov = hdf5.provenance(comm, self.arch.name)
        info = dict(self.scene.info, n_particles=self.n_global(), h=self.solver.phys.h,
                    c0=self.solver.phys.c0,
                    dem_friction_speed=float(cfg.get("dem", {}).get("friction_speed",
                                                                    DEFAULT_FRICTION_SPEED)))
        self.status("running", step=self.step, t=self.t)
        if out:
            self.run_file = hdf5.RunFile(self.path("run.h5"), comm, dump_yaml(cfg), cfg["scene"],
                                         self.hash, prov, info, resume=resumed,
                                         resume_hash=self.resume_hash)
            if resumed:
                self.run_file.truncate_timeseries(self.step)
        self.install_signals()
        ocfg = cfg["output"]
        snaps = self.snapshot_times()
        every = ocfg["timeseries_every"]
        wall0 = self.wall0 = time.time()
        self.last_checkpoint_wall = wall0
        last_progress = wall0
        n_glob = self.n_global()
        step0 = self.step
        log.info("%s: %d particles, dp=%.4g, h=%.4g, c0=%.4g, t_end=%.4g, %s",
                 cfg["scene"], n_glob, self.scene.dp, self.solver.phys.h, self.solver.phys.c0,
                 self.t_end, self.arch.name)
        state, reason = "done", None
        end_reason = "t_end"
        try:
            if not resumed:
                self._maybe_snapshot(snaps, force=True)
                # a run killed from here on resumes exactly: checkpoint.h5 exists once run.h5
                # holds anything that a restart would not rewrite identically
                self.checkpoint()
            while self.t < self.t_end * (1 - 1e-12):
                if self.max_steps is not None and self.step >= self.max_steps:
                    end_reason = "max_steps"
                    break
                # the grain stresslets' extra pass only where a row will read them
                self.solver.stresslet_due = (self.step + 1) % every == 0
                self.solver.advance()
                if self.step % every == 0:
                    row = self.timeseries_row()
                    self.check_guards(row)
                    if self.run_file is not None:
                        self.run_file.append_timeseries(row)
                    stop = self.diag.should_stop(self)
                    if stop:
                        end_reason = stop
                        break
                self._maybe_snapshot(snaps)
                now = time.time()
                # collective decisions: every rank must agree to stop or to checkpoint (each rank's
                # own clock would let one rank enter the collective HDF5 write alone: deadlock)
                flags = np.array([self.stop_signal,
                                  int(bool(out) and now - self.last_checkpoint_wall > ocfg["checkpoint_every_s"])],
                                 dtype=np.int64)
                if comm.Get_size() > 1:
                    comm.Allreduce(MPI.IN_PLACE, flags, op=MPI.MAX)
                sig, want_checkpoint = int(flags[0]), bool(flags[1])
                if sig:
                    state, reason = "timeout", f"signal {sig} at step {self.step}"
                    end_reason = "signal"
                    break
                if want_checkpoint:
                    self.checkpoint()
                if ocfg["progress_every_s"] and now - last_progress > ocfg["progress_every_s"]:
                    last_progress = now
                    self._progress(wall0, step0, n_glob)
        except RunFailed as e:
            state, reason = "failed", str(e)
            end_reason = "failed"
        wall = time.time() - wall0
        steps = self.step - step0
        if state == "timeout":
            self.checkpoint()
        elif state == "done":
            if self.run_file is not None:
                self.diag.finalize(self, self.run_file, end_reason)
            self._maybe_snapshot(snaps, force=True)
            if out:
                self.checkpoint()
        if self.run_file is not None:
            self.run_file.set_status(state, reason or "", step=self.step, t=self.t, end=end_reason)
            self.run_file.close()
            if comm.Get_rank() == 0 and ocfg["xdmf"]:
                write_xdmf(self.path("run.h5"))
        self.status(state, reason, step=self.step, t=self.t, wall_s=wall,
                    wall_s_run=self.wall_before + wall, end=end_reason)
        pss = n_glob * steps / wall if wall > 0 else 0.0
        if state == "failed":
            log.error("FAILED: %s", reason)
        log.info("%s after %d steps, t=%.6g, %.1f s wall, %.3g particle-steps/s (%s)", state,
                 self.step, self.t, wall, pss, end_reason if state == "done" else reason)
        self.summary = {"state": state, "reason": reason, "steps": steps, "wall_s": wall,
                        "particle_steps_per_s": pss, "n_particles": n_glob, "end": end_reason}
        report = getattr(self.solver, "transfer_report", None)
        if report is not None:
            log.info("%s", report(steps))
        return {"done": EXIT_DONE, "failed": EXIT_FAILED, "timeout": EXIT_TIMEOUT}[state]

    def _make_folder(self):
        """Rank 0 creates --out; a path that cannot be a folder is bad input (nothing written)."""
        err = None
        if self.comm.Get_rank() == 0:
            try:
                os.makedirs(self.out_dir, exist_ok=True)
            except OSError as e:
                err = f"--out {self.out_dir}: cannot create the run folder ({e.strerror or e})"
        if self.comm.Get_size() > 1:
            err = self.comm.bcast(err)
        if err:
            raise ConfigError(err)

    def _maybe_snapshot(self, snaps, force=False):
        if self.run_file is None or len(snaps) == 0:
            return
        due = self.snap_index < len(snaps) and self.t >= snaps[self.snap_index] * (1 - 1e-12)
        if not (due or force):
            return
        if force and not due and self.snap_index > 0 and self.t < snaps[-1] * (1 - 1e-12):
            return
        if force and not due and self.step == self.last_snap_step:
            return  # the final state was already written on schedule: no duplicate snapshot
        self.run_file.write_snapshot(self.snap_index, self.t, self.step, self.snapshot_fields(),
                                     self.grain_snapshot())
        self.last_snap_step = self.step
        self.snap_index += 1
        while self.snap_index < len(snaps) and self.t >= snaps[self.snap_index] * (1 - 1e-12):
            self.snap_index += 1

    def _progress(self, wall0, step0, n_glob):
        wall = time.time() - wall0
        steps = self.step - step0
        pss = n_glob * steps / wall if wall > 0 else 0.0
        rate = (self.t - 0.0) / max(wall, 1e-9)
        eta = (self.t_end - self.t) / rate if rate > 0 else math.inf
        log.info("step %d  t=%.5g/%.5g  dt=%.3g  particles=%d  %.3g particle-steps/s  ETA %.0f s",
                 self.step, self.t, self.t_end, self.solver.dt, n_glob, pss, eta)
