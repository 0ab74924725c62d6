"""What a campaign will cost before it runs (``hpc-sphdem campaign estimate``).

Per job: the particle count of the scene as the solver builds it, the steps to its end time (a
suspension's strain_end: with steady_detect a run may stop earlier, so that is an upper bound),
particle-steps, and core-hours and GPU-hours at stated throughputs. The particles and the step
come from scenes/cost.py (the solver's own step rule fed with expected maxima).
"""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass

from hpc_sphdem.config import ConfigError

# particle-steps per core-second on the CPU: README's benchmarks/throughput.py figures, default
# operator, about 1.2e6 on 2 threads (2-core / 24 GiB Debian 12 VM, busy machine)
DEFAULT_CPU_RATE = 6.0e5


@dataclass
class JobEstimate:
    id: str
    label: str
    particles: int
    dt: float
    binding: str          # the limit that sets dt: force, sound, viscous, dem or fixed
    steps: int
    particle_steps: float
    core_hours: float
    gpu_hours: float | None
    wall_hours: float     # core-hours over ranks x threads (ideal scaling)
    time_limit_h: float | None


def estimate_scenes(cfgs: list[dict]) -> list[tuple[int, float, str, int]]:
    """(particles, dt, binding limit, steps to the end time) of each resolved scene.

    The scenes are built by ``python -m hpc_sphdem.scenes.cost`` in a child process: the
    campaign reaches the physics through a command line only (an import-linter contract), as it
    runs jobs; one child for all of them, so numba and the scenes are imported once.
    """
    if not cfgs:
        return []
    proc = subprocess.run([sys.executable, "-m", "hpc_sphdem.scenes.cost"],
                          input=json.dumps(cfgs, default=str), capture_output=True, text=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    out = []
    for ln in lines:
        row = json.loads(ln)
        if "error" in row:
            raise ConfigError(row["error"])
        out.append((int(row["particles"]), float(row["dt"]), row["binding"], int(row["steps"])))
    if proc.returncode != 0 or len(out) != len(cfgs):
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise ConfigError(f"campaign estimate: building the scenes failed ({tail})")
    return out


def estimate_jobs(jobs, cpu_rate: float = DEFAULT_CPU_RATE,
                  gpu_rate: float | None = None) -> list[JobEstimate]:
    """One JobEstimate per campaign job (matrix.Job: id, label, resolved scene, resources)."""
    out = []
    for j, (n, dt, binding, steps) in zip(jobs, estimate_scenes([j.scene for j in jobs])):
        ps = float(n) * steps
        core_h = ps / cpu_rate / 3600.0
        cores = j.resources.get("ranks", 1) * (j.resources.get("threads") or 1)
        t = j.resources.get("time")
        out.append(JobEstimate(j.id, j.label, n, dt, binding, steps, ps, core_h,
                               ps / gpu_rate / 3600.0 if gpu_rate else None, core_h / cores,
                               t / 3600.0 if t else None))
    return out


def table(est: list[JobEstimate], cpu_rate: float, gpu_rate: float | None) -> str:
    """A plain-text table with a total line and the throughputs it assumed."""
    head = (f"{'job':<12} {'label':<44} {'particles':>10} {'dt [s]':>9} {'limit':<7} "
            f"{'steps':>9} {'part.-steps':>11} {'core-h':>9} {'GPU-h':>8} {'wall-h':>8} {'limit-h':>7}")
    lines = [head, "-" * len(head)]
    for e in est:
        lines.append(f"{e.id:<12} {e.label[:44]:<44} {e.particles:>10d} {e.dt:>9.3g} {e.binding:<7} "
                     f"{e.steps:>9d} {e.particle_steps:>11.3g} {e.core_hours:>9.4g} "
                     f"{_gpu(e.gpu_hours):>8} {e.wall_hours:>8.3g} "
                     f"{'' if e.time_limit_h is None else f'{e.time_limit_h:g}':>7}")
    lines.append("-" * len(head))
    lines.append(total_line(est, gpu_rate))
    lines.append(f"throughputs: CPU {cpu_rate:.3g} particle-steps per core-second; GPU "
                 + (f"{gpu_rate:.3g} particle-steps per GPU-second" if gpu_rate else
                    "none stated (--gpu-rate; no GPU figure has been measured)")
                 + "; wall-h = core-h / (ranks x threads), ideal scaling; steps to the end time "
                   "(an upper bound where a run may stop at steady state)")
    late = [e for e in est if e.time_limit_h is not None and e.wall_hours > e.time_limit_h]
    if late:
        lines.append(f"warning: {len(late)} job(s) need more wall time than their resources.time "
                     f"(they will time out and resume): {', '.join(e.id for e in late[:8])}")
    return "\n".join(lines)


def measured_rate(est: list[JobEstimate], statuses: dict, cores: dict) -> tuple[float, int] | None:
    """(particle-steps per core-second, jobs) from the campaign's own finished runs: the sum of
    particles x steps over the sum of wall seconds x cores, over the jobs whose status.json says
    done with the wall seconds of their whole path (wall_s_run; a run written before that key:
    wall_s, one attempt); None where no job qualifies. statuses, cores: by job id."""
    work = seconds = 0.0
    n = 0
    for e in est:
        st = statuses.get(e.id) or {}
        wall = st.get("wall_s_run", st.get("wall_s") if st.get("attempts", 1) == 1 else None)
        if st.get("state") != "done" or not wall or wall <= 0 or not st.get("step"):
            continue
        work += float(e.particles) * float(st["step"])
        seconds += float(wall) * cores.get(e.id, 1)
        n += 1
    return (work / seconds, n) if n else None


def measured_line(est: list[JobEstimate], rate: tuple[float, int] | None) -> str:
    """What the table's total comes to at the rate the campaign's finished jobs ran."""
    if rate is None:
        return "measured: no finished job of this campaign yet (its rate would replace --cpu-rate here)"
    r, n = rate
    core_h = sum(e.particle_steps for e in est) / r / 3600.0
    return (f"measured: {n} finished job(s) of this campaign ran at {r:.3g} particle-steps per "
            f"core-second: at that rate the total is {core_h:.4g} core-hours")


def total_line(est: list[JobEstimate], gpu_rate: float | None) -> str:
    ps = sum(e.particle_steps for e in est)
    core_h = sum(e.core_hours for e in est)
    gpu = _gpu(sum(e.gpu_hours for e in est) if gpu_rate else None)
    return (f"total: {len(est)} job(s), {sum(e.steps for e in est)} steps, {ps:.3g} particle-steps, "
            f"{core_h:.4g} core-hours, {gpu} GPU-hours")


def _gpu(v):
    return "n/a" if v is None else f"{v:.3g}"
