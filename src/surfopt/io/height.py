"""Height images: 8/16-bit PNG, GeoTIFF and other GDAL rasters, NumPy .npy/.npz (NaN = no data;
an infinite height is refused unless ``invalid_value`` names it).

TIFF and GDAL rasters are read through rasterio (:mod:`surfopt.io.geotiff`): the no-data tag and
mask are honoured, and a georeferenced raster keeps its transform and CRS. PNG, NumPy files and
TIFFs without georeferencing map grid point (r, c) to ``(x0 + c*sx, y0 - r*sy)``.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..grid import GridSurface
from . import OPTION_KINDS, register_reader
from .geotiff import GDAL_EXTENSIONS, TIFF_EXTENSIONS, Band, UnreadableRaster, read_band

IMAGE_EXTENSIONS = (".png",) + TIFF_EXTENSIONS
RASTER_EXTENSIONS = TIFF_EXTENSIONS + GDAL_EXTENSIONS
ARRAY_EXTENSIONS = (".npy", ".npz")
#: npz keys tried, in order, when the archive holds more than one array and no key is given.
NPZ_KEYS = ("elevation", "z", "height", "heights", "depth", "disparity", "data")


def load_array(path: Path, key: str | None = None) -> np.ndarray:
    """The raw 2-D array stored in an image or NumPy file (no scaling, no masking).

    Parameters
    ----------
    path : Path
    key : str, optional
        Which array of an ``.npz`` archive.

    Returns
    -------
    ndarray of shape (H, W)
        For rasters with no-data (TIFF ``GDAL_NODATA`` tag, mask): float64 with NaN there.
    """
    ext = path.suffix.lower()
    if key is not None and ext != ".npz":
        raise InputError(
            path,
            f"--key {key!r} names an array of an .npz archive; this is a {ext or 'file without extension'}",
        )
    if ext in RASTER_EXTENSIONS:
        band = load_band(path, allow_geographic=True)  # the values only: any CRS will do
        if band.valid.all():
            return band.data
        out = band.data.astype(np.float64)
        out[~band.valid] = np.nan
        return out
    try:
        if ext == ".npy":
            arr = np.load(path, allow_pickle=False)
        elif ext == ".npz":
            with np.load(path, allow_pickle=False) as npz:
                arr = _pick_npz(path, npz, key)
        elif ext == ".png":
            import imageio.v3 as iio

            try:
                arr = iio.imread(path, plugin="pillow")
            except Exception as exc:
                raise _pillow_reason(path, exc) from exc
        else:
            raise InputError(path, f"not a height image ({ext}); use .png .tif .tiff .npy .npz")
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, SyntaxError) as exc:
        raise InputError(
            path, f"cannot be read as a {ext[1:].upper()} file ({_short(exc)})"
        ) from exc
    except Exception as exc:  # decoders raise their own types for truncated data
        raise InputError(
            path, f"cannot be read as a {ext[1:].upper()} file ({_short(exc)})"
        ) from exc
    arr = np.asarray(arr)
    if arr.size == 0:
        raise InputError(path, f"cannot be read as a {ext[1:].upper()} file (no image data)")
    return _to_2d(path, arr, image=ext in IMAGE_EXTENSIONS)


def load_band(path: Path, **options) -> Band:
    """A TIFF or GDAL raster's band 1 with its no-data mask and georeferencing.

    A TIFF that GDAL cannot open is tried with tifffile (no georeferencing then).

    Parameters
    ----------
    path : Path
    **options
        ``to_crs``, ``allow_geographic`` (:func:`surfopt.io.geotiff.read_band`).
    """
    ext = path.suffix.lower()
    try:
        band = read_band(path, **options)
    except UnreadableRaster:
        if ext not in TIFF_EXTENSIONS:
            raise
        try:
            import tifffile

            arr = np.asarray(tifffile.imread(path))
        except Exception as exc:  # tifffile raises its own types for damaged files
            raise InputError(
                path, f"cannot be read as a {ext[1:].upper()} file ({_short(exc)})"
            ) from exc
        if arr.size == 0:
            raise InputError(  # noqa: B904 - the GDAL error says nothing more
                path, f"cannot be read as a {ext[1:].upper()} file (no image data)"
            )
        arr = _to_2d(path, arr, image=True)
        # NaN is no data; an inf is left for the importer to refuse (heights) or drop (range)
        valid = ~np.isnan(arr) if np.issubdtype(arr.dtype, np.floating) else None
        if valid is None:
            valid = np.ones(arr.shape, dtype=bool)
        return Band(arr, valid, None, None, None, None)
    _to_2d(path, band.data, image=False)
    return band


def _pillow_reason(path: Path, exc: Exception) -> Exception:
    """Pillow's own reason for refusing an image ("cannot identify image file"), where
    imageio's wrapper says only that no plugin could handle it."""
    if "can not handle the given uri" not in str(exc):
        return exc
    from PIL import Image

    try:
        with Image.open(path) as img:
            img.load()
    except Exception as reason:  # Pillow raises its own types for damaged files
        text = str(reason).split(" '")[0]  # without the path, which the message already names
        return ValueError(text)
    return exc


def _short(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:120]


def _pick_npz(path: Path, npz, key: str | None) -> np.ndarray:
    names = list(npz.files)
    if key is not None:
        if key not in names:
            raise InputError(path, f"has no array {key!r}; it holds {', '.join(names)}")
        return npz[key]
    two_d = [k for k in names if npz[k].ndim >= 2]
    if len(two_d) == 1:
        return npz[two_d[0]]
    for k in NPZ_KEYS:
        if k in two_d:
            return npz[k]
    if not two_d:
        raise InputError(path, "holds no 2-D array")
    raise InputError(path, f"holds several arrays ({', '.join(two_d)}); choose one with --key")


def _to_2d(path: Path, arr: np.ndarray, image: bool) -> np.ndarray:
    if image and arr.ndim == 3 and arr.shape[2] in (2, 3, 4):
        color = arr[..., :3] if arr.shape[2] >= 3 else arr[..., :1]
        if not (color == color[..., :1]).all():
            raise InputError(
                path, f"is a colour image ({arr.shape[2]} channels); a height image has one"
            )
        arr = color[..., 0]
    if arr.ndim != 2:
        raise InputError(
            path, f"holds a {arr.ndim}-D array of shape {arr.shape}; a 2-D grid is needed"
        )
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool) or np.iscomplexobj(arr):
        raise InputError(path, f"holds {arr.dtype} values; numbers are needed")
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise InputError(path, f"is a {arr.shape[0]}x{arr.shape[1]} grid; at least 2x2 is needed")
    return arr


def parse_spacing(spacing) -> tuple[float, float]:
    """``1.5``, ``(sy, sx)`` or ``"sy,sx"`` -> (sy, sx)."""
    if spacing is None:
        return (1.0, 1.0)
    if isinstance(spacing, str):
        parts = spacing.replace("x", ",").split(",")
        try:
            vals = [float(p) for p in parts if p.strip()]
        except ValueError:
            raise ParameterError(f"spacing must be a number or 'SY,SX', got {spacing!r}") from None
    elif np.ndim(spacing) == 0:
        vals = [float(spacing)]
    else:
        vals = [float(v) for v in spacing]
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or not all(np.isfinite(v) and v > 0 for v in vals):
        raise ParameterError(f"spacing must be one or two positive numbers, got {spacing!r}")
    return (vals[0], vals[1])


@register_reader("height", IMAGE_EXTENSIONS + GDAL_EXTENSIONS + ARRAY_EXTENSIONS)
def read_height(
    path: Path,
    *,
    z_scale: float = 1.0,
    spacing=None,
    origin=(0.0, 0.0),
    invalid_value: float | None = None,
    key: str | None = None,
    to_crs=None,
    allow_geographic: bool | None = None,
    **unused,
) -> GridSurface:
    """Read a height image.

    Parameters
    ----------
    path : Path
        ``.png`` (8- or 16-bit grey), ``.tif``/``.tiff`` (integer or float), ``.npy``, ``.npz``.
    z_scale : float
        Height units per stored unit.
    spacing : float or (float, float) or str
        Grid spacing ``(sy, sx)`` in world units (default 1: pixel units).
    origin : (float, float)
        World ``(y, x)`` of pixel (0, 0).
    invalid_value : float, optional
        A stored value meaning no data (NaN always does; ±inf only when named here, and
        refused otherwise).
    key : str, optional
        Array name inside an ``.npz``.
    to_crs : str, optional
        Georeferenced rasters: reproject onto this CRS (``"EPSG:32633"``).
    allow_geographic : bool, optional
        Georeferenced rasters: accept longitude/latitude (degrees) for x, y.

    Returns
    -------
    GridSurface of kind "height"
    """
    _reject_unknown(path, unused)
    geo: dict = {}
    if path.suffix.lower() in RASTER_EXTENSIONS:
        band = load_band(path, to_crs=to_crs, allow_geographic=bool(allow_geographic))
        arr, valid = band.data, band.valid
        if band.transform is not None:
            if spacing is not None or tuple(origin) != (0.0, 0.0):
                raise ParameterError(
                    "--spacing and --origin do not apply to a georeferenced raster: its "
                    "transform places the grid"
                )
            geo = _georef(band)
        elif to_crs is not None:
            raise InputError(path, "is not georeferenced, so --to-crs cannot reproject it")
    else:
        if to_crs is not None:
            raise InputError(path, "is not georeferenced, so --to-crs cannot reproject it")
        arr, valid = load_array(path, key), None
    z = arr.astype(np.float64)
    if valid is not None:
        z[~valid] = np.nan
    if not np.isfinite(z).any():
        raise InputError(path, "has no finite values (all NaN, inf or no data)")
    _refuse_infinite(path, z, invalid_value)
    keep = np.isfinite(z) if invalid_value is None else np.isfinite(z) & (z != invalid_value)
    with np.errstate(over="ignore", invalid="ignore"):
        top = float(np.max(np.abs(z[keep]), initial=0.0)) * abs(float(z_scale))
    if np.isfinite(float(z_scale)) and not np.isfinite(top):
        raise InputError(
            path, f"heights overflow float64 once multiplied by --z-scale {float(z_scale):g}"
        )
    if not geo:
        geo = {"spacing": parse_spacing(spacing), "origin": origin}
    surface = GridSurface.from_array(
        z,
        kind="height",
        invalid_value=invalid_value,
        z_scale=z_scale,
        metadata={"source": str(path), "dtype": str(arr.dtype)},
        **geo,
    )
    return surface


def _refuse_infinite(path: Path, z: np.ndarray, invalid_value) -> None:
    """Refuse a height of ±inf that no rule declares no data: it is an overflow or a bug
    upstream far more often than a void, and taking it for one would hide it (NaN, the file's
    no-data tag or mask, and ``--invalid inf`` / ``--invalid -inf`` do declare it)."""
    bad = np.isinf(z)
    if invalid_value is not None:
        bad &= z != float(invalid_value)
    count = int(np.count_nonzero(bad))
    if count:
        r, c = (int(v) for v in np.argwhere(bad)[0])
        sign = "-" if z[r, c] < 0 else ""
        raise InputError(
            path,
            f"holds {count} infinite height{'s' if count > 1 else ''} (the first {sign}inf at "
            f"row {r}, column {c}); heights must be finite: NaN marks no data, or say "
            f"--invalid {sign}inf",
        )


def _georef(band: Band) -> dict:
    """GridSurface keywords of a georeferenced band; spacing/origin describe its pixel centres
    (exact for north-up rasters, the pixel size otherwise)."""
    a, b, c, d, e, f = band.transform
    x0, y0 = a * 0.5 + b * 0.5 + c, d * 0.5 + e * 0.5 + f
    return {
        "transform": band.transform,
        "crs": band.crs,
        "z_units": band.z_units,
        "spacing": (float(np.hypot(b, e)), float(np.hypot(a, d))),
        "origin": (y0, x0),
    }


def _reject_unknown(path: Path, unused: dict):
    bad = [k for k, v in unused.items() if v is not None]
    if bad:
        raise ParameterError(f"option {bad[0]!r} does not apply to height images")


OPTION_KINDS.update(dict.fromkeys(("to_crs", "allow_geographic"), "height"))
