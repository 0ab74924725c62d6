"""The dimensionless numbers of a suspension case, written once: the scene records them in the
run's info, the campaign derives them for its tables before anything runs."""
from __future__ import annotations


def bagnold(phi: float, density_ratio: float, Re_p: float) -> float:
    """Eq. (18): Ba = phi / (1 - phi) * (rho_s / rho_f) * Re_p."""
    return phi / (1.0 - phi) * density_ratio * Re_p
