"""θ-periodic grids: the triangulation of a full-turn cylindrical scan lives on the cylinder.

Column c of an (H, W) periodic grid is the neighbour of columns c - 1 and c + 1 modulo W. A
triangle of the mesh is a triple of vertex indices; its geometry is its *minimal unwrap*: each
vertex column is shifted by a multiple of W so that it lies within W/2 of the first vertex's
(:func:`unwrap_columns`). Every triangle of a periodic triangulation spans less than half the
turn, so the unwrap is unambiguous.

Files by job: ``triangulate`` (the periodic Delaunay triangulation through a ghost band, the
fixed points of a periodic problem), ``raster`` (Eq. (1) over the cylinder, each grid point
once).
"""

from __future__ import annotations

from .raster import periodic_rasterize
from .triangulate import (
    PeriodicTriangulationError,
    periodic_delaunay,
    periodic_fixed_points,
    seam_mask,
    unwrap_columns,
)

__all__ = [
    "PeriodicTriangulationError",
    "periodic_delaunay",
    "periodic_fixed_points",
    "periodic_rasterize",
    "seam_mask",
    "unwrap_columns",
]
