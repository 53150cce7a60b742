"""The DEM, resampled onto the tiles' longitude/latitude sample grids.

The DEM is read once into float32 (NaN = no data) with a pyramid of 2x2 means beside it, so a
tile at any level reads pixels about as large as its samples: parent tiles come from the DEM
(a resampled copy), never from their children. A tile sample is transformed from WGS 84
longitude/latitude into the DEM's CRS with pyproj and then to pixel coordinates by the inverse
of the raster's affine transform. It is valid when the pixel it falls in is (a no-data pixel
gives no sample, so no vertex and no face), and its height is the bilinear interpolation of the
valid pixel centres around it (weights renormalised; heights as in the DEM, no geoid).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError, ParameterError
from ..export import tms as scheme

#: Rows read at a time when loading the DEM (bounds the float64 copy a read makes).
READ_ROWS = 1024


@dataclass
class Dem:
    """A DEM ready to be sampled.

    Attributes
    ----------
    pyramid : list of ndarray, float32
        Level 0 is the DEM (NaN = no data); level k + 1 averages 2x2 pixels of level k (a pixel
        is valid when any of its four is).
    transform : tuple of 6 floats
        The raster's affine ``(a, b, c, d, e, f)`` at pixel corners.
    crs_wkt : str
    geographic : bool
        The CRS is WGS 84 longitude/latitude (no reprojection needed).
    bounds : (west, south, east, north)
        Degrees: the raster's extent in WGS 84.
    pixel_degrees : float
        The smaller side of a pixel at the DEM's centre, as an arc in degrees.
    h_range : (float, float)
        Lowest and highest valid height.
    """

    pyramid: list
    transform: tuple
    crs_wkt: str
    geographic: bool
    bounds: tuple
    pixel_degrees: float
    h_range: tuple
    path: str = ""


def read_dem(path) -> Dem:
    """Read a DEM any CRS rasterio knows, band 1, no-data honoured.

    Raises
    ------
    InputError
        No CRS, no valid pixel, or a DEM across the antimeridian or a pole.
    """
    from ..tiles.source import open_source

    # the tileset reprojects to longitude/latitude itself: geographic DEMs are welcome
    src = open_source(path, kind="height", allow_geographic=True)
    if src.transform is None or src.crs is None:
        raise InputError(path, "a terrain tileset needs a georeferenced DEM with a CRS")
    H, W = src.shape
    z = np.empty((H, W), dtype=np.float32)
    for r0 in range(0, H, READ_ROWS):
        r1 = min(H, r0 + READ_ROWS)
        block, _ = src.read((r0, r1, 0, W))
        z[r0:r1] = block
    if not np.isfinite(z).any():
        raise InputError(path, "the DEM has no valid pixel")
    wkt = src.crs.wkt
    geographic = src.crs.epsg == 4326
    t = tuple(float(v) for v in src.transform)
    to_ll = _transformer(wkt, inverse=True)
    # the raster's outline, densified: a projected edge is curved in longitude/latitude
    s = np.linspace(0.0, 1.0, 65)
    cols = np.r_[s * W, np.full(65, W), s[::-1] * W, np.zeros(65)]
    rows = np.r_[np.zeros(65), s * H, np.full(65, H), s[::-1] * H]
    lon, lat = _pixel_to_lonlat(t, to_ll, cols, rows)
    if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
        raise InputError(path, "the DEM's corners do not map to longitude/latitude")
    if lon.max() - lon.min() > 180 or lon.max() > 180 or lon.min() < -180:
        raise InputError(path, "the DEM crosses the antimeridian; split it there first")
    if lat.max() > 90 or lat.min() < -90:
        raise InputError(path, "the DEM covers a pole, which this scheme cannot tile")
    bounds = (float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max()))
    cl, cr = np.array([W / 2, W / 2 + 1, W / 2]), np.array([H / 2, H / 2, H / 2 + 1])
    plon, plat = _pixel_to_lonlat(t, to_ll, cl, cr)
    k = math.cos(math.radians(plat[0]))
    side = [math.hypot((plon[i] - plon[0]) * k, plat[i] - plat[0]) for i in (1, 2)]
    lo, hi = float(np.nanmin(z)), float(np.nanmax(z))
    return Dem(pyramid(z), t, wkt, geographic, bounds, float(min(side)), (lo, hi), path=str(path))


def pyramid(z: np.ndarray) -> list:
    """``[z, z/2, z/4, ...]`` by NaN-aware 2x2 means, down to a few pixels."""
    out = [z]
    while min(out[-1].shape) > 2:
        a = out[-1]
        H, W = a.shape
        p = np.full((H + H % 2, W + W % 2), np.nan, dtype=np.float32)
        p[:H, :W] = a
        blocks = p.reshape(p.shape[0] // 2, 2, p.shape[1] // 2, 2)
        ok = np.isfinite(blocks)
        total = np.where(ok, blocks, 0).sum(axis=(1, 3), dtype=np.float64)
        count = ok.sum(axis=(1, 3))
        with np.errstate(invalid="ignore", divide="ignore"):
            out.append(np.where(count > 0, total / count, np.nan).astype(np.float32))
    return out


def pyramid_level(dem: Dem, level: int) -> int:
    """The coarsest pyramid level whose pixels are no larger than the tile's samples."""
    step = scheme.tile_degrees(level) / scheme.CELLS
    k = int(math.floor(math.log2(max(step / dem.pixel_degrees, 1.0))))
    return min(k, len(dem.pyramid) - 1)


@functools.lru_cache(maxsize=8)
def _transformer(wkt: str, inverse: bool = False):
    """pyproj transformer WGS 84 lon/lat -> the DEM's x/y (``inverse``: back)."""
    import pyproj

    crs = pyproj.CRS.from_wkt(wkt)
    a, b = ("EPSG:4326", crs) if not inverse else (crs, "EPSG:4326")
    return pyproj.Transformer.from_crs(a, b, always_xy=True)


def _pixel_to_lonlat(t, to_ll, cols, rows):
    a, b, c, d, e, f = t
    x = a * cols + b * rows + c
    y = d * cols + e * rows + f
    return to_ll.transform(x, y)


def lonlat_to_pixel(t, wkt: str, lon, lat) -> tuple[np.ndarray, np.ndarray]:
    """Fractional (col, row) at pixel corners of longitude/latitude points (NaN if unmapped)."""
    x, y = _transformer(wkt).transform(lon, lat)
    a, b, c, d, e, f = t
    det = a * e - b * d
    dx, dy = np.asarray(x) - c, np.asarray(y) - f
    col = (e * dx - b * dy) / det
    row = (-d * dx + a * dy) / det
    bad = ~(np.isfinite(col) & np.isfinite(row))
    return np.where(bad, np.nan, col), np.where(bad, np.nan, row)


@dataclass
class Crop:
    """The pixels of one pyramid level a tile needs (what a worker gets)."""

    array: np.ndarray  # float32, NaN = no data
    r0: int
    c0: int
    k: int  # pyramid level: a pixel is 2**k DEM pixels a side
    shape0: tuple  # (H, W) of pyramid level k (a sample beyond it is no data)


def crop_for(dem: Dem, level: int, x: int, y: int) -> Crop | None:
    """The window of the right pyramid level under tile ``level/x/y``; None when the tile and
    the DEM do not meet."""
    k = pyramid_level(dem, level)
    a = dem.pyramid[k]
    w, s, e, n = scheme.rectangle(level, x, y)
    W0, S0, E0, N0 = dem.bounds
    w, s, e, n = max(w, W0), max(s, S0), min(e, E0), min(n, N0)
    if w >= e or s >= n:
        return None
    t = np.linspace(0.0, 1.0, 33)
    lon = np.r_[w + t * (e - w), np.full(33, e), e - t * (e - w), np.full(33, w)]
    lat = np.r_[np.full(33, n), n - t * (n - s), np.full(33, s), s + t * (n - s)]
    col, row = lonlat_to_pixel(dem.transform, dem.crs_wkt, lon, lat)
    f = float(1 << k)
    col, row = col / f, row / f
    if not np.isfinite(col).any():
        return None
    H, W = a.shape
    c0 = int(np.clip(math.floor(np.nanmin(col)) - 2, 0, W))
    c1 = int(np.clip(math.ceil(np.nanmax(col)) + 2, 0, W))
    r0 = int(np.clip(math.floor(np.nanmin(row)) - 2, 0, H))
    r1 = int(np.clip(math.ceil(np.nanmax(row)) + 2, 0, H))
    if c0 >= c1 or r0 >= r1:
        return None
    return Crop(np.ascontiguousarray(a[r0:r1, c0:c1]), r0, c0, k, (H, W))


def sample_tile(crop: Crop | None, transform, wkt, level, x, y, bounds):
    """The tile's sample grid: heights (CELLS + 1, CELLS + 1) float64 (NaN = no data), rows
    from the north, and the valid mask.

    Every sample is computed from its own longitude/latitude and the pixels around it only, so
    a sample on an edge gets bit-identical heights in the two tiles that share it.
    """
    n1 = scheme.CELLS + 1
    z = np.full((n1, n1), np.nan)
    if crop is None:
        return z, np.zeros((n1, n1), dtype=bool)
    lons, lats = scheme.sample_lonlat(level, x, y)
    lon, lat = np.meshgrid(lons, lats)
    W0, S0, E0, N0 = bounds
    near = (lon >= W0) & (lon <= E0) & (lat >= S0) & (lat <= N0)
    if not near.any():
        return z, np.zeros((n1, n1), dtype=bool)
    col, row = lonlat_to_pixel(transform, wkt, lon[near], lat[near])
    f = float(1 << crop.k)
    col, row = col / f, row / f  # corner coordinates at the pyramid level
    H, W = crop.shape0
    inside = np.isfinite(col) & (col >= 0) & (col < W) & (row >= 0) & (row < H)
    vals = np.full(col.shape, np.nan)
    a = crop.array
    ci, ri = np.floor(col[inside]).astype(np.int64), np.floor(row[inside]).astype(np.int64)
    # the pixel the sample falls in must be data (and in the crop, which has a margin)
    lc, lr = ci - crop.c0, ri - crop.r0
    ok = (lc >= 0) & (lc < a.shape[1]) & (lr >= 0) & (lr < a.shape[0])
    own = np.full(lc.shape, np.nan, dtype=np.float64)
    own[ok] = a[lr[ok], lc[ok]]
    # bilinear between the pixel centres around the sample (centre coordinates: -0.5)
    cc, rr = col[inside] - 0.5, row[inside] - 0.5
    j0, i0 = np.floor(cc).astype(np.int64), np.floor(rr).astype(np.int64)
    fc, fr = cc - j0, rr - i0
    num = np.zeros(cc.shape)
    den = np.zeros(cc.shape)
    for di, dj, wgt in ((0, 0, (1 - fr) * (1 - fc)), (0, 1, (1 - fr) * fc),
                        (1, 0, fr * (1 - fc)), (1, 1, fr * fc)):  # fmt: skip
        i, j = i0 + di - crop.r0, j0 + dj - crop.c0
        good = (i >= 0) & (i < a.shape[0]) & (j >= 0) & (j < a.shape[1])
        h = np.full(cc.shape, np.nan)
        h[good] = a[i[good], j[good]]
        use = np.isfinite(h) & (wgt > 0)
        num[use] += wgt[use] * h[use]
        den[use] += wgt[use]
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(np.isfinite(own) & (den > 0), num / den, np.nan)
    vals[inside] = v
    z[near] = vals
    return z, np.isfinite(z)


def check_max_zoom(max_zoom) -> int | None:
    """Validated ``--max-zoom``."""
    if max_zoom is None:
        return None
    if isinstance(max_zoom, bool) or int(max_zoom) != max_zoom or not 0 <= max_zoom <= 24:
        raise ParameterError(f"--max-zoom must be a whole number 0..24, got {max_zoom!r}")
    return int(max_zoom)
