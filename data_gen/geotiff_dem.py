"""A seeded georeferenced DEM as GIS tools write it: int16 metres, a -32768 no-data value,
UTM zone 33N (EPSG:32633), 30 m pixels, an upper-left corner far from the zone's origin.

:func:`dem` returns the arrays, :func:`write` a GeoTIFF of them (through rasterio). Run
``python data_gen/geotiff_dem.py OUT.tif`` to write one.
"""

from __future__ import annotations

import numpy as np

NODATA = -32768
#: Upper-left corner (x, y) of the raster in metres, and the pixel size.
CORNER = (512_345.25, 5_123_456.75)
PIXEL = 30.0


def dem(H: int = 48, W: int = 64, seed: int = 0):
    """(z int16 (H, W) with NODATA voids, valid bool (H, W), transform (a, b, c, d, e, f)).

    Heights are smooth hills of 200-900 m; the voids are a 6x9 block and 2 % scattered pixels.
    """
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W] / max(H, W)
    z = 200 + 120 * xx * 3 + 150 * np.sin(5 * yy) * np.cos(4 * xx)
    for _ in range(8):
        cy, cx, w, a = rng.random(4)
        z += 250 * a * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (0.005 + 0.03 * w))
    z = np.rint(z).astype(np.int16)
    valid = np.ones((H, W), dtype=bool)
    valid[10:16, 20:29] = False
    valid[rng.random((H, W)) < 0.02] = False
    for r, c in ((0, 0), (0, W - 1), (H - 1, 0), (H - 1, W - 1)):
        valid[r, c] = True
    z[~valid] = NODATA
    transform = (PIXEL, 0.0, CORNER[0], 0.0, -PIXEL, CORNER[1])
    return z, valid, transform


def write(path, z, transform, crs="EPSG:32633", nodata=NODATA, units="metre") -> None:
    """Write band 1 of a GeoTIFF (``crs`` None: no CRS; ``transform`` None: none)."""
    import rasterio
    from rasterio.transform import Affine

    profile = dict(driver="GTiff", height=z.shape[0], width=z.shape[1], count=1, dtype=z.dtype)
    if transform is not None:
        profile["transform"] = Affine(*transform)
    if crs is not None:
        profile["crs"] = crs
    if nodata is not None:
        profile["nodata"] = nodata
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z, 1)
        if units:
            ds.set_band_unit(1, units)


if __name__ == "__main__":
    import sys

    z, valid, t = dem()
    write(sys.argv[1] if len(sys.argv) > 1 else "dem_utm33.tif", z, t)
    print(f"{z.shape} int16, {int((~valid).sum())} voids, corner {CORNER}")
