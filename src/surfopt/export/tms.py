"""The TMS geodetic tiling scheme Cesium reads (EPSG:4326, two tiles at level 0).

Level ``L`` has ``2**(L+1)`` columns and ``2**L`` rows of square tiles ``180 / 2**L`` degrees
wide; TMS numbers rows from the south (y = 0 at the south pole). Each tile is sampled on a grid of
``CELLS + 1`` points a side whose first and last rows and columns lie on the tile's edges, so
two neighbours sample their common edge at the same longitudes and latitudes.
"""

from __future__ import annotations

import math

import numpy as np

#: Cells of a tile's sample grid a side. 32767 (the largest quantized coordinate) is 151 * 217,
#: so every sample has an exact integer quantized position (u = 151 * col): the vertices Cesium
#: decodes sit exactly on the samples the error was measured at.
CELLS = 217
#: Quantized units per cell.
UNITS_PER_CELL = 32767 // CELLS
#: WGS 84 semi-major axis (Cesium's ``Ellipsoid.WGS84.maximumRadius``), metres.
WGS84_A = 6378137.0
#: Cesium's ``TerrainProvider.heightmapTerrainQuality``.
HEIGHTMAP_TERRAIN_QUALITY = 0.25
#: The heightmap width Cesium's ``CesiumTerrainProvider`` assumes for quantized-mesh tiles.
HEIGHTMAP_WIDTH = 65
#: The deepest level this writer makes (quantized positions run out of precision well before).
MAX_LEVEL = 24

assert CELLS * UNITS_PER_CELL == 32767


def level_error(level: int) -> float:
    """Cesium's ``getLevelMaximumGeometricError(level)`` for this scheme, in metres.

    ``CesiumTerrainProvider`` sets its level-zero error with
    ``TerrainProvider.getEstimatedLevelZeroGeometricErrorForAHeightmap(ellipsoid, 65, 2)``,
    ``maximumRadius * 2 pi * 0.25 / (65 * 2)``, and halves it per level.

    Examples
    --------
    >>> round(level_error(0), 1), round(level_error(11), 2)
    (77067.34, 37.63)
    """
    zero = WGS84_A * 2 * math.pi * HEIGHTMAP_TERRAIN_QUALITY / (HEIGHTMAP_WIDTH * 2)
    return zero / (1 << int(level))


def tiles_at(level: int) -> tuple[int, int]:
    """(columns, rows) of the scheme at ``level``."""
    return 2 << level, 1 << level


def tile_degrees(level: int) -> float:
    """Width and height of a tile at ``level``, degrees."""
    return 180.0 / (1 << level)


def rectangle(level: int, x: int, y: int) -> tuple[float, float, float, float]:
    """(west, south, east, north) in degrees of TMS tile ``level/x/y`` (y from the south)."""
    d = tile_degrees(level)
    return (-180.0 + x * d, -90.0 + y * d, -180.0 + (x + 1) * d, -90.0 + (y + 1) * d)


def sample_lonlat(level: int, x: int, y: int) -> tuple[np.ndarray, np.ndarray]:
    """Longitudes (CELLS + 1,) west to east and latitudes (CELLS + 1,) north to south of the
    tile's sample grid, degrees.

    Both are computed from global sample indices, so a sample on a common edge gets the same
    float in both neighbours.
    """
    step = tile_degrees(level) / CELLS
    cols = x * CELLS + np.arange(CELLS + 1)
    rows_from_north = ((1 << level) - 1 - y) * CELLS + np.arange(CELLS + 1)
    return -180.0 + cols * step, 90.0 - rows_from_north * step


def tiles_over(level: int, bounds) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1), inclusive, of the tiles at ``level`` whose interior meets ``bounds``
    ``(west, south, east, north)`` in degrees."""
    west, south, east, north = bounds
    d = tile_degrees(level)
    nx, ny = tiles_at(level)
    x0 = int(np.clip(math.floor((west + 180.0) / d), 0, nx - 1))
    x1 = int(np.clip(math.ceil((east + 180.0) / d) - 1, x0, nx - 1))
    y0 = int(np.clip(math.floor((south + 90.0) / d), 0, ny - 1))
    y1 = int(np.clip(math.ceil((north + 90.0) / d) - 1, y0, ny - 1))
    return x0, y0, x1, y1


def available_ranges(max_zoom: int, bounds) -> list[list[dict]]:
    """layer.json's ``available``: per level, the TMS ranges of the tiles written.

    Level 0 always holds both tiles (Cesium needs the roots); below it, the tiles that meet the
    DEM's bounds. A child is listed only when it meets the bounds, so at the DEM's borders a
    parent has just the children that hold data and Cesium draws the rest from the parent.
    """
    out = [[{"startX": 0, "startY": 0, "endX": 1, "endY": 0}]]
    for level in range(1, max_zoom + 1):
        x0, y0, x1, y1 = tiles_over(level, bounds)
        out.append([{"startX": x0, "startY": y0, "endX": x1, "endY": y1}])
    return out


def tile_list(max_zoom: int, bounds) -> list[tuple[int, int, int]]:
    """Every (level, x, y) of the tileset, level by level."""
    out = []
    for level, ranges in enumerate(available_ranges(max_zoom, bounds)):
        for r in ranges:
            for x in range(r["startX"], r["endX"] + 1):
                for y in range(r["startY"], r["endY"] + 1):
                    out.append((level, x, y))
    return out


def max_zoom_for(pixel_degrees: float) -> int:
    """The shallowest level whose samples are at least as dense as the DEM's pixels.

    Parameters
    ----------
    pixel_degrees : float
        The DEM pixel's smaller side, as an arc in degrees of a great circle.
    """
    if not pixel_degrees > 0:
        return 0
    level = math.ceil(math.log2(180.0 / (CELLS * pixel_degrees)))
    return int(np.clip(level, 0, MAX_LEVEL))


def smallest_tile(bounds) -> tuple[int, int, int, tuple]:
    """(level, x, y, (west, south, east, north)) of the deepest TMS tile holding ``bounds``."""
    level, x, y = 0, 0, 0
    for lv in range(MAX_LEVEL + 1):
        x0, y0, x1, y1 = tiles_over(lv, bounds)
        if (x0, y0) != (x1, y1):
            break
        level, x, y = lv, x0, y0
    return level, x, y, rectangle(level, x, y)
