"""Large seeded fbm rasters written to disk (``.npy`` or GeoTIFF) for the tiling benchmarks.

``write_npy(path, size, seed)`` synthesises ``size x size`` fbm by spectral synthesis in
float32 (scipy.fft, about 5 bytes of scratch per grid point) and saves it. ``write_geotiff(path,
size, seed)`` writes a ``size x size`` float32 tiled GeoTIFF by 1024-row windows, built from a
``size/2`` fbm mirrored into four quadrants (continuous across the seams), so writing a 1 GB
file never holds more than the half-size field.

Run ``python data_gen/large_raster.py OUT.npy SIZE`` or ``OUT.tif SIZE``.
"""

from __future__ import annotations

import sys

import numpy as np


def fbm32(size: int, seed: int = 1, beta: float = 2.4) -> np.ndarray:
    """(size, size) float32 fractal terrain in [0, 100] (the spectrum of
    ``synthetic_terrain.fbm``, computed in single precision)."""
    import scipy.fft

    rng = np.random.default_rng(seed)
    fy = np.fft.fftfreq(size).astype(np.float32)[:, None]
    fx = np.fft.rfftfreq(size).astype(np.float32)[None, :]
    amp = np.hypot(fy, fx)
    amp[0, 0] = 1.0
    amp **= -beta / 2.0
    amp[0, 0] = 0.0
    spec = amp * (
        rng.standard_normal(amp.shape, dtype=np.float32)
        + 1j * rng.standard_normal(amp.shape, dtype=np.float32)
    ).astype(np.complex64)
    del amp, fx, fy
    z = scipy.fft.irfft2(spec, s=(size, size), workers=1).astype(np.float32)
    del spec
    z -= z.min()
    z *= 100.0 / z.max()
    return z


def write_npy(path, size: int, seed: int = 1) -> None:
    np.save(path, fbm32(size, seed))


def write_geotiff(path, size: int, seed: int = 1, block: int = 256) -> None:
    import rasterio
    from rasterio.transform import from_origin
    from rasterio.windows import Window

    half = fbm32(size // 2, seed)
    profile = dict(
        driver="GTiff", width=size, height=size, count=1, dtype="float32", nodata=-9999.0,
        tiled=True, blockxsize=block, blockysize=block,
        transform=from_origin(500000.0, 4000000.0, 1.0, 1.0), BIGTIFF="YES",
    )  # fmt: skip
    h = size // 2
    with rasterio.open(path, "w", **profile) as ds:
        for r0 in range(0, size, 1024):
            r1 = min(size, r0 + 1024)
            rows = np.arange(r0, r1)
            src_rows = np.where(rows < h, rows, 2 * h - 1 - rows)
            left = half[src_rows]
            ds.write(
                np.concatenate([left, left[:, ::-1]], axis=1),
                1,
                window=Window(0, r0, size, r1 - r0),
            )


if __name__ == "__main__":
    out, size = sys.argv[1], int(sys.argv[2])
    (write_geotiff if out.lower().endswith((".tif", ".tiff")) else write_npy)(out, size)
