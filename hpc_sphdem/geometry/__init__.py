"""Grain geometry: shapes, lattice discretisation, DEM clumps and random packings.

* :mod:`.shapes`  -- ``Disk``, ``Ellipse``, ``Sunflower``, ``Polygon`` and ``make_shape``
* :mod:`.lattice` -- ``fill_shape`` (grain particles on the SPH lattice), ``body_frame``
* :mod:`.clumps`  -- ``clump_spheres`` (DEM contact spheres along the outline)
* :mod:`.packing` -- ``pack`` (non-overlapping random initial configurations)

``packing`` needs numba; it is imported lazily so that the pure-numpy parts stay cheap.
"""
from .clumps import clump_quality, clump_spheres
from .lattice import body_frame, fill_shape, lattice_indices, world_frame
from .shapes import Disk, Ellipse, Polygon, Shape, Sunflower, convex_hull, make_shape

__all__ = [
    "Shape", "Disk", "Ellipse", "Sunflower", "Polygon", "make_shape", "convex_hull",
    "fill_shape", "lattice_indices", "body_frame", "world_frame",
    "clump_spheres", "clump_quality",
    "pack", "PackingError", "max_packable_fraction",
]


def __getattr__(name):
    if name in ("pack", "PackingError", "max_packable_fraction"):
        from . import packing

        return getattr(packing, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
