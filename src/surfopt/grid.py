"""The grid surface that flows from importer to exporter.

A :class:`GridSurface` is a regular (H, W) raster of heights with a validity mask and the
information needed to put a grid point back in the world: spacing and origin for height fields,
camera intrinsics for range images, and a cylinder frame for unwrapped scans.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .exceptions import ParameterError

KINDS = ("height", "range", "cylinder")


class ReadOnlyDict(dict):
    """A dict that refuses changes (and still pickles, unlike ``MappingProxyType``)."""

    def _refuse(self, *args, **kwargs):
        raise TypeError("GridSurface.metadata is read-only; use GridSurface.with_metadata")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse
    __ior__ = _refuse

    def __reduce__(self):
        return (type(self), (dict(self),))


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera intrinsics, OpenCV convention (x right, y down, z forward), in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self):
        for name in ("fx", "fy", "cx", "cy"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ParameterError(f"intrinsics: {name} must be a finite number, got {v!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ParameterError("intrinsics: fx and fy must be positive")


@dataclass(frozen=True)
class CylinderFrame:
    """How an unwrapped (θ, ζ) grid of radii ρ maps back into the scan's frame.

    Column c has angle ``theta0 + c * dtheta`` (radians), row r has height ``zeta0 + r * dzeta``
    along the axis. A grid point (ρ, θ, ζ) is, in the axis frame, ``(ρ sin θ, ζ, ρ cos θ)``; the
    scan frame point is ``center + rotation @ that``.
    """

    center: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...]  # (3, 3), columns are the axis frame's x, y, z
    theta0: float
    dtheta: float
    zeta0: float
    dzeta: float
    full_turn: bool = False  # True when the columns cover 360° (θ is periodic)
    #: True when the scan is closed (a watertight mesh, or points covering the full turn and
    #: both ends): the exported mesh gets a cap on each end and is watertight.
    closed: bool = False
    #: (N, 3) float64 points of the scan (its vertices, or a regular subsample of them), in the
    #: scan's frame: the reference of the surface distance. Not compared, not in the repr.
    scan_points: np.ndarray | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class CRSInfo:
    """A coordinate reference system as the report and the ``.prj`` need it.

    Attributes
    ----------
    wkt : str
        WKT2 text of the CRS.
    epsg : int or None
        The EPSG code, when the CRS is one.
    name : str
    geographic : bool
        True when x, y are longitude/latitude in degrees.
    units : str or None
        Linear unit of x and y (``"metre"``, ``"US survey foot"``, ...; ``"degree"``).
    """

    wkt: str
    epsg: int | None = None
    name: str = ""
    geographic: bool = False
    units: str | None = None

    def __post_init__(self):
        if not isinstance(self.wkt, str) or not self.wkt.strip():
            raise ParameterError("crs: the WKT text must be a non-empty string")


#: ``mesh.metadata["frame"]`` of each kind's mesh (:mod:`surfopt.export.orient`): height fields
#: are Z-up, range images in the OpenCV camera frame, scans in their own coordinates.
MESH_FRAMES = {"height": "z_up", "range": "camera", "cylinder": "scan"}


@dataclass(frozen=True)
class SurfaceFrame:
    """Where a grid of a given kind sits in the world, without its pixels.

    Everything an exporter needs to place grid points: the world mapping
    (:meth:`world`), the winding that makes normals point up, towards the camera or outwards
    (:attr:`flips_winding`), the up direction of a solid's base (:attr:`up`) and the mesh
    frame the writers turn from (:attr:`mesh_frame`). A :class:`GridSurface` has one
    (:attr:`GridSurface.frame`), and so has a raster read by windows
    (:attr:`surfopt.tiles.source.RasterSource.frame`), so that the tiled and untiled
    conversions map, wind and report alike.

    Parameters
    ----------
    kind : {"height", "range", "cylinder"}
    shape : (int, int)
        (H, W) grid points.
    spacing, origin, intrinsics, cylinder, transform, crs, z_units :
        As for :class:`GridSurface`.
    """

    kind: str
    shape: tuple[int, int]
    spacing: tuple[float, float] = (1.0, 1.0)
    origin: tuple[float, float] = (0.0, 0.0)
    intrinsics: Intrinsics | None = None
    cylinder: CylinderFrame | None = None
    transform: tuple[float, ...] | None = None
    crs: CRSInfo | None = None
    z_units: str | None = None

    @property
    def frame(self) -> SurfaceFrame:
        """Itself (a frame stands where a surface's frame is asked for)."""
        return self

    @property
    def periodic(self) -> bool:
        """True when the columns wrap around (a full-turn cylindrical scan)."""
        return self.cylinder is not None and self.cylinder.full_turn

    @property
    def georeferenced(self) -> bool:
        """True when an affine transform places the grid in a world frame."""
        return self.transform is not None

    @property
    def mesh_frame(self) -> str:
        """The mesh's frame for the writers (:data:`MESH_FRAMES`)."""
        return MESH_FRAMES[self.kind]

    @property
    def up(self) -> float:
        """+1 when the heights grow towards the viewer (height fields), -1 when they grow away
        from it (range images: depth); the side a print solid's base goes on."""
        return -1.0 if self.kind == "range" else 1.0

    @property
    def flips_winding(self) -> bool:
        """Whether faces counter-clockwise in (col, row) must be reversed for outward normals.

        Their normal is d(col) x d(row) mapped to the world: down for height fields (rows run
        against world y) unless the transform mirrors them, away from the camera for range
        images, and along dθ·dζ for cylinders (outwards when positive).
        """
        if self.transform is not None:
            a, b, _, d, e, _ = self.transform
            return a * e - b * d < 0
        if self.kind == "cylinder":
            f = self.cylinder
            return f is not None and f.dtheta * f.dzeta < 0
        return True

    def world(self, rows, cols, z) -> np.ndarray:
        """Map grid points with heights to world coordinates.

        Parameters
        ----------
        rows, cols : ndarray of shape (k,)
            Grid coordinates (may be fractional).
        z : ndarray of shape (k,)
            Heights in the surface's units (depth for range images, radius for cylinders).

        Returns
        -------
        ndarray of shape (k, 3), float64
            height: ``(x0 + c*sx, y0 - r*sy, z)``;
            range with intrinsics: OpenCV camera coordinates ``((c-cx) z/fx, (r-cy) z/fy, z)``;
            range without intrinsics: pixel coordinates ``(c, r, z)``;
            cylinder: ``center + R @ (ρ sin θ, ζ, ρ cos θ)``;
            georeferenced height: the pixel centre ``transform * (c + 0.5, r + 0.5)``.
        """
        r = np.asarray(rows, dtype=np.float64)
        c = np.asarray(cols, dtype=np.float64)
        z = np.asarray(z, dtype=np.float64)
        if self.kind == "range":
            k = self.intrinsics
            if k is None:
                return np.c_[c, r, z]
            return np.c_[(c - k.cx) * z / k.fx, (r - k.cy) * z / k.fy, z]
        if self.kind == "cylinder":
            f = self.cylinder
            if f is None:
                raise ValueError("a cylinder surface needs its CylinderFrame")
            theta = f.theta0 + c * f.dtheta
            zeta = f.zeta0 + r * f.dzeta
            local = np.c_[z * np.sin(theta), zeta, z * np.cos(theta)]
            return np.asarray(f.center) + local @ np.asarray(f.rotation).T
        if self.transform is not None:
            a, b, tc, d, e, tf = self.transform
            u, w = c + 0.5, r + 0.5
            return np.c_[a * u + b * w + tc, d * u + e * w + tf, z]
        sy, sx = self.spacing
        y0, x0 = self.origin
        return np.c_[x0 + c * sx, y0 - r * sy, z]


def _check_transform(transform) -> tuple[float, ...]:
    try:
        t = tuple(float(v) for v in transform)
    except (TypeError, ValueError):
        raise ParameterError(
            f"transform must be 6 numbers (a, b, c, d, e, f), got {transform!r}"
        ) from None
    if len(t) != 6 or not all(np.isfinite(t)):
        raise ParameterError(f"transform must be 6 finite numbers (a, b, c, d, e, f), got {t!r}")
    a, b, _, d, e, _ = t
    if a * e - b * d == 0:
        raise ParameterError(f"transform {t!r} is degenerate (its pixel area is 0)")
    return t


@dataclass(frozen=True, eq=False)
class GridSurface:
    """A regular grid of heights.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
        Heights. Invalid cells hold NaN.
    valid : ndarray of shape (H, W), bool
        True where ``z`` is data.
    spacing : (float, float)
        World distance between rows and between columns, ``(sy, sx)``.
    origin : (float, float)
        World ``(y, x)`` of grid point (0, 0). Height fields map grid point (r, c) to
        ``(x0 + c*sx, y0 - r*sy, z)``: rows run down the image, as they do in a raster.
    kind : {"height", "range", "cylinder"}
    intrinsics : Intrinsics, optional
        For range images: back-project to metric camera coordinates on export.
    cylinder : CylinderFrame, optional
        For cylindrical scans: map (ρ, θ, ζ) back to the scan frame on export.
    transform : (a, b, c, d, e, f), optional
        Georeferenced height fields: the raster's affine transform (GDAL/rasterio order, pixel
        corners): world ``x = a*col + b*row + c``, ``y = d*col + e*row + f``. Grid point
        (r, c) is the pixel centre, ``transform * (c + 0.5, r + 0.5)``; rotated transforms
        work too. When given, it (not ``spacing``/``origin``) places the points.
    crs : CRSInfo, optional
        The coordinate reference system of x and y.
    z_units : str, optional
        Vertical unit of the heights, when the file names it.
    color : ndarray of shape (H, W, 3), uint8, optional
        The colour of each grid point, when the source has one (a coloured scan unwrapped):
        the exporters use it as the texture unless ``--color`` gives another.
    metadata : mapping
        Free-form provenance (source path, dtype, ...), read-only. Export options do not live
        here: they are arguments of :func:`surfopt.mesh.to_mesh` and the exporters.

    Use :meth:`from_array` to build one from raw data; the constructor only validates.
    """

    z: np.ndarray
    valid: np.ndarray
    spacing: tuple[float, float] = (1.0, 1.0)
    origin: tuple[float, float] = (0.0, 0.0)
    kind: str = "height"
    intrinsics: Intrinsics | None = None
    cylinder: CylinderFrame | None = None
    transform: tuple[float, ...] | None = None
    crs: CRSInfo | None = None
    z_units: str | None = None
    color: np.ndarray | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        z, valid = self.z, self.valid
        if not isinstance(z, np.ndarray) or z.dtype != np.float64 or z.ndim != 2:
            raise ParameterError("z must be a 2-D float64 array; use GridSurface.from_array")
        if not isinstance(valid, np.ndarray) or valid.dtype != bool or valid.shape != z.shape:
            raise ParameterError(f"valid must be a bool array of shape {z.shape}")
        if z.shape[0] < 2 or z.shape[1] < 2:
            raise ParameterError(
                f"z must be at least 2x2 grid points, got {z.shape[0]}x{z.shape[1]}"
            )
        if not (z.flags.c_contiguous and valid.flags.c_contiguous):
            # The kernels walk rows; a Fortran-ordered (or strided) grid would make each of
            # their reads a cache miss, and a time limit buy a hundred times fewer evaluations.
            z, valid = np.ascontiguousarray(z), np.ascontiguousarray(valid)
            object.__setattr__(self, "z", z)
            object.__setattr__(self, "valid", valid)
        if self.kind not in KINDS:
            raise ParameterError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        sy, sx = (float(v) for v in self.spacing)
        if not (np.isfinite(sy) and np.isfinite(sx) and sy > 0 and sx > 0):
            raise ParameterError(f"spacing must be two positive numbers, got {self.spacing!r}")
        if not all(np.isfinite(float(v)) for v in self.origin) or len(self.origin) != 2:
            raise ParameterError(f"origin must be two finite numbers, got {self.origin!r}")
        if self.transform is not None:
            if self.kind != "height":
                raise ParameterError("a transform applies to height fields only")
            object.__setattr__(self, "transform", _check_transform(self.transform))
        if self.crs is not None and not isinstance(self.crs, CRSInfo):
            raise ParameterError(f"crs must be a CRSInfo, got {type(self.crs).__name__}")
        if self.z_units is not None and not isinstance(self.z_units, str):
            raise ParameterError(f"z_units must be a string, got {self.z_units!r}")
        if self.color is not None:
            c = self.color
            if not isinstance(c, np.ndarray) or c.dtype != np.uint8 or c.shape != (*z.shape, 3):
                raise ParameterError(f"color must be a uint8 array of shape {(*z.shape, 3)}")
            c.setflags(write=False)
        # Read-only, so that nothing downstream can use it as a side channel.
        object.__setattr__(self, "metadata", ReadOnlyDict(self.metadata))
        n_valid = int(valid.sum())
        if n_valid < 3:
            raise ParameterError(f"the grid has {n_valid} valid points; at least 3 are needed")
        if not np.isfinite(z[valid]).all():
            raise ParameterError("z must be finite wherever valid is True")
        z.setflags(write=False)
        valid.setflags(write=False)

    @classmethod
    def from_array(
        cls,
        z,
        valid=None,
        *,
        spacing=(1.0, 1.0),
        origin=(0.0, 0.0),
        kind="height",
        invalid_value=None,
        z_scale=1.0,
        **kwargs,
    ) -> GridSurface:
        """Build a surface from any 2-D array-like.

        Parameters
        ----------
        z : array_like of shape (H, W)
            Heights; NaN and ±inf are no data.
        valid : array_like of shape (H, W), bool, optional
            Extra mask: False marks no data as well.
        invalid_value : float, optional
            A sentinel value that also means no data (for example 0 in depth images).
        z_scale : float
            Multiplies the heights.

        Examples
        --------
        >>> s = GridSurface.from_array([[0, 1], [1, 2]])
        >>> s.shape, s.n_valid
        ((2, 2), 4)
        """
        arr = np.asarray(z)
        if arr.ndim != 2:
            raise ParameterError(f"z must be a 2-D array, got {arr.ndim}-D of shape {arr.shape}")
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise ParameterError(f"z must be numeric, got dtype {arr.dtype}")
        if np.iscomplexobj(arr):
            raise ParameterError("z must be real, got a complex array")
        zf = arr.astype(np.float64, order="C", copy=True)  # rows contiguous, as the kernels read
        mask = np.isfinite(zf)
        if invalid_value is not None:
            mask &= zf != float(invalid_value)
        if valid is not None:
            v = np.asarray(valid)
            if v.shape != zf.shape:
                raise ParameterError(f"valid must have the shape of z {zf.shape}, got {v.shape}")
            mask &= v.astype(bool)
        z_scale = float(z_scale)
        if not np.isfinite(z_scale) or z_scale == 0:
            raise ParameterError(f"z_scale must be a finite non-zero number, got {z_scale}")
        zf *= z_scale
        zf[~mask] = np.nan
        return cls(
            zf,
            mask,
            spacing=tuple(float(s) for s in spacing),
            origin=tuple(float(o) for o in origin),
            kind=kind,
            **kwargs,
        )

    @property
    def shape(self) -> tuple[int, int]:
        return self.z.shape  # type: ignore[return-value]

    @property
    def n_points(self) -> int:
        return self.z.size

    @property
    def n_valid(self) -> int:
        return int(np.count_nonzero(self.valid))

    @property
    def periodic(self) -> bool:
        """True when the columns wrap around (:attr:`SurfaceFrame.periodic`)."""
        return self.frame.periodic

    @property
    def georeferenced(self) -> bool:
        """True when an affine transform places the grid in a world frame."""
        return self.frame.georeferenced

    @property
    def frame(self) -> SurfaceFrame:
        """The surface's :class:`SurfaceFrame`: its kind and world mapping, without pixels."""
        return SurfaceFrame(
            self.kind,
            (int(self.z.shape[0]), int(self.z.shape[1])),
            self.spacing,
            self.origin,
            self.intrinsics,
            self.cylinder,
            self.transform,
            self.crs,
            self.z_units,
        )

    def with_z(self, z: np.ndarray) -> GridSurface:
        """A copy with other heights on the same grid (NaN where invalid)."""
        z = np.array(z, dtype=np.float64)
        z[~self.valid] = np.nan
        return replace(self, z=z, valid=self.valid.copy(), metadata=dict(self.metadata))

    def with_metadata(self, **items) -> GridSurface:
        """A copy whose provenance has these items added (the grid arrays are shared)."""
        return replace(self, metadata={**self.metadata, **items})
