"""Pictures: the height image with the mesh drawn over it, beside the error map."""

from __future__ import annotations

import io

import numpy as np

from .common import bounded_aspect


def overview_png(surface, result, evaluation, *, title: str | None = None, dpi: int = 110) -> bytes:
    """PNG bytes: left, the grid with the mesh's edges; right, the signed error map.

    Parameters
    ----------
    surface : GridSurface
    result : Result
    evaluation : Evaluation
        Computed with ``error_map=True``.
    title : str, optional
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    H, W = surface.shape
    v = np.asarray(result.vertices_rc)
    aspect, img_aspect = bounded_aspect(H, W)
    fig, axes = plt.subplots(1, 2, figsize=(12, 6 * aspect + 0.8), constrained_layout=True)
    ax = axes[0]
    im = ax.imshow(
        np.ma.masked_invalid(surface.z), cmap="terrain", interpolation="nearest", aspect=img_aspect
    )
    tri = Triangulation(v[:, 1], v[:, 0], np.asarray(result.triangles))
    lw = float(np.clip(40.0 / np.sqrt(max(len(v), 1)), 0.15, 0.8))
    ax.triplot(tri, color="k", lw=lw, alpha=0.7)
    ax.plot(v[:, 1], v[:, 0], ".", color="crimson", ms=max(1.0, 3 * lw))
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    ax.set_title(f"{len(v)} vertices, {len(result.triangles)} triangles ({result.method})")
    fig.colorbar(im, ax=ax, shrink=0.8, label="height")
    ax = axes[1]
    err = evaluation.error_map
    lim = float(np.nanmax(np.abs(err))) if err is not None and np.isfinite(err).any() else 1.0
    im = ax.imshow(
        err, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest", aspect=img_aspect
    )
    ax.set_title(
        f"error z - mesh: SSE {evaluation.sse:.4g}, RMSE {evaluation.rmse:.3g}, max {evaluation.max_error:.3g}"
    )
    fig.colorbar(im, ax=ax, shrink=0.8, label="error")
    for a in axes:
        a.set_xlabel("column")
        a.set_ylabel("row")
    if title:
        fig.suptitle(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()
