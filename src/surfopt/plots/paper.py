"""The paper experiments' figures (Huang & Ho Figs. 7/9/13, 10/14, 11/15)."""

from __future__ import annotations

import numpy as np

from .common import png, pyplot

LABELS = {"ega": "EGA (2-D OAX)", "fga": "FGA (grid-line crossover + repair)"}
COLORS = {"ega": "tab:red", "fga": "tab:blue"}


def _png(fig) -> bytes:
    return png(fig, dpi=90)


def _best_at(history, xs):
    """Best-so-far of a ``[[evaluations, best], ...]`` history at evaluation counts ``xs``."""
    h = np.asarray(history, dtype=float)
    k = np.searchsorted(h[:, 0], xs, side="right") - 1
    return np.where(k >= 0, h[np.clip(k, 0, None), 1], np.nan)


def convergence_png(exp, results: dict) -> bytes:
    """Figs. 7/9/13: best error against Fits (a) and against generations (b), over seeds."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    emax = max(r["history"][-1][0] for runs in results.values() for r in runs)
    xs = np.linspace(0, emax, 400)
    for m, runs in results.items():
        c = COLORS.get(m, None)
        curves = np.array([_best_at(r["history"], xs) for r in runs])
        with np.errstate(all="ignore"):
            ok = np.isfinite(curves).all(axis=0)
        ax = axes[0]
        ax.fill_between(
            xs[ok], np.min(curves[:, ok], 0), np.max(curves[:, ok], 0), color=c, alpha=0.2
        )
        ax.plot(
            xs[ok],
            np.median(curves[:, ok], 0),
            color=c,
            lw=2,
            label=f"{LABELS[m]}, median of {len(runs)}",
        )
        # up to the last generation every run completed, so each point summarises all seeds
        G = min(len(r["best_per_generation"]) for r in runs)
        gen = np.array([r["best_per_generation"][:G] for r in runs], dtype=float).reshape(
            len(runs), G
        )
        g = np.arange(G)
        ax = axes[1]
        if G:
            ax.fill_between(g, gen.min(0), gen.max(0), color=c, alpha=0.2)
            ax.plot(g, np.median(gen, 0), color=c, lw=2, label=LABELS[m])
    axes[0].set_xlabel("fitness evaluations (Fits)")
    axes[1].set_xlabel("generation")
    for ax in axes:
        ax.set_ylabel(f"best {exp.error_label}")
        if exp.surface is not None:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_title(f"{exp.title}: best error vs Fits (band: min-max over seeds)")
    axes[1].set_title("best error vs generation")
    return _png(fig)


def _representative(runs):
    """The run whose final error is the median (lower middle for an even count)."""
    order = sorted(range(len(runs)), key=lambda i: (runs[i]["best_sse"], runs[i]["seed"]))
    return runs[order[(len(order) - 1) // 2]]


def _panels(results):
    panels = []
    for m, runs in results.items():
        r = _representative(runs)
        snap = r["snapshots"].get("1")
        if snap is not None:
            panels.append((m, r, "after generation 1", np.asarray(snap)))
        panels.append(
            (m, r, f"after {r['generations']} generations (final)", np.asarray(r["vertices_rc"]))
        )
    return panels


def points_png(exp, results: dict) -> bytes:
    """Figs. 10/14: point locations (and their Delaunay mesh) of the median run per method."""
    from matplotlib.tri import Triangulation

    from ..evaluation.eq1 import delaunay, sse

    plt = pyplot()
    panels = _panels(results)
    cols = 2
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(
        rows, cols, figsize=(5.2 * cols, 5.0 * rows), constrained_layout=True, squeeze=False
    )
    H, W = exp.shape
    for ax, (m, r, when, v) in zip(axes.ravel(), panels):
        if exp.opt is not None:
            ax.imshow(exp.opt, cmap="Greys", vmin=0, vmax=2.5, interpolation="nearest")
            mask = np.zeros(exp.shape, bool)
            mask[v[:, 0], v[:, 1]] = True
            hit = mask & exp.opt
            ax.plot(v[:, 1], v[:, 0], "o", color="tab:red", ms=5, label="selected, wrong")
            ax.plot(
                np.nonzero(hit)[1],
                np.nonzero(hit)[0],
                "o",
                color="tab:green",
                ms=5,
                label="selected, right",
            )
            err = int(np.count_nonzero(mask != exp.opt))
            ax.legend(loc="lower right", fontsize=7)
        else:
            ax.imshow(exp.surface.z, cmap="gray", interpolation="nearest")
            tri = delaunay(v)
            ax.triplot(Triangulation(v[:, 1], v[:, 0], tri), color="tab:orange", lw=0.6)
            ax.plot(v[:, 1], v[:, 0], ".", color="tab:red", ms=4)
            err = sse(exp.surface, v)
        ax.set_xlim(-0.5, W - 0.5)
        ax.set_ylim(H - 0.5, -0.5)
        ax.set_title(f"{m.upper()} seed {r['seed']}, {when}\nerror {err:.5g}", fontsize=9)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    fig.suptitle(f"{exp.title}: point locations (median run of each method)")
    return _png(fig)


def surface_png(exp, results: dict) -> bytes:
    """Figs. 11/15: the original surface and the meshes of the median runs, in 3-D."""
    from ..evaluation.eq1 import delaunay, sse

    plt = pyplot()
    panels = _panels(results)
    n = len(panels) + 1
    cols = 3
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=(5.0 * cols, 4.4 * rows), constrained_layout=True)
    H, W = exp.shape
    z = exp.surface.z
    rr, cc = np.mgrid[0:H, 0:W]
    # the face is seen from the scanner (heights towards the viewer), the function obliquely
    elev, azim = (25, -60) if exp.name == "function" else (62, -90)
    cmap = "viridis" if exp.name == "function" else "bone"
    ax = fig.add_subplot(rows, cols, 1, projection="3d")
    ax.plot_surface(cc, rr, z, cmap=cmap, linewidth=0, antialiased=True)
    ax.set_title("original surface", fontsize=9)
    ax.view_init(elev, azim)
    for k, (m, r, when, v) in enumerate(panels, start=2):
        ax = fig.add_subplot(rows, cols, k, projection="3d")
        tri = delaunay(v)
        ax.plot_trisurf(
            v[:, 1],
            v[:, 0],
            z[v[:, 0], v[:, 1]],
            triangles=tri,
            cmap=cmap,
            linewidth=0.1,
            edgecolor="k",
        )
        ax.set_title(
            f"{m.upper()} seed {r['seed']}, {when}\nerror {sse(exp.surface, v):.5g}", fontsize=9
        )
        ax.view_init(elev, azim)
    for ax in fig.axes:
        ax.set_xlabel("col")
        ax.set_ylabel("row")
        ax.invert_yaxis()
    fig.suptitle(f"{exp.title}: reconstructed surfaces")
    return _png(fig)
