"""Cylindrical scans: a head or face mesh or point cloud unwrapped to a (θ, ζ) grid of radii ρ.

The scan is seen from an axis (vertical +y through its centroid by default). In the axis frame
a point is ``(ρ sin θ, ζ, ρ cos θ)``: ζ runs along the axis, θ = 0 faces the scan's +z and θ grows
towards its +x (for the default axis, the frame is the scan's own). Grid row r is the height
``ζ0 + r dζ`` with row 0 at the top (dζ < 0), grid column c the angle ``θ0 + c dθ``, so the
unwrapped image looks like a photograph of the front.

Meshes are sampled by casting one ray per grid cell from the axis outwards with Open3D's
``RaycastingScene`` (first hit = ρ; a miss = no data). Point clouds are binned: a cell's ρ is the
median radius of the points in it; empty cells are no data. The grid spans the angles the scan
covers; when it covers all of them the grid is a full turn and θ is periodic.

Files by job: ``scan`` (loading), ``axis`` (the axis), ``grid`` (grid size, covered angles),
``rays`` (meshes: ray casting), ``cloud`` (point clouds: binning), ``unwrap`` (both onto the
grid, and whether the scan is closed).
"""

from __future__ import annotations

from pathlib import Path

from ...exceptions import ParameterError
from ...grid import GridSurface
from .. import OPTION_KINDS, register_reader
from .axis import axis_frame, fit_circle_center, line_meets_box, parse_axis, scan_centroid
from .cloud import _bin_median
from .grid import angular_span, default_grid, parse_grid
from .scan import SCAN_EXTENSIONS, Scan, is_watertight, load_scan
from .unwrap import unwrap

__all__ = [
    "SCAN_EXTENSIONS",
    "Scan",
    "_bin_median",
    "angular_span",
    "axis_frame",
    "default_grid",
    "fit_circle_center",
    "is_watertight",
    "line_meets_box",
    "load_scan",
    "parse_axis",
    "parse_grid",
    "read_cylinder",
    "scan_centroid",
    "unwrap",
]


@register_reader("cylinder", SCAN_EXTENSIONS)
def read_cylinder(
    path: Path, *, axis=None, axis_center: str | None = None, grid=None, **unused
) -> GridSurface:
    """Read a head or face scan and unwrap it to a cylindrical range image.

    Parameters
    ----------
    path : Path
        ``.ply``, ``.obj``, ``.off``, ``.stl`` (mesh or point cloud) or ``.xyz`` (points).
    axis : str or sequence, optional
        ``"y"`` (default: vertical), ``"x"``, ``"z"``, ``"pca"`` (the direction of largest
        spread), ``"dx,dy,dz"``, or ``"dx,dy,dz,px,py,pz"`` (through the given point).
    axis_center : {"fit", "centroid"}, optional
        Where an axis without a point passes (default "fit": the centre of the best-fitting
        cylinder, which for a face scanned from the front lies behind the face).
    grid : str or (int, int), optional
        ``"HxW"``: rows along the axis by columns around it. Chosen from the scan's density
        when omitted.

    Returns
    -------
    GridSurface of kind "cylinder"
        ``z`` holds ρ (scan units); ``cylinder`` maps grid points back to the scan's frame.
    """
    bad = [k for k, v in unused.items() if v is not None]
    if bad:
        raise ParameterError(f"option {bad[0]!r} does not apply to cylindrical scans")
    shape = parse_grid(grid)
    scan = load_scan(path)
    center, rotation, desc = axis_frame(scan, axis, axis_center or "fit")
    lo, hi = scan.points.min(axis=0), scan.points.max(axis=0)
    if not line_meets_box(center, rotation[:, 1], lo, hi):
        raise ParameterError(
            f"axis: the {desc} misses the scan (its bounding box spans "
            f"({lo[0]:.4g}, {lo[1]:.4g}, {lo[2]:.4g}) to ({hi[0]:.4g}, {hi[1]:.4g}, {hi[2]:.4g}))"
        )
    rho, frame, info = unwrap(scan, center, rotation, shape, path=path)
    color = info.pop("color", None)
    sy, sx = abs(frame.dzeta), frame.dtheta * info["median_radius"]
    return GridSurface.from_array(
        rho,
        spacing=(sy, sx if sx > 0 else 1.0),
        kind="cylinder",
        cylinder=frame,
        color=color,
        metadata={"source": str(path), "axis": desc, **info},
    )


OPTION_KINDS.update(dict.fromkeys(("axis", "axis_center", "grid"), "cylinder"))
