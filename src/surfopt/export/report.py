"""The JSON error report (``--report``): enough to recompute the error from the input grid."""

from __future__ import annotations

import json

import numpy as np

from ..version import __version__


def build_report(
    surface, result, evaluation, *, input_path=None, extra=None, error_stats=None
) -> dict:
    """The report of ``../shared/INTERFACE.md`` as a JSON-ready dict.

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
        Only its frame is read (kind, shape, spacing, origin, georeferencing).
    result : Result
    evaluation : Evaluation
        Of ``result`` on ``surface`` (from :func:`surfopt.evaluation.eq1.evaluate`), or any
        object with its ``sse``, ``rmse``, ``max_error``, ``valid_points``, ``uncovered`` and
        ``error_map`` (None when the map was never held whole: a tiled raster).
    input_path : str, optional
    extra : dict, optional
        Merged in last (for example ``baselines``).
    error_stats : dict, optional
        :func:`error_statistics`' fields when they were gathered without a whole error map
        (default: computed from ``evaluation.error_map`` when there is one).
    """
    frame = surface.frame
    rep = {
        "surfopt_version": __version__,
        "input": None if input_path is None else str(input_path),
        "kind": frame.kind,
        "grid_shape": [int(frame.shape[0]), int(frame.shape[1])],
        "valid_points": int(evaluation.valid_points),
        "method": result.method,
        "seed": result.seed,
        "n_vertices": int(result.n_vertices),
        "sse": float(evaluation.sse),
        "rmse": float(evaluation.rmse),
        "max_error": float(evaluation.max_error),
        "uncovered_points": int(evaluation.uncovered),
        "seconds": float(result.seconds),
        "evaluations": int(result.evaluations),
        "stopped_by": result.info.get("stopped_by"),
        "spacing": [float(s) for s in frame.spacing],
        "origin": [float(o) for o in frame.origin],
        "vertices_rc": _rc_list(result.vertices_rc),
        "triangles": np.asarray(result.triangles, dtype=int).tolist(),
        "history": [[int(e), float(s), float(b)] for e, s, b in result.history],
    }
    if error_stats is None and evaluation.error_map is not None:
        error_stats = error_statistics(evaluation.error_map)
    if error_stats is not None:
        rep.update(error_stats)
    rep.update(georeferencing(frame))
    if result.vertices_z is not None:
        rep["vertices_z"] = np.asarray(result.vertices_z, dtype=float).tolist()
    if result.info:
        rep["info"] = _jsonable(result.info)
    if extra:
        rep.update(_jsonable(extra))
    return rep


def error_statistics(error_map: np.ndarray) -> dict:
    """Mean absolute error and the 95th/99th percentiles of |error| over the covered points.

    Parameters
    ----------
    error_map : ndarray of shape (H, W)
        Signed errors, NaN where there is no data or no triangle.

    Returns
    -------
    dict with ``mean_abs_error``, ``abs_error_p95``, ``abs_error_p99`` (0 for an empty map)
    """
    err = np.abs(np.asarray(error_map, dtype=np.float64))
    err = err[np.isfinite(err)]
    if not err.size:
        return {"mean_abs_error": 0.0, "abs_error_p95": 0.0, "abs_error_p99": 0.0}
    p95, p99 = np.percentile(err, [95, 99])
    return {
        "mean_abs_error": float(err.mean()),
        "abs_error_p95": float(p95),
        "abs_error_p99": float(p99),
    }


def georeferencing(surface) -> dict:
    """``crs`` (wkt, epsg, name, units, geographic), ``transform`` [a, b, c, d, e, f] and
    ``z_units`` of a georeferenced surface (or frame); nothing for the others."""
    out: dict = {}
    if surface.transform is not None:
        out["transform"] = [float(t) for t in surface.transform]
    if surface.crs is not None:
        c = surface.crs
        out["crs"] = {
            "name": c.name,
            "epsg": c.epsg,
            "units": c.units,
            "geographic": bool(c.geographic),
            "wkt": c.wkt,
        }
    if surface.transform is not None or surface.z_units is not None:
        out["z_units"] = surface.z_units
    return out


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def report_bytes(report: dict) -> bytes:
    """UTF-8 JSON, one top-level key a line (long lists stay on their line, compact)."""
    lines = [
        f"  {json.dumps(k)}: {json.dumps(v, separators=(',', ':'), allow_nan=False)}"
        for k, v in report.items()
    ]
    return ("{\n" + ",\n".join(lines) + "\n}\n").encode("utf-8")


def _rc_list(vertices_rc) -> list:
    """Grid points as whole numbers; free positions (fractional) as they are."""
    rc = np.asarray(vertices_rc)
    return (rc.astype(float) if rc.dtype.kind == "f" else rc.astype(int)).tolist()
