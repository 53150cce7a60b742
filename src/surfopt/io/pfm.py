"""Portable Float Map (PFM), the format of the Middlebury stereo disparities.

A PFM file is a text header ``Pf`` (one channel) or ``PF`` (three), ``WIDTH HEIGHT``, and a scale
whose sign gives the byte order (negative: little-endian), then 32-bit floats, rows stored
bottom to top. Middlebury marks unknown disparities with +inf.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import InputError


def read_pfm(path) -> np.ndarray:
    """The image stored in a PFM file, top row first.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ndarray of shape (H, W) or (H, W, 3), float32
        Native byte order.

    Raises
    ------
    InputError
        Not a PFM file, or truncated.
    """
    p = Path(path)
    data = p.read_bytes()
    fields: list[bytes] = []
    pos = 0
    # Header: four whitespace-separated fields; a single whitespace byte ends the last one.
    while len(fields) < 4:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if pos < len(data) and data[pos : pos + 1] == b"#" and len(fields) > 0:
            while pos < len(data) and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace():
            pos += 1
        if start == pos:
            raise InputError(p, "is not a PFM file (header ends early)")
        fields.append(data[start:pos])
        if len(fields) == 1 and fields[0] not in (b"Pf", b"PF"):
            raise InputError(p, "is not a PFM file (it does not start with Pf or PF)")
    pos += 1  # the one whitespace byte after the scale
    try:
        width, height, scale = int(fields[1]), int(fields[2]), float(fields[3])
    except ValueError:
        raise InputError(p, "is not a PFM file (bad size or scale in the header)") from None
    if width <= 0 or height <= 0 or scale == 0 or not np.isfinite(scale):
        raise InputError(p, f"has an invalid PFM header ({width}x{height}, scale {scale})")
    channels = 3 if fields[0] == b"PF" else 1
    count = width * height * channels
    if len(data) - pos < 4 * count:
        raise InputError(
            p, f"is truncated: {len(data) - pos} bytes of pixels, {4 * count} expected"
        )
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    arr = np.frombuffer(data, dtype=dtype, count=count, offset=pos).astype(np.float32)
    shape = (height, width) if channels == 1 else (height, width, 3)
    return arr.reshape(shape)[::-1].copy()


def pfm_bytes(image) -> bytes:
    """Encode a one-channel float image as little-endian PFM (top row first in ``image``).

    Parameters
    ----------
    image : array_like of shape (H, W)
        Stored as float32; inf and NaN are kept.

    Returns
    -------
    bytes

    Examples
    --------
    >>> pfm_bytes(np.zeros((2, 3)))[:11]
    b'Pf\\n3 2\\n-1.0'
    """
    a = np.asarray(image, dtype=np.float32)
    if a.ndim != 2:
        raise ValueError(f"image must be 2-D, got shape {a.shape}")
    H, W = a.shape
    header = f"Pf\n{W} {H}\n-1.0\n".encode("ascii")
    return header + np.ascontiguousarray(a[::-1], dtype="<f4").tobytes()
