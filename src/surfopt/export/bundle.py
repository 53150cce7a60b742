"""Every file one conversion writes for its mesh, as bytes: the mesh(es), their companions
(``.prj``, ``.mtl`` + texture image) and the error map.

:func:`bundle` is pure: it returns ``{path: bytes}`` for the caller to commit (all or none) and
the report fields the export decided (``world_offset``, ``faces_exported``, ...).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError
from .mesh import MESH_WRITERS, encode_mesh
from .raster import ERROR_MAP_EXTENSIONS, error_map_bytes, prj_bytes

#: Field metadata of an export option a raster meshed by tiles cannot take: it needs the whole
#: grid (a solid's walls and base, the colour image, the error map).
UNTILED = {"tiles": False}


@dataclass(frozen=True)
class ExportOptions:
    """How the mesh is exported (the ``convert`` options that do not change the optimization).

    Attributes
    ----------
    ascii : bool
        ASCII PLY / STL.
    origin : {"auto", "none"} or None
        World offset (:func:`surfopt.mesh.world_offset`); None: auto for georeferenced inputs,
        none otherwise.
    solid : float or None
        Watertight print solid with its base this far below the lowest point.
    color : str or None
        An RGB image aligned with the grid (:func:`surfopt.io.color.read_color`).
    error_map : str or None
        Also write the signed error raster here (.tif georeferenced like the input, or .npy).
    max_nodata, max_depth_jump : float or None
        Face cuts (:func:`surfopt.mesh.faces_to_keep`).
    up : {"z", "y"}
        Up axis of PLY, OBJ and STL (:func:`surfopt.export.mesh.encode_mesh`); glTF is always
        +Y up.
    print_size : float or None
        Scale the solid so that its longer horizontal side is this many millimetres, its top
        up, standing on z = 0 (:func:`surfopt.export.orient.to_print`).
    print_base : float or None
        With ``print_size``: the base's thickness in millimetres of the print (instead of
        ``solid``, which is in world units).
    """

    ascii: bool = False
    origin: str | None = None
    solid: float | None = field(default=None, metadata=UNTILED)
    color: str | None = field(default=None, metadata=UNTILED)
    error_map: str | None = field(default=None, metadata=UNTILED)
    max_nodata: float | None = None
    max_depth_jump: float | None = None
    up: str = "z"
    print_size: float | None = field(default=None, metadata=UNTILED)
    print_base: float | None = field(default=None, metadata=UNTILED)

    def __post_init__(self):
        from ..mesh import ORIGIN_MODES, mesh_options
        from .orient import check_up

        check_up(self.up)
        _check_print(self)

        if self.origin is not None and self.origin not in ORIGIN_MODES:
            raise ParameterError(f"--origin must be auto or none, got {self.origin!r}")
        if self.solid is not None:
            b = float(self.solid)
            if not (math.isfinite(b) and b > 0):
                raise ParameterError(f"--solid: the base must be a positive distance, got {b!r}")
        if self.error_map is not None:
            ext = Path(os.fspath(self.error_map)).suffix.lower()
            if ext not in ERROR_MAP_EXTENSIONS:
                raise ParameterError(
                    f"--error-map {self.error_map}: unsupported type {ext or '(none)'!r}; use "
                    f"{' or '.join(ERROR_MAP_EXTENSIONS)}"
                )
        mesh_options(self.max_nodata, self.max_depth_jump)


def _check_print(options: ExportOptions) -> None:
    for flag, value in (("--print-size", options.print_size), ("--print-base", options.print_base)):
        if value is not None and not (math.isfinite(float(value)) and float(value) > 0):
            raise ParameterError(f"{flag} must be a positive number of millimetres, got {value!r}")
    if options.print_base is not None and options.print_size is None:
        raise ParameterError("--print-base needs --print-size (the base is in print millimetres)")
    if options.print_size is None:
        return
    if options.solid is None and options.print_base is None:
        raise ParameterError(
            "--print-size scales a print solid: give --solid BASE (world units) or "
            "--print-base MM (millimetres)"
        )
    if options.solid is not None and options.print_base is not None:
        raise ParameterError(
            "--solid BASE and --print-base MM both set the base's thickness; give one"
        )


@dataclass
class Bundle:
    """What :func:`bundle` returns.

    Attributes
    ----------
    files : dict of {Path: bytes}
        Every file to write, the mesh files first.
    report : dict
        Report fields: ``world_offset``, ``faces_exported``, ``solid``, ``color``, ``outputs``.
    """

    files: dict = field(default_factory=dict)
    report: dict = field(default_factory=dict)


def companion_paths(surface, mesh_paths, options: ExportOptions) -> list[Path]:
    """Every path :func:`bundle` will write for these meshes, after checking, before the work,
    what can be checked: ``.terrain`` needs a CRS and no solid; float32 formats (STL, glTF)
    need a world offset for coordinates float32 would round; the colour image must read and
    fit the grid.

    Raises
    ------
    ParameterError, InputError
    """
    from ..grid import GridSurface
    from ..mesh import world_coordinates, world_offset
    from .mesh import FLOAT32_FORMATS

    paths = [Path(os.fspath(q)) for q in mesh_paths]
    exts = {p.suffix.lower() for p in paths}
    if ".terrain" in exts:
        _check_terrain(surface, options)
    if options.print_size is not None and surface.kind == "cylinder":
        raise ParameterError("--print-size applies to height and range images, not to scans")
    if options.color is not None:
        from ..io.color import read_color

        read_color(options.color, surface)
    pixels = isinstance(surface, GridSurface)  # a frame (tiled raster): checked by bundle
    if pixels and exts & set(FLOAT32_FORMATS) and options.print_size is None:  # a print: mm
        # A sample of the valid points (every one up to 10^5) stands for the mesh's extent.
        flat = np.flatnonzero(surface.valid)
        flat = flat[:: max(1, len(flat) // 100_000)]
        rr, cc = np.divmod(flat, surface.shape[1])
        world = world_coordinates(surface, rr, cc, surface.z[rr, cc])
        _check_float32(exts, world - world_offset(surface, world, options.origin))
    out: list[Path] = []
    for p in paths:
        out.append(p)
        ext = p.suffix.lower()
        if surface.crs is not None and ext != ".terrain":
            out.append(p.with_suffix(".prj"))
        coloured = options.color is not None or (pixels and surface.color is not None)
        if coloured and ext == ".obj":
            out += [p.with_suffix(".mtl"), p.with_suffix(".png")]
    if options.error_map is not None:
        out.append(Path(os.fspath(options.error_map)))
    return out


def _check_float32(exts, vertices) -> None:
    """Refuse float32 formats (STL, glTF) for coordinates float32 would round."""
    from .mesh import FLOAT32_FORMATS, needs_float64

    if set(exts) & set(FLOAT32_FORMATS) and needs_float64(vertices):
        fmt = sorted(set(exts) & set(FLOAT32_FORMATS))[0]
        raise ParameterError(
            f"{fmt} stores float32 coordinates, which would round these world coordinates; "
            "subtract a world offset (--origin auto) or write PLY"
        )


def _check_terrain(surface, options: ExportOptions) -> None:
    if options.solid is not None or options.print_size is not None:
        raise ParameterError("--solid does not apply to .terrain (a terrain tile is a surface)")
    if surface.crs is None:
        raise ParameterError(
            ".terrain needs a georeferenced input with a CRS (a GeoTIFF), to place the tile "
            "on the globe"
        )


def bundle(
    surface,
    result,
    mesh_paths,
    options: ExportOptions,
    *,
    evaluation=None,
    keep=None,
    heights=None,
) -> Bundle:
    """Encode the mesh of ``result`` for every output path, with its companion files.

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
        A frame (a raster meshed by tiles, no pixels) needs ``keep`` and ``heights``.
    result : Result
    mesh_paths : list of path
        The writer of each is chosen by its extension (:data:`MESH_WRITERS`).
    options : ExportOptions
    evaluation : Evaluation, optional
        With an ``error_map``; needed when ``options.error_map`` is set.
    keep : ndarray of shape (m,), bool, optional
        Faces to export (default: :func:`surfopt.mesh.faces_to_keep` with the options' cuts).
    heights : ndarray of shape (n,), optional
        Vertex heights when ``result.vertices_z`` is None (default: the grid's).

    Returns
    -------
    Bundle
        ``files`` maps each path to its bytes. ``.prj`` files sit beside every mesh when the
        surface's CRS is known (it describes world coordinates: add ``world_offset``). A
        ``.terrain`` output gets WGS 84 longitude/latitude and no offset.
    """
    from ..grid import GridSurface
    from ..mesh import faces_to_keep, to_mesh, vertex_heights, world_offset

    paths = [Path(os.fspath(p)) for p in mesh_paths]
    for p in paths:
        if p.suffix.lower() not in MESH_WRITERS:
            raise ParameterError(
                f"{p}: unsupported output type {p.suffix or '(none)'!r}; use "
                f"{' '.join(MESH_WRITERS)}"
            )
    # a coloured scan's own colours, unless --color gives others
    texture = surface.color if isinstance(surface, GridSurface) else None
    if options.color is not None:
        from ..io.color import read_color

        texture = read_color(options.color, surface)
    rc = np.asarray(result.vertices_rc, dtype=np.float64).reshape(-1, 2)
    heights = vertex_heights(surface, result, heights)
    world = surface.frame.world(rc[:, 0], rc[:, 1], heights)
    offset = world_offset(surface, world, options.origin)
    if keep is None:
        keep = faces_to_keep(
            surface, np.rint(rc).astype(np.int64), result.triangles,
            max_nodata=options.max_nodata, max_depth_jump=options.max_depth_jump,
        )  # fmt: skip
    placed = {"keep": keep, "heights": heights}
    mesh, printed = _shaped_mesh(surface, result, options, offset, texture, placed)
    _check_float32({p.suffix.lower() for p in paths}, mesh.vertices)
    out = Bundle()
    terrain_tile = None
    for p in paths:
        ext = p.suffix.lower()
        m = mesh
        if ext == ".terrain":
            m = _lonlat_mesh(surface, to_mesh(surface, result, **placed), options)
            terrain_tile = m.metadata["terrain_tile"]
        data = encode_mesh(m, ext, ascii=options.ascii, name=p.name, up=options.up)
        if isinstance(data, dict):
            out.files[p] = data.pop(p.name)
            out.files.update({p.parent / name: blob for name, blob in data.items()})
        else:
            out.files[p] = data
        if surface.crs is not None and ext != ".terrain":
            out.files[p.with_suffix(".prj")] = prj_bytes(surface.crs)
    if options.error_map is not None:
        if evaluation is None or evaluation.error_map is None:
            raise ValueError("bundle: --error-map needs an evaluation with its error_map")
        ep = Path(os.fspath(options.error_map))
        out.files[ep] = error_map_bytes(surface, evaluation.error_map, ep.suffix)
    out.report = {
        "world_offset": [float(x) for x in printed.get("world_offset", offset)],
        "faces_exported": int(len(mesh.faces)),
        "vertices_exported": int(len(mesh.vertices)),
        "up": options.up,
    }
    if terrain_tile is not None:  # the TMS tile (z/x/y, rectangle) a .terrain output is
        out.report["terrain_tile"] = terrain_tile
    if mesh.metadata.get("metres_per_unit"):
        out.report["metres_per_unit"] = float(mesh.metadata["metres_per_unit"])
    if printed.get("solid_base") is not None:
        out.report["solid_base"] = printed["solid_base"]
    if "print" in printed:
        out.report["print"] = printed["print"]
    if options.color is not None:
        out.report["color"] = str(options.color)
    elif texture is not None:
        out.report["color"] = "the scan's vertex colours"
    return out


def _shaped_mesh(surface, result, options: ExportOptions, offset, texture, placed):
    """The mesh every output of :func:`bundle` is encoded from: the surface (or solid) less the
    world offset, with its units, or, with ``print_size``, the solid scaled for a slicer.

    ``placed`` holds the faces kept and the vertex heights (``keep``, ``heights`` of
    :func:`surfopt.mesh.to_mesh`).

    Returns
    -------
    mesh : trimesh.Trimesh
    printed : dict
        Report fields: ``solid_base`` (world units), and for a print ``print`` (``size_mm``,
        ``base_mm``, ``scale`` in mm per world unit) and the ``world_offset`` that makes
        ``world = R^T exported / scale + world_offset`` (R: :func:`orient.print_frame`).
    """
    from ..mesh import to_mesh
    from .orient import frame_of, metres_per_unit, print_scale, to_print

    solid = options.solid
    kw = {"offset": offset, **placed}
    if options.print_size is None:
        mesh = to_mesh(surface, result, texture=texture, solid=solid, **kw)
        units = metres_per_unit(surface.crs)
        if units is not None:  # glTF is in metres
            mesh.metadata["metres_per_unit"] = units
        return mesh, {"solid_base": None if solid is None else float(solid)}
    top = to_mesh(surface, result, **kw)
    used = np.unique(np.asarray(top.faces, dtype=np.int64))
    scale = print_scale(top.vertices[used], frame_of(top), options.print_size)
    if options.print_base is not None:
        solid = float(options.print_base) / scale  # millimetres of the print, in world units
    mesh = to_mesh(surface, result, texture=texture, solid=solid, **kw)
    mesh, rot, corner = to_print(mesh, scale)
    info = {"size_mm": float(options.print_size), "base_mm": float(solid) * scale}
    info["scale"] = scale
    return mesh, {
        "solid_base": float(solid),
        "print": info,
        "world_offset": rot.T @ corner + np.asarray(offset, dtype=np.float64),
    }


def _lonlat_mesh(surface, mesh, options: ExportOptions):
    """The same mesh with WGS 84 longitude, latitude (degrees) and height, for quantized-mesh."""
    import pyproj
    import trimesh

    _check_terrain(surface, options)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if surface.crs.epsg == 4326:
        lon, lat = v[:, 0], v[:, 1]
    else:
        tr = pyproj.Transformer.from_crs(
            pyproj.CRS.from_wkt(surface.crs.wkt), "EPSG:4326", always_xy=True
        )
        lon, lat = tr.transform(v[:, 0], v[:, 1])
    out = trimesh.Trimesh(
        vertices=np.c_[lon, lat, v[:, 2]], faces=mesh.faces, process=False, validate=False
    )
    from .tms import smallest_tile

    level, x, y, rect = smallest_tile((lon.min(), lat.min(), lon.max(), lat.max()))
    out.metadata["terrain_rectangle"] = rect
    out.metadata["terrain_tile"] = {"z": level, "x": x, "y": y, "scheme": "tms",
                                    "projection": "EPSG:4326", "rectangle": list(rect)}  # fmt: skip
    return out
