"""Rasters of any size: tiles that share their borders, meshed apart, stitched into one mesh.

:func:`~surfopt.tiles.pipeline.mesh_tiled` is the entry point; :mod:`~surfopt.tiles.source`
reads windows, :mod:`~surfopt.tiles.plan` cuts the grid, :mod:`~surfopt.tiles.borders` chooses
the shared vertices, :mod:`~surfopt.tiles.work` meshes one tile, :mod:`~surfopt.tiles.executor`
runs tiles on a local pool or Dask.
"""

from .executor import TileError, TileExecutor
from .pipeline import TiledMesh, mesh_tiled
from .plan import DEFAULT_TILE_SIZE, TilePlan
from .source import RasterSource, array_source, open_source

__all__ = [
    "DEFAULT_TILE_SIZE",
    "RasterSource",
    "TileError",
    "TileExecutor",
    "TilePlan",
    "TiledMesh",
    "array_source",
    "mesh_tiled",
    "open_source",
]
