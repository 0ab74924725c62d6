"""Scene configuration: defaults, YAML loading, ``--set`` overrides, validation and hashing.

    resolved = resolve_scene(raw_dict)   # fills defaults, validates, raises ConfigError
    scene_hash(resolved)                 # stable digest of the resolved parameters

A scene YAML names its ``scene`` and may set any of the common sections below plus the scene's
own ``params``; every key is checked before any compute.
"""
from __future__ import annotations

import copy
import hashlib
import json

import yaml

from hpc_sphdem.config import safe_yaml
from hpc_sphdem.config.schema import AutoOrInt, B, ConfigError, F, I, S, Section, Spec  # noqa: F401  (re-exported)
from hpc_sphdem.config.scenes import SCHEMAS
from hpc_sphdem.timestep import default_kappa

COMMON = {
    "fluid": Section({
        "rho0": F(1000.0, 0.0, lo_open=True, doc="reference density [kg/m^3]"),
        "nu": F(1.0e-6, 0.0, lo_open=True, doc="kinematic viscosity [m^2/s]"),
    }),
    "resolution": Section({
        "n": I(None, 4, 2000, nullable=True,
               doc="particles across the scene's reference length (see the scene's doc)"),
        "dp": F(None, 0.0, lo_open=True, nullable=True, doc="particle spacing [m]; overrides n"),
    }),
    "sph": Section({
        "h_factor": F(1.7, 1.3, 2.0, doc="h / dp (the range benchmarks/stability.py covers)"),
        "c0_factor": F(10.0, 1.0, 1000.0, doc="c0 / maximum expected speed"),
        "c0": F(None, 0.0, lo_open=True, nullable=True, doc="sound speed [m/s]; overrides c0_factor"),
        "c0_fill_viscous_step": B(False, doc="raise c0 to 0.8 C nu / (kappa h) where that is "
                                             "faster: the sound-speed step then still does not "
                                             "bind below the viscous one (free stiffness at low "
                                             "Re; sph/eos.py)"),
        "cfl": F(0.2, 0.0, 1.0, lo_open=True,
                 doc="C: multiplies the force and sound-speed step limits (not the viscous one)"),
        "viscous_dt_factor": F(None, 0.0, 1.0, lo_open=True, nullable=True,
                               doc="kappa in the viscous step limit dt_nu = kappa h^2/nu; null: "
                                   "the viscous form's own, half the largest stable one "
                                   "(benchmarks/stability.py --kappa): 0.025 for spin, 0.0375 "
                                   "for the others"),
        "density_diffusion": B(True),
        "delta": F(0.1, 0.0, 1.0),
        "sps": B(False, doc="sub-particle-scale turbulence stress"),
        "viscosity": S("spin", ("spin", "central", "lo_shao", "mixed"),
                       doc="laminar term: spin (Lo & Shao on the velocity less the particle "
                           "spins: isotropic, symmetric stress, conserves angular momentum; "
                           "docs/viscosity.md), central (conserves angular momentum, "
                           "anisotropic on the lattice), Lo & Shao (isotropic, over-spins a free "
                           "grain), or mixed (Lo & Shao except at grains)"),
        "wall_continuation": S("pairwise", ("pairwise", "mirror"),
                               doc="the no-slip velocity of plane-wall particles in the viscous "
                                   "term: mirror (Adami et al. 2012: 2 v_s minus the Shepard "
                                   "mean of the fluid around the solid particle) or pairwise "
                                   "(Morris et al. 1997: each fluid neighbour's velocity "
                                   "relative to the wall continued linearly to the solid "
                                   "particle's depth: exact for a linear profile; "
                                   "docs/viscosity.md)"),
        "grain_continuation": S("mirror", ("mirror", "pairwise"),
                                doc="the same for grain particles (pairwise: from the depth "
                                    "under the grain's outline, its normal and curvature "
                                    "there; it gives the cylinder array 3.6 % less drag than "
                                    "the mirror's +1.7 % at D/16: docs/viscosity.md)"),
        "viscosity_normalisation": B(True, doc="scale the laminar term to be exact on the lattice"),
        "local_viscosity_normalisation": B(True, doc="central form: per particle, from its current "
                                              "neighbours (exact as particle rows slide)"),
        "shifting": B(False),
        "shifting_A": F(2.0, 0.0, 10.0),
        "wall_backstop": B(True, doc="push back a fluid particle closer than dp/4 to a plane wall "
                                     "(sph/formulas.py: wall_backstop): a wall in tension otherwise "
                                     "lets fluid creep through its lattice"),
        "grain_backstop": B(True, doc="push a fluid particle deeper than dp/4 inside a grain's "
                                      "outline back out (sph/formulas.py: grain_backstop), the "
                                      "grain taking the reaction: a grain in tension otherwise "
                                      "draws fluid into the hollows of its lattice"),
    }),
    "time": Section({
        "t_end": F(None, 0.0, lo_open=True, nullable=True, doc="end time [s]; null: scene default"),
        "max_steps": I(None, 1, nullable=True),
        "dt": F(None, 0.0, lo_open=True, nullable=True, doc="fixed time step (default: adaptive)"),
    }),
    "output": Section({
        "snapshots": I(10, 0, 100000, doc="number of evenly spaced snapshots over t_end"),
        "timeseries_every": I(10, 1, 10**9, doc="steps between timeseries rows"),
        "checkpoint_every_s": F(600.0, 1.0, doc="wall seconds between checkpoints"),
        "progress_every_s": F(5.0, 0.0),
        "xdmf": B(True),
    }),
    "backend": Section({
        "arch": S("cpu", ("cpu", "cuda")),
        "threads": I(0, 0, 4096, doc="numba threads per rank (0: all)"),
        "device": I(None, 0, 64, nullable=True),
        "precision": S("float64", ("float64", "float32")),
        "rebalance_every": I(100, 0, 10**9),
    }),
    "dem": Section({
        "enabled": B(True),
        "E": F(1.0e8, 0.0, lo_open=True, doc="Young's modulus [Pa] (Table I)"),
        "poisson": F(0.2, 0.0, 0.5, hi_open=True, doc="Poisson's ratio (Table I)"),
        "mu": F(0.45, 0.0, 10.0, doc="friction coefficient (Table I)"),
        "e": F(0.6, 0.01, 1.0, doc="coefficient of restitution (Table I)"),
        "friction_speed": F(0.125, 0.0, lo_open=True,
                            doc="v_f of the friction cap mu |F_n| tanh(|v_t| / v_f) [m/s]; the "
                                "paper's tanh(8 |v_t|) is 0.125"),
        "v_ref": F(0.0, 0.0, doc="approach speed assumed for the DEM time-step limit [m/s]"),
        "repulsion_range": F(0.0, 0.0, 10.0,
                             doc="reach of Glowinski's pre-contact repulsion between disks, and a "
                                 "disk and a wall, in dp (0: off; dem/law.py: repulsion_force)"),
        "repulsion_force": F(None, 0.0, lo_open=True, nullable=True,
                             doc="its force at contact [N per m of thickness]; needed with "
                                 "repulsion_range > 0"),
        "substeps": AutoOrInt("int", 1, 1, 1000,
                              doc="rigid-body + DEM sub-steps per fluid step (hydrodynamic force "
                                  "held); auto: as many as the DEM limit needs, dt follows the fluid"),
    }),
    "guards": Section({
        "density_warn": F(0.01, 0.0, lo_open=True),
        "density_stop": F(0.1, 0.0, lo_open=True, doc="stop when max |rho/rho0 - 1| exceeds this"),
        "dt_floor": F(1e-12, 0.0, lo_open=True),
        "ke_growth": F(1e6, 1.0, doc="stop when kinetic energy grows by this factor over 100 steps"),
        "mach_max": F(0.1, 0.0, 1.0, lo_open=True,
                      doc="largest Mach number v_max / c0 accepted before the run starts"),
        "min_particles_per_diameter": F(4.0, 1.0, 1000.0,
                                        doc="coarsest grain resolution accepted (equivalent D / dp; "
                                            "a warning below 8)"),
    }),
}


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def resolve_scene(raw) -> dict:
    """Fill defaults and validate; returns the resolved scene dict or raises ConfigError."""
    if not isinstance(raw, dict):
        raise ConfigError(f"scene file: must be a mapping at the top level, got {type(raw).__name__}")
    name = raw.get("scene")
    if not isinstance(name, str) or name not in SCHEMAS:
        raise ConfigError(f"scene: must be one of {', '.join(sorted(SCHEMAS))}, got {name!r}")
    mod = SCHEMAS[name]
    fields = {"scene": S(name, tuple(SCHEMAS))}
    fields.update(COMMON)
    fields["params"] = mod.PARAMS
    fields["meta"] = Section({}, open_keys=True)
    top = Section(fields)
    merged = deep_merge(getattr(mod, "DEFAULTS", {}), raw)
    resolved = top.resolve("", merged)
    sph = resolved["sph"]
    if sph["viscous_dt_factor"] is None:
        sph["viscous_dt_factor"] = default_kappa(sph["viscosity"])
    if hasattr(mod, "check"):
        mod.check(resolved)
    return resolved


def parse_override(text: str):
    """'a.b.c=value' -> (['a','b','c'], value parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected key.sub=value")
    key, val = text.split("=", 1)
    path = [p for p in key.strip().split(".") if p]
    if not path:
        raise ConfigError(f"--set {text}: empty key")
    try:
        value = safe_yaml.load(val, f"--set {key.strip()}")
    except safe_yaml.YamlRefused as e:
        raise ConfigError(str(e)) from None
    except yaml.YAMLError:
        value = val
    return path, value


def apply_overrides(raw: dict, overrides) -> dict:
    raw = copy.deepcopy(raw)
    for text in overrides or []:
        path, value = parse_override(text)
        node = raw
        for p in path[:-1]:
            if not isinstance(node.get(p), dict):
                node[p] = {}
            node = node[p]
        node[path[-1]] = value
    return raw


def load_yaml(path) -> dict:
    try:
        with open(path) as fh:
            data = safe_yaml.load(fh.read(), str(path))
    except safe_yaml.YamlRefused as e:
        raise ConfigError(str(e)) from None
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a text (UTF-8) file ({e.reason} at byte {e.start})") from None
    except OSError as e:  # a directory, no permission, ...
        raise ConfigError(f"{path}: cannot read ({e.strerror or e})") from None
    except yaml.YAMLError as e:
        msg = str(e).replace("\n", " ")
        raise ConfigError(f"{path}: not valid YAML ({msg})") from None
    return data if data is not None else {}


def load_scene_file(path, overrides=()) -> dict:
    raw = load_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: must be a mapping at the top level")
    return resolve_scene(apply_overrides(raw, overrides))


def physics_part(resolved: dict) -> dict:
    """The keys that change the numbers a run produces (output and backend excluded)."""
    return {k: v for k, v in resolved.items() if k not in ("output", "backend", "meta")}


def scene_hash(resolved: dict, n: int = 12) -> str:
    blob = json.dumps(physics_part(resolved), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:n]


def dump_yaml(resolved: dict) -> str:
    return yaml.safe_dump(resolved, sort_keys=False, default_flow_style=None)
