"""Cesium quantized-mesh tilesets (TMS, EPSG:4326) of a DEM, every tile error-bounded.

:func:`~surfopt.terrain.tileset.build_tileset` is the entry point; :mod:`.scheme` is the tiling
scheme and Cesium's level errors, :mod:`.sample` resamples the DEM onto the tiles,
:mod:`.tile` meshes one tile within its bound, :mod:`.quantized` encodes and decodes tiles.
"""

from ..export.tms import level_error
from .quantized import decode_tile, encode_tile
from .tileset import build_tileset, plan_tileset

__all__ = ["build_tileset", "decode_tile", "encode_tile", "level_error", "plan_tileset"]
