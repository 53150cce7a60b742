"""GeoTIFF and the other rasters GDAL opens (through rasterio): heights, no-data, georeferencing.

A band is read with its no-data value and its mask honoured: the GDAL no-data tag of a plain
TIFF (``GDAL_NODATA``, e.g. -32768 in int16 DEMs), an internal or sidecar mask, an alpha band.
When the raster is georeferenced (a CRS or a non-identity transform), the surface keeps the
affine transform and the CRS: grid point (row, col) is the pixel centre
``transform * (col + 0.5, row + 0.5)``.

A geographic CRS (longitude/latitude in degrees) is refused unless ``allow_geographic`` (x, y
would be degrees beside heights in metres), or reprojected with ``to_crs`` (for example the UTM
zone, ``"EPSG:32633"``) by bilinear resampling onto a grid of the same size in pixels.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..grid import CRSInfo

#: Extensions read through rasterio besides .tif/.tiff (GDAL raster formats that hold heights).
GDAL_EXTENSIONS = (".vrt", ".asc", ".img", ".hgt", ".dem")
TIFF_EXTENSIONS = (".tif", ".tiff")


class UnreadableRaster(InputError):
    """GDAL cannot open the file at all (a caller may try another decoder)."""


@dataclass(frozen=True)
class Band:
    """One raster band as read from a file.

    Attributes
    ----------
    data : ndarray of shape (H, W)
        The stored values, in the file's dtype.
    valid : ndarray of shape (H, W), bool
        False at no-data (the no-data value, the mask, NaN).
    transform : (a, b, c, d, e, f) or None
        None when the raster is not georeferenced (no CRS, identity transform).
    crs : CRSInfo or None
    z_units : str or None
        The band's unit (``"metre"``, ``"ft"``, ...) when the file names it.
    nodata : float or None
        The no-data value the file declares.
    """

    data: np.ndarray
    valid: np.ndarray
    transform: tuple[float, ...] | None
    crs: CRSInfo | None
    z_units: str | None
    nodata: float | None


def crs_info(crs) -> CRSInfo:
    """A :class:`~surfopt.grid.CRSInfo` from a rasterio or pyproj CRS (or anything pyproj reads)."""
    import pyproj

    p = pyproj.CRS.from_user_input(crs.to_wkt() if hasattr(crs, "to_wkt") else crs)
    units = None
    if p.axis_info:
        units = p.axis_info[0].unit_name
    return CRSInfo(
        wkt=p.to_wkt(),
        epsg=p.to_epsg(),
        name=p.name,
        geographic=bool(p.is_geographic),
        units=units,
    )


def parse_crs(text) -> CRSInfo:
    """``"EPSG:32633"``, ``"32633"``, a WKT or PROJ string -> CRSInfo (ParameterError if unknown)."""
    import pyproj

    value = str(text).strip()
    if value.isdigit():
        value = f"EPSG:{value}"
    try:
        return crs_info(pyproj.CRS.from_user_input(value))
    except pyproj.exceptions.CRSError:
        raise ParameterError(f"--to-crs: unknown CRS {text!r} (give e.g. EPSG:32633)") from None


def _is_identity(t) -> bool:
    return tuple(t)[:6] == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


def read_band(path: Path, *, to_crs=None, allow_geographic: bool = False) -> Band:
    """Band 1 of a raster, with no-data, georeferencing and (optionally) reprojection.

    Parameters
    ----------
    path : Path
    to_crs : str or CRSInfo, optional
        Reproject onto this CRS (bilinear; no-data stays no-data).
    allow_geographic : bool
        Accept a geographic CRS as it is (x, y in degrees).

    Returns
    -------
    Band

    Raises
    ------
    InputError
        The file cannot be opened, or its CRS is geographic and neither option was given.
    """
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(path) as ds:
                masked = ds.read(1, masked=True)
                if ds.count >= 3 and ds.colorinterp[0].name in ("red", "palette"):
                    rgb = ds.read([1, 2, 3])
                    if not (rgb == rgb[:1]).all():
                        raise InputError(
                            path,
                            f"is a colour image ({ds.count} bands); a height image has one",
                        )
                transform = tuple(ds.transform)[:6]
                crs = ds.crs
                nodata = ds.nodata
                units = (ds.units[0] or None) if ds.units else None
    except RasterioIOError as exc:
        raise UnreadableRaster(path, f"cannot be read as a raster ({_short(exc)})") from exc
    data = np.ma.getdata(masked)
    valid = ~np.ma.getmaskarray(masked)
    if np.issubdtype(data.dtype, np.floating):
        # NaN is no data; an undeclared inf stays for the importer to refuse (heights) or
        # drop (range images, whose no-data rule names it)
        valid &= ~np.isnan(data)
    georef = crs is not None or not _is_identity(transform)
    info = crs_info(crs) if crs is not None else None
    band = Band(
        data=data,
        valid=valid,
        transform=transform if georef else None,
        crs=info,
        z_units=units,
        nodata=None if nodata is None else float(nodata),
    )
    if to_crs is not None:
        if info is None:
            raise InputError(path, "has no CRS, so --to-crs cannot reproject it")
        target = to_crs if isinstance(to_crs, CRSInfo) else parse_crs(to_crs)
        if target.geographic and not allow_geographic:
            raise InputError(
                path,
                f"--to-crs {to_crs} is a geographic CRS ({target.name}): x, y would be degrees "
                "beside heights in metres; choose a projected CRS (e.g. the UTM zone) or keep "
                "degrees with --allow-geographic",
            )
        if np.issubdtype(data.dtype, np.floating) and np.isinf(data[valid]).any():
            # the warp would smear an inf into its neighbours and call them all no data
            raise InputError(
                path, "holds infinite heights; heights must be finite (NaN marks no data)"
            )
        return _reproject(path, band, target)
    if info is not None and info.geographic and not allow_geographic:
        raise InputError(
            path,
            f"has a geographic CRS ({info.name}): x, y would be degrees beside heights in "
            "metres; reproject with --to-crs EPSG:... (e.g. the UTM zone) or keep degrees "
            "with --allow-geographic",
        )
    return band


def _reproject(path: Path, band: Band, target: CRSInfo) -> Band:
    from rasterio.crs import CRS
    from rasterio.transform import Affine, array_bounds
    from rasterio.warp import Resampling, calculate_default_transform, reproject

    H, W = band.data.shape
    src_crs = CRS.from_wkt(band.crs.wkt)
    dst_crs = CRS.from_wkt(target.wkt)
    src_t = Affine(*band.transform)
    # array_bounds gives (west, south, east, north), the (left, bottom, right, top) asked for.
    bounds = array_bounds(H, W, src_t)
    dst_t, dw, dh = calculate_default_transform(src_crs, dst_crs, W, H, *bounds)
    src = band.data.astype(np.float64)
    src[~band.valid] = np.nan
    dst = np.full((dh, dw), np.nan)
    reproject(
        src,
        dst,
        src_transform=src_t,
        src_crs=src_crs,
        src_nodata=np.nan,
        dst_transform=dst_t,
        dst_crs=dst_crs,
        dst_nodata=np.nan,
        resampling=Resampling.bilinear,
    )
    valid = np.isfinite(dst)
    if not valid.any():
        raise InputError(path, f"has no data left after reprojection to {target.name}")
    return Band(dst, valid, tuple(dst_t)[:6], target, band.z_units, band.nodata)


def _short(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:120]
