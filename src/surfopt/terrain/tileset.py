"""A DEM to a Cesium quantized-mesh tileset: ``DIR/layer.json`` and ``DIR/{z}/{x}/{y}.terrain``.

:func:`plan_tileset` reads the DEM and lists the tiles; :func:`build_tileset` meshes them on an
executor (this process, a local pool or Dask, as the tiled path) level by level, staging every
file in a new directory beside ``DIR`` that replaces ``DIR`` only when all are written, and
returns the report.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError
from ..export import tms as scheme
from .sample import Dem, check_max_zoom, crop_for, read_dem
from .tile import TileTask, build_tile, tile_bound


@dataclass
class TilesetPlan:
    dem: Dem
    max_zoom: int
    tiles: list  # (level, x, y)
    available: list


def plan_tileset(dem_path, max_zoom=None) -> TilesetPlan:
    """Read the DEM and list the tiles of levels 0..``max_zoom`` (default: the shallowest
    level whose samples are as dense as the DEM's pixels, :func:`scheme.max_zoom_for`)."""
    max_zoom = check_max_zoom(max_zoom)
    dem = read_dem(dem_path)
    if max_zoom is None:
        max_zoom = scheme.max_zoom_for(dem.pixel_degrees)
    if tile_bound(max_zoom, dem.h_range) <= 0:
        raise ParameterError(
            f"--max-zoom {max_zoom}: its error bound ({scheme.level_error(max_zoom):.3g} m) is "
            "below the height quantization of this DEM's range; choose a lower level"
        )
    available = scheme.available_ranges(max_zoom, dem.bounds)
    return TilesetPlan(dem, max_zoom, scheme.tile_list(max_zoom, dem.bounds), available)


def layer_json(plan: TilesetPlan, name: str) -> dict:
    """The tileset's ``layer.json`` (TileJSON 2.1 as ``CesiumTerrainProvider`` reads it)."""
    return {
        "tilejson": "2.1.0",
        "name": name,
        "description": "surfopt: every tile within Cesium's maximum geometric error of its level",
        "version": "1.0.0",
        "format": "quantized-mesh-1.0",
        "scheme": "tms",
        "projection": "EPSG:4326",
        "tiles": ["{z}/{x}/{y}.terrain?v={version}"],
        "minzoom": 0,
        "maxzoom": plan.max_zoom,
        "bounds": [round(float(b), 9) for b in plan.dem.bounds],
        "available": plan.available,
        "extensions": ["octvertexnormals"],
    }


def build_tileset(
    dem_path,
    out_dir,
    *,
    max_zoom=None,
    gzip=False,
    method="ega",
    seed=0,
    time_limit=1.0,
    workers=None,
    scheduler=None,
    progress=None,
) -> dict:
    """Write the tileset of ``dem_path`` into ``out_dir`` (all files or none).

    Parameters
    ----------
    dem_path : path
        Any raster rasterio reads with a CRS (band 1; no data honoured).
    out_dir : path
        Created, or replaced when it holds an earlier tileset (a ``layer.json``) or nothing.
    max_zoom : int, optional
    gzip : bool
        Gzip every tile (serve them with ``Content-Encoding: gzip``).
    method : str
        The optimizer run after greedy at each tile; ``"greedy"`` skips it.
    time_limit : float
        Seconds per optimizer run per tile.
    workers, scheduler
        As :class:`surfopt.tiles.TileExecutor`.

    Returns
    -------
    dict
        The report: levels, tiles, bytes, per-level vertices / SSE against greedy's.
    """
    from ..optimize import registry
    from ..tiles.executor import TileExecutor

    registry.get(method)  # an unknown method is refused before any tile is made
    out = Path(os.fspath(out_dir))
    if out.exists() and not (
        out.is_dir() and (not any(out.iterdir()) or (out / "layer.json").exists())
    ):
        raise ParameterError(
            f"{out}: exists and is not a tileset; choose a new directory (it is written whole)"
        )
    t0 = time.perf_counter()
    plan = plan_tileset(dem_path, max_zoom)
    dem = plan.dem
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    stage.chmod(0o755)  # mkdtemp makes it private; a web server must read the tileset
    levels = {}
    try:
        with TileExecutor(workers=workers, scheduler=scheduler) as ex:
            ex.warm_up()
            for level in range(plan.max_zoom + 1):
                tasks = [
                    TileTask(
                        level,
                        x,
                        y,
                        crop_for(dem, level, x, y),
                        dem.transform,
                        dem.crs_wkt,
                        dem.bounds,
                        tile_bound(level, dem.h_range),
                        dem.h_range,
                        method,
                        seed,
                        time_limit,
                        gzip,
                    )  # fmt: skip
                    for (lv, x, y) in plan.tiles
                    if lv == level
                ]
                done = ex.map(build_tile, tasks, progress=progress, label=f"level {level}")
                for r in done:
                    p = stage / str(r.level) / str(r.x) / f"{r.y}.terrain"
                    p.parent.mkdir(parents=True, exist_ok=True)
                    p.write_bytes(r.data)
                levels[level] = _level_stats(level, done)
        (stage / "layer.json").write_text(
            json.dumps(layer_json(plan, Path(os.fspath(dem_path)).stem), indent=1)
        )
        _replace(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return {
        "input": str(dem_path),
        "output": str(out),
        "max_zoom": plan.max_zoom,
        "bounds": list(dem.bounds),
        "height_range": list(dem.h_range),
        "tiles": len(plan.tiles),
        "bytes": int(sum(v["bytes"] for v in levels.values())),
        "gzip": bool(gzip),
        "method": method,
        "seconds": time.perf_counter() - t0,
        "levels": [levels[k] for k in sorted(levels)],
    }


def _level_stats(level, done) -> dict:
    st = [r.stats for r in done]
    g_sse = float(sum(s["greedy_sse"] for s in st))
    sse = float(sum(s["sse"] for s in st))
    g_n = int(sum(s["greedy_vertices"] for s in st))
    n = int(sum(s["vertices"] for s in st))
    return {
        "level": level,
        "geometric_error": scheme.level_error(level),
        "tiles": len(st),
        "vertices": n,
        "faces": int(sum(s["faces"] for s in st)),
        "sse": sse,
        "max_error": float(max((s["max_error"] for s in st), default=0.0)),
        "greedy_vertices": g_n,
        "greedy_sse": g_sse,
        "sse_ratio": sse / g_sse if g_sse > 0 else 1.0,
        "optimized_tiles": int(sum(bool(s["optimized"]) for s in st)),
        "samples_given_up": int(sum(s["given_up"] for s in st)),
        "bytes": int(sum(s["bytes"] for s in st)),
        "tile_seconds": float(np.sum([s["seconds"] for s in st])),
    }


def _replace(stage: Path, out: Path) -> None:
    """Move the staged tileset to ``out``; an earlier tileset there is removed afterwards."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        out.rename(old)
    stage.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
