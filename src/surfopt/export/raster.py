"""Georeferencing sidecars and rasters: the ``.prj`` of a mesh, the error map (``--error-map``)."""

from __future__ import annotations

import io

import numpy as np

from ..exceptions import ParameterError

#: Extensions ``--error-map`` writes.
ERROR_MAP_EXTENSIONS = (".tif", ".tiff", ".npy")


def prj_bytes(crs) -> bytes:
    """The ``.prj`` text of a CRS (ESRI WKT1 as GIS tools expect it; WKT2 when it has none).

    Parameters
    ----------
    crs : CRSInfo
    """
    import pyproj

    p = pyproj.CRS.from_wkt(crs.wkt)
    try:
        text = p.to_wkt("WKT1_ESRI")
    except pyproj.exceptions.CRSError:
        text = None
    return (text or crs.wkt).encode("utf-8")


def error_map_bytes(surface, error_map: np.ndarray, ext: str = ".tif") -> bytes:
    """The signed error ``z - mesh`` per grid point as a float32 raster, NaN where no data.

    Parameters
    ----------
    surface : GridSurface
        Its transform and CRS georeference the GeoTIFF (a plain one without them).
    error_map : ndarray of shape (H, W), float64
    ext : {".tif", ".tiff", ".npy"}
    """
    ext = ext.lower()
    if ext not in ERROR_MAP_EXTENSIONS:
        raise ParameterError(
            f"--error-map: unsupported type {ext!r}; use {' or '.join(ERROR_MAP_EXTENSIONS)}"
        )
    data = np.asarray(error_map, dtype=np.float32)
    if ext == ".npy":
        buf = io.BytesIO()
        np.save(buf, data)
        return buf.getvalue()
    import warnings

    from rasterio.crs import CRS
    from rasterio.errors import NotGeoreferencedWarning
    from rasterio.io import MemoryFile
    from rasterio.transform import Affine

    H, W = data.shape
    profile = dict(driver="GTiff", height=H, width=W, count=1, dtype="float32", nodata=np.nan)
    if surface.transform is not None:
        profile["transform"] = Affine(*surface.transform)
    if surface.crs is not None:
        profile["crs"] = CRS.from_wkt(surface.crs.wkt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with MemoryFile() as mem:
            with mem.open(**profile) as ds:
                ds.write(data, 1)
                if surface.z_units:
                    ds.set_band_unit(1, surface.z_units)
            return mem.read()
