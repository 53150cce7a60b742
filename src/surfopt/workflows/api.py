"""``surfopt.convert``: the ``convert`` command as one Python call, with the same options.

Each keyword is the command's option spelled as a Python name (``--max-nodata`` is
``max_nodata``, ``--quality best`` is ``quality="best"``); the keyword goes to the option part
that defines it (:class:`~surfopt.workflows.convert.ConvertOptions`,
:class:`~surfopt.export.ExportOptions`, :class:`~surfopt.workflows.tiled.TileOptions`), and
any other keyword is an importer option (``z_scale``, ``depth_scale``, ``fx``, ...), checked by
the importer. So the same options give the same files, byte for byte, as the command.

>>> import surfopt
>>> report = surfopt.convert("dem.tif", "dem.ply", n=5000, report="dem.json")  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses

#: Keywords of the tiling part, by their command-line names (``--tiles`` is ``tiles``).
TILE_KEYWORDS = {"tiles": "mode", "tile_size": "tile_size", "tiles_out": "tiles_out",
                 "scheduler": "scheduler"}  # fmt: skip


def convert(
    input_path, output=None, *, report=None, picture=None, progress=None, **options
) -> dict:
    """Convert one input to a mesh (and report), as ``surfopt convert`` does.

    Parameters
    ----------
    input_path : str or Path
    output : str or Path, or a list of them, optional
        Mesh file(s), by extension (optional with ``tiles_out``).
    report, picture : str or Path, optional
        ``--report`` and ``--picture``.
    progress : callable, optional
        ``progress(fraction, message)``.
    **options
        Every other ``convert`` option by its Python name: ``n``, ``fraction``, ``method``,
        ``seed``, ``time_limit``, ``max_evaluations``, ``quality``, ``preset``, ``workers``,
        ``kind``, the model options (``positions``, ...), the export options (``origin``,
        ``up``, ``max_nodata``, ``ascii``, ...), ``tiles``, ``tile_size``, ``tiles_out``,
        ``scheduler``, and the importer options (``z_scale``, ``invalid_value``, ...).

    Returns
    -------
    dict
        The report.

    Raises
    ------
    SurfoptError
        On bad input or options, before any file is written.
    """
    from ..export.bundle import ExportOptions
    from .convert import convert as run_convert
    from .options import FLAT_NAMES, ConvertOptions
    from .tiled import TileOptions

    own = (set(FLAT_NAMES) - {"importer"}) | {"baselines", "ascii"}
    export_names = {f.name for f in dataclasses.fields(ExportOptions)} - {"ascii"}
    parts: dict = {"convert": {}, "export": {}, "tiles": {}, "importer": {}}
    for key, value in options.items():
        if key in TILE_KEYWORDS:
            parts["tiles"][TILE_KEYWORDS[key]] = value
        elif key in own:
            parts["convert"][key] = value
        elif key in export_names:
            parts["export"][key] = value
        elif value is not None and value is not False:  # an importer option (unset: left out)
            parts["importer"][key] = value
    opts = ConvertOptions(
        **parts["convert"], importer=parts["importer"], export=ExportOptions(**parts["export"])
    )
    tiles = TileOptions(workers=opts.workers, **parts["tiles"])
    return run_convert(
        input_path, output, opts, report_path=report, picture_path=picture, progress=progress,
        tiles=tiles,
    )  # fmt: skip
