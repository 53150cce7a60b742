"""How large heights and coordinates may be: what every stage can represent.

A surface is refused, with one line saying why, when its heights, the squares of its errors or
its world coordinates would not be finite in float64, or would not fit the float32 of a PLY
file. The float32 bound (about 3.4e38) is the binding one for heights; the squared-error bound
is stated anyway, since it is what keeps the optimizers' sums finite (a sum of infinities never
improves, and an insertion loop that waits for an improvement never ends).

>>> import numpy as np
>>> from surfopt.grid import GridSurface
>>> height_problem(GridSurface.from_array(np.full((3, 3), 1e39)))
'heights up to 1e+39 do not fit the float32 of a mesh file (at most 3.4e+38)'
"""

from __future__ import annotations

import numpy as np

#: Largest float32: PLY vertex coordinates are stored as float32.
F32_MAX = float(np.finfo(np.float32).max)
#: Largest float64.
F64_MAX = float(np.finfo(np.float64).max)
#: Smallest normal float32: a grid step below it rounds to 0 (or to a few subnormal steps) in
#: a float32 file, so neighbouring points would share a coordinate.
F32_TINY = float(np.finfo(np.float32).tiny)


def height_problem(surface) -> str | None:
    """Why the valid heights of ``surface`` cannot be meshed, or None when they can.

    Parameters
    ----------
    surface : GridSurface

    Returns
    -------
    str or None
        A few words (no file name), e.g. ``"heights up to 1e+39 do not fit ..."``.
    """
    lo, hi, count = _valid_range(surface)
    if count == 0:
        return None
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "heights overflow float64 (infinite after scaling; lower --z-scale / --depth-scale)"
    big = max(abs(lo), abs(hi))
    if big > F32_MAX:
        return (
            f"heights up to {big:.3g} do not fit the float32 of a mesh file (at most {F32_MAX:.2g})"
        )
    if 0 < big < F32_TINY:
        return (
            f"heights of at most {big:.3g} round to 0 in the float32 of a mesh file (smallest "
            f"{F32_TINY:.2g}); raise --z-scale / --depth-scale"
        )
    span = hi - lo
    with np.errstate(over="ignore"):
        worst = span * span * count
    if not (np.isfinite(span) and np.isfinite(worst) and worst < F64_MAX / 64):
        return f"heights span {span:.3g}: their squared errors would overflow float64"
    return None


def _valid_range(surface) -> tuple[float, float, int]:
    """Smallest and largest valid height and the valid count, without copying the grid
    (invalid cells hold NaN; a valid ±inf shows as an infinite bound)."""
    count = int(np.count_nonzero(surface.valid))
    if count == 0:
        return 0.0, 0.0, 0
    z = np.asarray(surface.z)
    with np.errstate(invalid="ignore"):
        return float(np.nanmin(z)), float(np.nanmax(z)), count


def world_extent(surface) -> float:
    """An upper bound of ``|coordinate|`` over the world coordinates of the valid grid points.

    Height grids: exact (the corners). Range images: ``max|c - cx| * max z / fx`` (and for y),
    an upper bound. Cylinders: ``|centre| + max radius + max |zeta|``, an upper bound.

    Returns
    -------
    float
        ``inf`` when a coordinate overflows float64.
    """
    H, W = surface.shape
    lo, hi, count = _valid_range(surface)
    zmax = max(abs(lo), abs(hi)) if count else 0.0
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if surface.kind == "range":
            k = surface.intrinsics
            if k is None:
                return max(float(W), float(H), zmax)
            dx = max(abs(0 - k.cx), abs(W - 1 - k.cx))
            dy = max(abs(0 - k.cy), abs(H - 1 - k.cy))
            x = np.float64(dx) * np.float64(zmax) / np.float64(k.fx)
            y = np.float64(dy) * np.float64(zmax) / np.float64(k.fy)
            out = max(float(x), float(y), zmax)
        elif surface.kind == "cylinder" and surface.cylinder is not None:
            f = surface.cylinder
            zeta = max(abs(f.zeta0), abs(np.float64(f.zeta0) + np.float64(H - 1) * f.dzeta))
            out = float(np.max(np.abs(f.center))) + zmax + float(zeta)
        else:
            sy, sx = surface.spacing
            y0, x0 = surface.origin
            xs = [np.float64(x0), np.float64(x0) + np.float64(W - 1) * np.float64(sx)]
            ys = [np.float64(y0), np.float64(y0) - np.float64(H - 1) * np.float64(sy)]
            out = max(max(abs(float(v)) for v in xs + ys), zmax)
    return out if np.isfinite(out) else float("inf")


def coordinate_problem(surface) -> str | None:
    """Why the world coordinates of ``surface`` cannot be written, or None when they can:
    they overflow, or the grid step of a height field is too small for float32 to tell
    neighbouring points apart."""
    if surface.kind == "height" and (why := spacing_problem(surface.spacing)):
        return why
    ext = world_extent(surface)
    if not np.isfinite(ext):
        return "world coordinates overflow float64 (check --spacing, --fx/--fy, the axis)"
    if ext > F32_MAX:
        return (
            f"world coordinates up to {ext:.3g} do not fit the float32 of a mesh file "
            f"(at most {F32_MAX:.2g}; check --spacing, --fx/--fy)"
        )
    return None


def spacing_problem(spacing) -> str | None:
    """Why a height field's grid spacing ``(sy, sx)`` cannot be written, or None when it can.

    Examples
    --------
    >>> spacing_problem((1e-320, 1e-320))
    'a grid spacing of 1e-320 rounds to 0 in the float32 of a mesh file (smallest 1.2e-38): every x, y would be 0; check --spacing'
    """
    step = min(float(v) for v in spacing)
    if step < F32_TINY:
        return (
            f"a grid spacing of {step:.3g} rounds to 0 in the float32 of a mesh file "
            f"(smallest {F32_TINY:.2g}): every x, y would be 0; check --spacing"
        )
    return None


def solid_problem(surface, base: float) -> str | None:
    """Why a print solid whose flat base lies ``base`` below the lowest point (beyond the
    farthest one for range images) cannot be written, or None when it can.

    Examples
    --------
    >>> from surfopt.grid import GridSurface
    >>> solid_problem(GridSurface.from_array(np.zeros((3, 3))), 1e39)
    '--solid 1e+39 puts the base at z = -1e+39, which does not fit the float32 of a mesh file (at most 3.4e+38)'
    """
    lo, hi, _ = _valid_range(surface)
    with np.errstate(over="ignore", invalid="ignore"):
        z = np.float64(hi) + base if surface.kind == "range" else np.float64(lo) - base
    if np.isfinite(z) and abs(z) <= F32_MAX:
        return None
    return (
        f"--solid {base:g} puts the base at z = {float(z):.3g}, which does not fit the float32 "
        f"of a mesh file (at most {F32_MAX:.2g})"
    )


def surface_problem(surface) -> str | None:
    """:func:`height_problem`, then :func:`coordinate_problem`."""
    return height_problem(surface) or coordinate_problem(surface)
