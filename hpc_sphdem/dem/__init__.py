"""DEM contacts of rigid clump-of-spheres grains.

* :mod:`.law`       the contact law as plain, device-compatible scalar functions (Eqs. 8-16)
* :mod:`.cpu`       their ``numba.njit`` builds
* :mod:`.damping`   alpha(e) for the clipped damped Hertz contact (c_n = alpha sqrt(M* k_n))
* :mod:`.contacts`  ``dem_forces``: detection, forces, torques, stresslets, tangential history
* :mod:`.two_body`  a DEM-only integrator (tests, the ``collision`` scene)
"""

from .contacts import dem_forces, dem_forces_nb, empty_history
from .damping import alpha_from_restitution

__all__ = ["dem_forces", "dem_forces_nb", "empty_history", "alpha_from_restitution"]
