"""CPU (Numba ``njit``) builds of the plain contact-law functions of :mod:`hpc_sphdem.dem.law`.

The same Python functions can be wrapped with ``numba.cuda.jit(device=True)`` for a GPU backend.
All are compiled lazily, with ``cache=True``, for float64 scalars only.
"""

import numba

from . import law

_jit = numba.njit(cache=True, fastmath=False)

effective_modulus = _jit(law.effective_modulus)
effective_radius = _jit(law.effective_radius)
effective_mass = _jit(law.effective_mass)
normal_stiffness = _jit(law.normal_stiffness)
normal_damping = _jit(law.normal_damping)
hertz_normal_force = _jit(law.hertz_normal_force)
tangential_coefficients = _jit(law.tangential_coefficients)
friction_cap = _jit(law.friction_cap)
tangential_force = _jit(law.tangential_force)
project_history = _jit(law.project_history)
hertz_contact_time = _jit(law.hertz_contact_time)
dt_dem = _jit(law.dt_dem)

__all__ = [
    "effective_modulus", "effective_radius", "effective_mass", "normal_stiffness",
    "normal_damping", "hertz_normal_force", "tangential_coefficients", "friction_cap",
    "tangential_force", "project_history", "hertz_contact_time", "dt_dem",
]
