"""Rasters read by windows: ``.npy`` by memory map, GeoTIFF/TIFF through rasterio, the rest whole.

A :class:`RasterSource` knows the raster's shape, dtype, no-data value and (for GeoTIFFs) its
affine transform, and reads a window ``(r0, r1, c0, c1)`` (half-open: rows ``r0 .. r1-1``) as
float64 heights with NaN where there is no data. It holds a path, not the pixels, so it pickles
small: a pool or Dask worker re-opens the file and reads only its own window.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..grid import CRSInfo, SurfaceFrame

#: Suffixes read by window; every other format is read whole by :func:`surfopt.io.read_surface`.
NPY_SUFFIXES = (".npy",)
TIFF_SUFFIXES = (".tif", ".tiff")


@dataclass
class RasterSource:
    """A raster to read by windows.

    Parameters
    ----------
    path : str, optional
        The file (``.npy`` or TIFF); None for an in-memory ``array``.
    shape : (int, int)
        (H, W) grid points.
    dtype : str
        Stored dtype.
    nodata : float, optional
        Stored value meaning no data (the file's tag, or ``--invalid``).
    z_scale : float
        Multiplies the heights.
    spacing : (float, float)
        (sy, sx) when there is no transform.
    transform : tuple of 6 floats, optional
        Affine ``(a, b, c, d, e, f)`` of a GeoTIFF: ``x = a col + b row + c``,
        ``y = d col + e row + f`` at pixel corners; grid point (r, c) sits at the pixel centre.
    crs : CRSInfo, optional
        The GeoTIFF's CRS (:func:`surfopt.io.geotiff.crs_info`).
    z_units : str, optional
        The band's unit, when the file names it.
    array : ndarray of shape (H, W), optional
        The whole raster, for inputs that cannot be read by window (PNG, ...).
    kind : str
        The importer's kind (only ``height`` is tiled).
    """

    path: str | None
    shape: tuple[int, int]
    dtype: str
    nodata: float | None = None
    z_scale: float = 1.0
    spacing: tuple[float, float] = (1.0, 1.0)
    transform: tuple | None = None
    crs: CRSInfo | None = None
    array: np.ndarray | None = field(default=None, repr=False)
    kind: str = "height"
    #: Global (row, col) of ``array[0, 0]`` (a crop made by :meth:`for_window`).
    offset: tuple[int, int] = (0, 0)
    z_units: str | None = None
    #: World (y, x) of grid point (0, 0), as :attr:`surfopt.grid.GridSurface.origin`.
    origin: tuple[float, float] = (0.0, 0.0)

    @property
    def frame(self) -> SurfaceFrame:
        """Where the raster sits in the world (the frame its :class:`GridSurface` would have):
        the tiled conversion maps, winds and reports its mesh through it."""
        origin = self.origin
        if self.transform is not None:  # the pixel centre of (0, 0), as the importer puts it
            a, b, c, d, e, f = self.transform
            origin = (d * 0.5 + e * 0.5 + f, a * 0.5 + b * 0.5 + c)
        return SurfaceFrame(
            self.kind,
            (int(self.shape[0]), int(self.shape[1])),
            tuple(float(v) for v in self.spacing),
            tuple(float(v) for v in origin),
            transform=self.transform,
            crs=self.crs,
            z_units=self.z_units,
        )

    def for_window(self, window) -> RasterSource:
        """What a task reading only ``window`` needs: the file's source itself, or, for an
        in-memory raster, a copy of just that window (so a pool or Dask task does not ship the
        whole array)."""
        if self.array is None:
            return self
        r0, r1, c0, c1 = (int(v) for v in window)
        orow, ocol = self.offset
        crop = np.ascontiguousarray(self.array[r0 - orow : r1 - orow, c0 - ocol : c1 - ocol])
        return replace(self, array=crop, offset=(r0, c0))

    @property
    def n_points(self) -> int:
        return int(self.shape[0]) * int(self.shape[1])

    def read(self, window) -> tuple[np.ndarray, np.ndarray]:
        """Heights and validity of one window.

        Parameters
        ----------
        window : (int, int, int, int)
            ``(r0, r1, c0, c1)``, half-open.

        Returns
        -------
        z : ndarray of shape (r1 - r0, c1 - c0), float64
            Scaled heights, NaN where there is no data.
        valid : ndarray of the same shape, bool
        """
        r0, r1, c0, c1 = (int(v) for v in window)
        H, W = self.shape
        if not (0 <= r0 < r1 <= H and 0 <= c0 < c1 <= W):
            raise ParameterError(f"window {window} is outside the {H}x{W} raster")
        if self.array is not None:
            orow, ocol = self.offset
            if (
                r0 < orow
                or c0 < ocol
                or r1 - orow > self.array.shape[0]
                or c1 - ocol > self.array.shape[1]
            ):
                raise ParameterError(f"window {window} is outside this crop of the raster")
            raw = self.array[r0 - orow : r1 - orow, c0 - ocol : c1 - ocol]
        elif self.path.lower().endswith(NPY_SUFFIXES):
            raw = np.load(self.path, mmap_mode="r", allow_pickle=False)[r0:r1, c0:c1]
        else:
            raw = _read_tiff_window(self.path, r0, r1, c0, c1)
        z = np.array(raw, dtype=np.float64)  # a copy: the memory map is released here
        valid = np.isfinite(z)
        if self.nodata is not None and np.isfinite(self.nodata):
            valid &= z != float(self.nodata)
        z *= self.z_scale
        z[~valid] = np.nan
        return z, valid


def _read_tiff_window(path, r0, r1, c0, c1) -> np.ndarray:
    import rasterio
    from rasterio.windows import Window

    with rasterio.open(path) as ds:  # band 1 at full resolution: overviews are never used
        return ds.read(1, window=Window(c0, r0, c1 - c0, r1 - r0))


def open_source(path, *, kind="auto", invalid_value=None, z_scale=None, spacing=None, **importer):
    """A :class:`RasterSource` for ``path``, reading only the header when the format allows.

    Parameters
    ----------
    path : str or Path
    kind : str
        ``auto`` or ``height`` (other kinds are not tiled).
    invalid_value, z_scale, spacing :
        As for :func:`surfopt.io.read_surface`.
    **importer
        Other importer options; only formats read whole use them.

    Returns
    -------
    RasterSource
    """
    p = Path(os.fspath(path))
    if not p.is_file():
        raise InputError(p, "does not exist" if not p.exists() else "is not a file")
    scale = 1.0 if z_scale is None else float(z_scale)
    if not np.isfinite(scale) or scale == 0:
        raise ParameterError(f"z_scale must be a finite non-zero number, got {z_scale}")
    from ..io.height import parse_spacing

    sp = parse_spacing(spacing)
    from ..limits import spacing_problem

    if why := spacing_problem(sp):  # read_surface checks this for the inputs read whole
        raise InputError(p, why)
    suffix = p.suffix.lower()
    if kind not in ("auto", "height"):
        raise ParameterError(f"--tiles: only height rasters are tiled, not kind {kind!r}")
    if suffix in NPY_SUFFIXES:
        try:
            arr = np.load(p, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise InputError(p, f"cannot be read as .npy ({exc})") from None
        if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.number):
            raise InputError(
                p, f"holds a {arr.ndim}-D {arr.dtype} array; a 2-D number grid is needed"
            )
        shape, dtype = (int(arr.shape[0]), int(arr.shape[1])), str(arr.dtype)
        del arr
        return RasterSource(str(p), shape, dtype, invalid_value, scale, sp)
    if suffix in TIFF_SUFFIXES:
        return _tiff_source(p, invalid_value, scale, sp, spacing, importer)
    from ..io import read_surface

    opts = dict(importer)
    if invalid_value is not None:
        opts["invalid_value"] = invalid_value
    if z_scale is not None:
        opts["z_scale"] = z_scale
    if spacing is not None:
        opts["spacing"] = spacing
    s = read_surface(p, kind=kind, **opts)
    if s.kind != "height":
        raise ParameterError(f"--tiles: only height rasters are tiled; {p} reads as {s.kind}")
    return RasterSource(
        None,
        s.shape,
        "float64",
        None,
        1.0,
        tuple(s.spacing),
        s.transform,
        s.crs,
        array=s.z.copy(),
        z_units=s.z_units,
        origin=tuple(s.origin),
    )


def _tiff_source(p, invalid_value, scale, sp, spacing, importer) -> RasterSource:
    """The header of a TIFF, georeferenced as :func:`surfopt.io.geotiff.read_band` does it."""
    import warnings

    from ..io.geotiff import _is_identity, crs_info

    if importer.get("to_crs") is not None:
        raise ParameterError("--to-crs is not done by tiles; use --tiles off, or reproject first")
    try:
        import rasterio
        from rasterio.errors import NotGeoreferencedWarning

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(p) as ds:
                shape, dtype = (int(ds.height), int(ds.width)), str(ds.dtypes[0])
                nodata = ds.nodata if invalid_value is None else invalid_value
                t = tuple(ds.transform)[:6]
                crs = ds.crs
                units = (ds.units[0] or None) if ds.units else None
    except Exception as exc:  # rasterio raises its own error types for unreadable files
        raise InputError(p, f"cannot be read as a TIFF ({exc})") from None
    info = crs_info(crs) if crs is not None else None
    transform = t if (info is not None or not _is_identity(t)) else None
    if info is not None and info.geographic and not importer.get("allow_geographic"):
        raise InputError(
            p,
            f"has a geographic CRS ({info.name}): x, y would be degrees beside heights in "
            "metres; reproject with --to-crs EPSG:... (e.g. the UTM zone) or keep degrees "
            "with --allow-geographic",
        )
    if transform is not None and spacing is None:
        sp = (abs(transform[4]), abs(transform[0]))
    return RasterSource(str(p), shape, dtype, nodata, scale, sp, transform, info, z_units=units)


def array_source(z, *, nodata=None, spacing=(1.0, 1.0)) -> RasterSource:
    """A :class:`RasterSource` over an in-memory (H, W) array (tests, Python callers)."""
    arr = np.asarray(z)
    if arr.ndim != 2:
        raise ParameterError(f"z must be a 2-D array, got shape {arr.shape}")
    return RasterSource(None, arr.shape, str(arr.dtype), nodata, 1.0, tuple(spacing), array=arr)
