"""ParticleSet: the owned particles of one rank as a structure of arrays."""
from __future__ import annotations

import numpy as np

# the particle kind codes, written here only (kernels/rows.py and every backend import them)
FLUID, WALL, GRAIN = 0, 1, 2

# field name -> dtype; every array has the particle count as its first axis
FIELDS = {
    "x": np.float64, "y": np.float64, "vx": np.float64, "vy": np.float64,
    "rho": np.float64,   # fluid density (solids: recomputed from their extrapolated pressure)
    "mass": np.float64,  # fluid: rho0 dp^2; solids: 0 (their SPH mass is rho_s_extrap * vol)
    "vol": np.float64,   # dp^2 at set-up
    "kind": np.int8,     # FLUID, WALL, GRAIN
    "body": np.int32,    # wall id or grain id; -1 for fluid
    "gid": np.int64,     # global id, stable over the run (output is sorted by it)
    "bx": np.float64, "by": np.float64,  # solids: body-frame offset (grains) or 0
    "spin": np.float64,  # fluid: particle spin of the spin viscous form [1/s]; else 0
}


class ParticleSet:
    def __init__(self, arrays: dict):
        n = len(arrays["x"])
        self.a = {}
        for k, dt in FIELDS.items():
            v = arrays.get(k)
            if v is None:
                v = np.zeros(n, dtype=dt)
                if k == "body":
                    v[:] = -1
            self.a[k] = np.ascontiguousarray(v, dtype=dt)
            if len(self.a[k]) != n:
                raise ValueError(f"particle field {k} has {len(self.a[k])} rows, expected {n}")

    def __getattr__(self, k):
        try:
            return self.__dict__["a"][k]
        except KeyError:
            raise AttributeError(k) from None

    def __len__(self):
        return len(self.a["x"])

    def replace(self, arrays: dict):
        self.a = {k: np.ascontiguousarray(arrays[k], dtype=FIELDS[k]) for k in FIELDS}

    def count(self, kind):
        return int(np.count_nonzero(self.a["kind"] == kind))

    @staticmethod
    def concat(parts):
        parts = [p for p in parts if p is not None and len(p["x"])]
        out = {}
        for k, dt in FIELDS.items():
            vals = [np.asarray(p[k], dtype=dt) if k in p else
                    (np.full(len(p["x"]), -1, dt) if k == "body" else np.zeros(len(p["x"]), dt))
                    for p in parts]
            out[k] = np.concatenate(vals) if vals else np.zeros(0, dt)
        out["gid"] = np.arange(len(out["x"]), dtype=np.int64)
        return ParticleSet(out)
