"""Range images: depth or disparity maps from RGB-D cameras and stereo.

Formats: 16-bit PNG (RGB-D style, ``depth_scale`` metres per unit), PFM (Middlebury disparity),
integer or float TIFF, NumPy ``.npy`` / ``.npz``. A pixel is valid when its value is finite and
positive (and not ``invalid_value``): 0 marks no data in integer depth images, +inf in Middlebury
PFMs, NaN or inf in float files; a depth or disparity at or below zero is never a surface.

With camera intrinsics (``fx fy cx cy`` or a JSON file) the exporter back-projects each vertex
to metric camera coordinates (OpenCV: x right, y down, z forward); without them vertices are
``(col, row, value)``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..grid import GridSurface, Intrinsics
from . import GUESSERS, OPTION_KINDS, register_reader
from .height import ARRAY_EXTENSIONS, IMAGE_EXTENSIONS, load_array

RANGE_EXTENSIONS = (".pfm",) + IMAGE_EXTENSIONS + ARRAY_EXTENSIONS

_INTRINSIC_NAMES = ("fx", "fy", "cx", "cy")


def load_range_array(path: Path, key: str | None = None) -> np.ndarray:
    """The raw 2-D array of a range file (PFM, PNG, TIFF, NPY, NPZ), no scaling or masking."""
    if path.suffix.lower() == ".pfm":
        from .pfm import read_pfm

        if key is not None:
            raise InputError(
                path, f"--key {key!r} names an array of an .npz archive; this is a .pfm"
            )

        arr = read_pfm(path)
        if arr.ndim == 3:
            if not (arr == arr[..., :1]).all():
                raise InputError(path, "is a 3-channel PFM; a range image has one channel")
            arr = arr[..., 0]
        if arr.shape[0] < 2 or arr.shape[1] < 2:
            raise InputError(
                path, f"is a {arr.shape[0]}x{arr.shape[1]} grid; at least 2x2 is needed"
            )
        return arr
    return load_array(path, key)


def read_intrinsics_file(path) -> dict:
    """Camera intrinsics from a JSON file.

    Accepted layouts: ``{"fx": .., "fy": .., "cx": .., "cy": ..}`` (optionally ``depth_scale``),
    OpenCV-style ``{"K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]}`` (also ``camera_matrix``), and
    Open3D's ``PinholeCameraIntrinsic`` JSON, ``{"intrinsic_matrix": [9 numbers, column-major]}``.

    Returns
    -------
    dict
        The keys found among ``fx fy cx cy depth_scale``, as floats.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "no such intrinsics file")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(p, f"is not a JSON file ({str(exc).splitlines()[0][:100]})") from None
    if not isinstance(doc, dict):
        raise InputError(p, "must hold a JSON object with fx, fy, cx, cy")
    out: dict = {}
    try:
        if "intrinsic_matrix" in doc:  # Open3D: column-major 3x3
            m = np.asarray(doc["intrinsic_matrix"], dtype=float).reshape(3, 3).T
            out.update(fx=m[0, 0], fy=m[1, 1], cx=m[0, 2], cy=m[1, 2])
        for name in ("K", "camera_matrix"):
            if name in doc:
                m = np.asarray(doc[name], dtype=float).reshape(3, 3)
                out.update(fx=m[0, 0], fy=m[1, 1], cx=m[0, 2], cy=m[1, 2])
        for name in _INTRINSIC_NAMES + ("depth_scale",):
            if name in doc:
                out[name] = float(doc[name])
    except (TypeError, ValueError):
        raise InputError(p, "holds intrinsics that are not numbers (or not a 3x3 matrix)") from None
    if not out:
        raise InputError(p, "holds none of fx, fy, cx, cy (nor K or intrinsic_matrix)")
    return {k: float(v) for k, v in out.items()}


def resolve_intrinsics(fx=None, fy=None, cx=None, cy=None, intrinsics=None) -> Intrinsics | None:
    """Combine ``--fx --fy --cx --cy`` and ``--intrinsics`` into one :class:`Intrinsics`.

    Parameters
    ----------
    fx, fy, cx, cy : float, optional
        Focal lengths and principal point in pixels; they override the file's values.
    intrinsics : str, Path, dict, Intrinsics or None
        A JSON file path, a dict of the four values, or an ``Intrinsics``.

    Returns
    -------
    Intrinsics or None
        None when nothing was given.

    Raises
    ------
    ParameterError
        Some values given, others missing (the message names them).
    """
    if isinstance(intrinsics, Intrinsics):
        base = {k: getattr(intrinsics, k) for k in _INTRINSIC_NAMES}
    elif isinstance(intrinsics, dict):
        base = dict(intrinsics)
    elif intrinsics is not None:
        base = read_intrinsics_file(intrinsics)
    else:
        base = {}
    given = {"fx": fx, "fy": fy, "cx": cx, "cy": cy}
    values = {k: (given[k] if given[k] is not None else base.get(k)) for k in _INTRINSIC_NAMES}
    if all(v is None for v in values.values()):
        return None
    missing = [k for k, v in values.items() if v is None]
    if missing:
        where = f" (not in {intrinsics})" if isinstance(intrinsics, (str, Path)) else ""
        raise ParameterError(
            f"intrinsics: {', '.join(missing)} missing{where}; give all of --fx --fy --cx --cy "
            "or --intrinsics FILE.json"
        )
    try:
        return Intrinsics(**{k: float(v) for k, v in values.items()})
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"intrinsics: values must be numbers, got {values}") from None


@register_reader("range", RANGE_EXTENSIONS)
def read_range(
    path: Path,
    *,
    depth_scale: float | None = None,
    invalid_value: float | None = None,
    fx: float | None = None,
    fy: float | None = None,
    cx: float | None = None,
    cy: float | None = None,
    intrinsics=None,
    key: str | None = None,
    **unused,
) -> GridSurface:
    """Read a depth or disparity image.

    Parameters
    ----------
    path : Path
        ``.png`` (8/16-bit), ``.pfm``, ``.tif``/``.tiff``, ``.npy``, ``.npz``.
    depth_scale : float, optional
        Units of ``z`` per stored unit, e.g. 0.001 for a millimetre PNG read in metres.
        Default 1, or the intrinsics file's ``depth_scale``.
    invalid_value : float, optional
        Another stored value meaning no data (0, NaN, inf and negatives always do).
    fx, fy, cx, cy : float, optional
        Pinhole intrinsics in pixels (pixel centres at integer coordinates, OpenCV).
    intrinsics : str or Path, optional
        JSON file with the intrinsics (see :func:`read_intrinsics_file`); flags override it.
    key : str, optional
        Array name inside an ``.npz``.

    Returns
    -------
    GridSurface of kind "range"
        ``z`` is depth (or disparity) times ``depth_scale``; invalid pixels NaN.
    """
    bad = [k for k, v in unused.items() if v is not None]
    if bad:
        hint = "; use --depth-scale" if bad[0] == "z_scale" else ""
        raise ParameterError(f"option {bad[0]!r} does not apply to range images{hint}")
    K = resolve_intrinsics(fx, fy, cx, cy, intrinsics)
    if depth_scale is None and isinstance(intrinsics, (str, Path)):
        depth_scale = read_intrinsics_file(intrinsics).get("depth_scale")
    scale = 1.0 if depth_scale is None else float(depth_scale)
    if not (math.isfinite(scale) and scale > 0):
        raise ParameterError(f"depth_scale must be a positive number, got {depth_scale!r}")
    arr = load_range_array(path, key)
    raw = arr.astype(np.float64)
    valid = np.isfinite(raw) & (raw > 0)
    if invalid_value is not None:
        valid &= raw != float(invalid_value)
    if not valid.any():
        if np.isfinite(raw).all() and (raw == 0).all():
            raise InputError(path, "is all zero: no valid depth")
        raise InputError(path, "has no valid depth (every pixel is 0, negative, NaN or inf)")
    if np.count_nonzero(valid) < 3:
        raise InputError(path, f"has only {np.count_nonzero(valid)} valid pixels; 3 are needed")
    return GridSurface.from_array(
        raw,
        valid,
        kind="range",
        z_scale=scale,
        intrinsics=K,
        metadata={
            "source": str(path),
            "dtype": str(arr.dtype),
            "depth_scale": scale,
            "invalid_pixels": int(valid.size - np.count_nonzero(valid)),
        },
    )


def guess_range(path: Path) -> str | None:
    """``kind="auto"``: "range" for a PFM, the one format that is always a range image.

    Nothing else is guessed to be a range image: a 16-bit PNG or TIFF with zeros may be a depth
    image or a DEM with a no-data collar, and taking a DEM for a range image mirrors it and
    drops faces as depth jumps. Such files are height images unless ``kind="range"`` is given
    or a range-only option (``depth_scale``, ``fx`` ..., ``intrinsics``) says so.
    """
    return "range" if path.suffix.lower() == ".pfm" else None


GUESSERS.append(guess_range)
OPTION_KINDS.update(dict.fromkeys(("depth_scale", "fx", "fy", "cx", "cy", "intrinsics"), "range"))
