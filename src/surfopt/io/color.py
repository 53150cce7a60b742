"""Colour images aligned with a grid (``--color``): an orthophoto beside a DEM, an RGB-D frame.

The image either has the grid's size (pixel (r, c) is grid point (r, c)), or is a georeferenced
raster that is resampled (bilinear) onto a georeferenced grid's pixels.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from ..grid import GridSurface
from .geotiff import GDAL_EXTENSIONS, TIFF_EXTENSIONS


def _to_rgb8(path: Path, arr: np.ndarray) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4):
        raise InputError(path, f"is not an RGB image (shape {arr.shape})")
    arr = arr[..., :3] if arr.shape[2] >= 3 else np.repeat(arr[..., :1], 3, axis=2)
    if arr.dtype == np.uint8:
        return np.ascontiguousarray(arr)
    if arr.dtype == np.uint16:
        return np.ascontiguousarray((arr >> 8).astype(np.uint8))
    if np.issubdtype(arr.dtype, np.floating):
        a = np.nan_to_num(arr.astype(np.float64))
        if a.max() > 1.0:  # 0..255 floats, as resampling gives
            a = a / 255.0
        return np.ascontiguousarray(np.clip(np.rint(a * 255), 0, 255).astype(np.uint8))
    raise InputError(path, f"holds {arr.dtype} values; an 8- or 16-bit RGB image is needed")


def read_color(path, surface: GridSurface) -> np.ndarray:
    """The colour of every grid point.

    Parameters
    ----------
    path : str or os.PathLike
        PNG/JPEG, or any raster rasterio opens (a georeferenced orthophoto is resampled onto a
        georeferenced grid).
    surface : GridSurface

    Returns
    -------
    ndarray of shape (H, W, 3), uint8

    Raises
    ------
    InputError
        Unreadable, or neither the grid's size nor georeferenced alongside a georeferenced grid.
    """
    p = Path(os.fspath(path))
    if not p.is_file():
        raise InputError(p, "no such colour image")
    ext = p.suffix.lower()
    if ext in TIFF_EXTENSIONS + GDAL_EXTENSIONS:
        arr, geo = _read_raster(p, surface)
    else:
        import imageio.v3 as iio

        try:
            arr = iio.imread(p)
        except Exception as exc:  # decoders raise their own types
            raise InputError(p, f"cannot be read as a colour image ({_short(exc)})") from exc
        geo = None
    if arr.shape[:2] == surface.shape:
        return _to_rgb8(p, arr)
    if geo is not None:
        return _to_rgb8(p, geo)
    H, W = surface.shape
    raise InputError(
        p,
        f"is {arr.shape[1]}x{arr.shape[0]} pixels, the grid {W}x{H}: give a colour image of the "
        "grid's size, or a georeferenced one for a georeferenced input",
    )


def _read_raster(p: Path, surface: GridSurface):
    """(array as stored (H', W', bands), resampled onto the grid or None)."""
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(p) as ds:
                bands = list(range(1, min(ds.count, 3) + 1))
                arr = np.moveaxis(ds.read(bands), 0, -1)
                geo = None
                if (
                    ds.crs is not None
                    and surface.transform is not None
                    and arr.shape[:2] != surface.shape
                ):
                    geo = _resample(ds, bands, surface)
    except RasterioIOError as exc:
        raise InputError(p, f"cannot be read as a colour image ({_short(exc)})") from exc
    return arr, geo


def _resample(ds, bands, surface: GridSurface) -> np.ndarray:
    from rasterio.crs import CRS
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, reproject

    H, W = surface.shape
    dst_crs = CRS.from_wkt(surface.crs.wkt) if surface.crs is not None else ds.crs
    out = np.zeros((len(bands), H, W), dtype=np.float64)
    reproject(
        ds.read(bands).astype(np.float64),
        out,
        src_transform=ds.transform,
        src_crs=ds.crs,
        dst_transform=Affine(*surface.transform),
        dst_crs=dst_crs,
        resampling=Resampling.bilinear,
    )
    out = np.moveaxis(out, 0, -1)
    if ds.dtypes[0] == "uint16":
        out = out / 257.0
    return out


def _short(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:120]


# --- colours of a scan, carried through the cylindrical unwrap ---------------------------------


def scan_colors(obj, n: int) -> np.ndarray | None:
    """(n, 3) uint8 vertex colours of a loaded trimesh mesh or point cloud, None without any
    (a PLY's ``red green blue``)."""
    visual = getattr(obj, "visual", None)
    colors = None
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        colors = np.asarray(visual.vertex_colors)
    elif getattr(obj, "colors", None) is not None and len(obj.colors):  # trimesh.PointCloud
        colors = np.asarray(obj.colors)
    if colors is None or colors.shape[0] != n or colors.ndim != 2 or colors.shape[1] < 3:
        return None
    return np.ascontiguousarray(colors[:, :3], dtype=np.uint8)


def hit_colors(faces, colors, primitive_ids, primitive_uvs, hit) -> np.ndarray:
    """Colours at ray hits: barycentric blend of the hit triangle's vertex colours.

    Parameters
    ----------
    faces : ndarray of shape (m, 3), int
    colors : ndarray of shape (n, 3), uint8
    primitive_ids : ndarray of shape (H, W), int
        The hit triangle (ignored where ``hit`` is False).
    primitive_uvs : ndarray of shape (H, W, 2)
        Open3D's (u, v): the hit is ``(1-u-v) p0 + u p1 + v p2``.
    hit : ndarray of shape (H, W), bool

    Returns
    -------
    ndarray of shape (H, W, 3), uint8 (0 where nothing was hit)
    """
    out = np.zeros(hit.shape + (3,), dtype=np.float64)
    tri = np.asarray(faces, dtype=np.int64)[np.where(hit, primitive_ids, 0)]
    uv = np.asarray(primitive_uvs, dtype=np.float64)
    w = np.stack([1.0 - uv[..., 0] - uv[..., 1], uv[..., 0], uv[..., 1]], axis=-1)
    c = np.asarray(colors, dtype=np.float64)[tri]  # (H, W, 3 corners, 3 channels)
    out = (w[..., None] * c).sum(axis=-2)
    out[~hit] = 0
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def bin_mean_colors(rows, cols, inside, colors, shape) -> np.ndarray:
    """(H, W, 3) uint8 mean colour of the points falling in each cell (0 in empty cells)."""
    H, W = shape
    cell = (rows * W + cols)[inside]
    c = np.asarray(colors, dtype=np.float64)[inside]
    counts = np.bincount(cell, minlength=H * W)
    out = np.stack([np.bincount(cell, c[:, k], minlength=H * W) for k in range(3)], axis=1)
    out /= np.maximum(counts, 1)[:, None]
    return np.clip(np.rint(out), 0, 255).astype(np.uint8).reshape(H, W, 3)
