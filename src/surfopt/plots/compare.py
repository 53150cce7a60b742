"""``surfopt compare``'s pictures: meshes side by side, error maps, error against n."""

from __future__ import annotations

import math

import numpy as np

from ..grid import GridSurface
from .common import bounded_aspect
from .common import palette_png as _png
from .common import pyplot as _plt


def _panels(k: int, aspect: float, width: float = 4.2):
    plt = _plt()
    cols = min(4, max(1, k))
    rows = int(math.ceil(k / cols))
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(width * cols, width * aspect * rows + 0.9),
        squeeze=False,
        constrained_layout=True,
        dpi=90,
    )
    for ax in axes.ravel()[k:]:
        ax.axis("off")
    return fig, axes.ravel()[:k]


def meshes_png(surface: GridSurface, runs, *, title: str = "") -> bytes:
    """The meshes side by side: the height image with each mesh's (x, y) edges over it."""
    from matplotlib.tri import Triangulation

    ok = [r for r in runs if r.ok]
    H, W = surface.shape
    aspect, img_aspect = bounded_aspect(H, W)
    fig, axes = _panels(max(1, len(ok)), aspect)
    zimg = np.ma.masked_invalid(surface.z)
    for ax, r in zip(axes, ok):
        ax.imshow(zimg, cmap="terrain", interpolation="nearest", aspect=img_aspect)
        v = r.vertices
        tri = Triangulation(v[:, 0], v[:, 1], r.triangles)
        lw = float(np.clip(25.0 / np.sqrt(max(len(v), 1)), 0.1, 0.6))
        ax.triplot(tri, color="k", lw=lw, alpha=0.8)
        ax.set_xlim(-0.5, W - 0.5)
        ax.set_ylim(H - 0.5, -0.5)
        ax.set_title(f"{r.method}: {r.score.n_vertices} vertices", fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    if title:
        fig.suptitle(title)
    return _png(fig)


def errors_png(surface: GridSurface, runs, *, title: str = "") -> bytes:
    """Error maps ``z - mesh`` on one colour scale; gap points in magenta."""
    from matplotlib.colors import ListedColormap

    ok = [r for r in runs if r.ok and r.score.error_map is not None]
    H, W = surface.shape
    aspect, img_aspect = bounded_aspect(H, W)
    fig, axes = _panels(max(1, len(ok)), aspect)
    lims = [np.nanpercentile(np.abs(r.score.error_map), 99.5) for r in ok]
    lim = float(max([v for v in lims if np.isfinite(v)] or [1.0])) or 1.0
    im = None
    for ax, r in zip(axes, ok):
        s = r.score
        im = ax.imshow(
            s.error_map,
            cmap="RdBu_r",
            vmin=-lim,
            vmax=lim,
            interpolation="nearest",
            aspect=img_aspect,
        )
        if s.gaps:
            ax.imshow(
                np.ma.masked_where(~s.gap_mask, np.ones((H, W))),
                cmap=ListedColormap(["magenta"]),
                interpolation="nearest",
                aspect=img_aspect,
            )
        ax.set_title(
            f"{r.method}: SSE {s.sse:.3g}, max {s.max_error:.3g}\n{s.gaps} gaps, {s.folds} folds",
            fontsize=9,
        )
        ax.set_xticks([])
        ax.set_yticks([])
    if im is not None:
        fig.colorbar(im, ax=list(axes), shrink=0.7, label="z - mesh (gaps magenta)")
    if title:
        fig.suptitle(title)
    return _png(fig)


def sweep_png(rows, *, title: str = "") -> bytes:
    """SSE against n, log-log, one line per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True, dpi=110)
    for m in dict.fromkeys(r["method"] for r in rows):
        pts = sorted(
            (r["vertices"], r["sse"]) for r in rows if r["method"] == m and r["status"] == "ok"
        )
        pts = [(k, e) for k, e in pts if e and e > 0]
        if pts:
            k, e = zip(*pts)
            ax.loglog(k, e, "o-", label=m, ms=4)
    ax.set_xlabel("vertices")
    ax.set_ylabel("SSE (gaps penalised)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return _png(fig)
