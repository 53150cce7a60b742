"""The files one conversion reads and writes, checked before any work.

Every output is named and checked (folder writable, name length, extension, not an input, not
another output, not a sidecar another output would replace) before a pixel is optimized, so a
conversion that would fail to write fails first, and writes nothing.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import ParameterError

#: What each sidecar of a mesh is, by suffix, for the message of :func:`check_sidecars`.
SIDECAR_ROLES = {".prj": "projection file", ".mtl": "material file", ".png": "texture"}


def input_files(input_path, options) -> list[Path]:
    """Every file a conversion reads: the input and any importer option naming a file
    (``intrinsics``, and whatever the importers add), and the ``--color`` image."""
    out = [Path(str(input_path))]
    if options.export.color is not None:
        out.append(Path(os.fspath(options.export.color)))
    for v in options.importer.values():
        if isinstance(v, (str, os.PathLike)) and os.path.isfile(v):
            out.append(Path(os.fspath(v)))
    return out


def output_paths(output_path, *, report_path=None, picture_path=None, error_map=None) -> dict:
    """The checked output names of one conversion, by role.

    Returns
    -------
    dict
        ``{"mesh": [Path, ...], "report": Path or None, "picture": Path or None,
        "error_map": Path or None}``.
    """
    from ..export import MESH_WRITERS, check_writable
    from ..export.raster import ERROR_MAP_EXTENSIONS

    if output_path is None:  # a conversion that writes only tiles (--tiles-out)
        outs = []
    elif isinstance(output_path, (str, os.PathLike)):
        outs = [output_path]
    else:
        outs = list(output_path)
    return {
        "mesh": [check_writable(p, tuple(MESH_WRITERS)) for p in outs if p is not None],
        "report": None if report_path is None else check_writable(report_path, (".json",)),
        "picture": None if picture_path is None else check_writable(picture_path, (".png",)),
        "error_map": None if error_map is None else check_writable(error_map, ERROR_MAP_EXTENSIONS),
    }


def all_outputs(paths: dict) -> list[Path]:
    """Every named output of :func:`output_paths`, meshes first."""
    extra = (paths["report"], paths["picture"], paths.get("error_map"))
    return [*paths["mesh"], *(p for p in extra if p is not None)]


def check_companions(surface, paths: dict, export, inputs) -> None:
    """Check the files written beside the meshes (``.prj``, ``.mtl`` + texture) as the named
    outputs are checked, and that no named output is one of them.

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
    paths : dict
        From :func:`output_paths`.
    export : ExportOptions
    inputs : list of Path
    """
    from ..export import check_writable, companion_paths
    from ..export.files import check_not_inputs

    companions = companion_paths(surface, paths["mesh"], export)
    for q in companions:
        check_writable(q)
    # companion_paths lists the meshes (and the error map) again, with their sidecars: only
    # the sidecars are new (o.ply and o.obj share one o.prj), and one that is also the
    # picture or the report would be overwritten by it
    own = {*paths["mesh"], paths["error_map"]}
    sidecars = list(dict.fromkeys(q for q in companions if q not in own))
    check_sidecars(paths, sidecars)
    check_not_inputs([*all_outputs(paths), *sidecars], inputs)


def check_sidecars(paths: dict, sidecars: list) -> None:
    """Refuse a named output (picture, report, error map) that is one of the files written
    beside a mesh (``.prj``, ``.mtl``, texture), which it would silently replace."""
    from ..export.files import check_not_inputs

    named = {"--picture": paths["picture"], "--report": paths["report"]}
    named["--error-map"] = paths.get("error_map")
    for option, out in named.items():
        if out is None:
            continue
        for q in sidecars:
            try:
                check_not_inputs([out], [q])  # same file: path, inode or case-folded name
            except ParameterError:
                role = SIDECAR_ROLES.get(q.suffix.lower(), "companion file")
                mesh = next((m for m in paths["mesh"] if m.with_suffix(q.suffix) == q), None)
                raise ParameterError(
                    f"{out}: {option} would overwrite the {role} of {mesh or 'the mesh'} "
                    f"({q}); choose another name"
                ) from None
