"""Rebuild the README's and the manual's result pictures from the code (``make pictures``).

For each input kind (a DEM, a disparity map, a face scan) it meshes a real input that an
installed package ships with the default ``ega`` and draws, side by side, a shaded relief of
the *mesh* (its linear interpolation rasterised on the grid, hill-shaded with
``matplotlib.colors.LightSource``, the triangle edges drawn thinly over it) and the signed
error ``z - mesh``; then the SSE-against-seconds curve of each run beside greedy insertion's.
The figures are reproducible from their seeds (the runs stop at a fixed evaluation count).

    .venv/bin/python docs/make_pictures.py docs/img      # about a minute
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))

#: (file stem, title, loader, n, evaluations, vertical exaggeration of the shading)
CASES = [
    (
        "render_terrain",
        "Jacksboro fault DEM (matplotlib), 344 × 403",
        "terrain",
        1386,
        400_000,
        0.05,
    ),
    ("render_range", "motorcycle disparity (scikit-image), 500 × 741", "range", 3432, 400_000, 1.0),
    ("render_face", "face000 scan (pymeshlab), unwrapped ρ(θ, ζ)", "face", 836, 400_000, 3.0),
]


def load(kind: str):
    from example_inputs import face000, jacksboro, motorcycle

    import surfopt

    if kind == "terrain":
        return surfopt.GridSurface.from_array(jacksboro())
    if kind == "range":
        return surfopt.GridSurface.from_array(motorcycle())
    return surfopt.read_surface(face000(), kind="cylinder")


def relief(ax, surface, ev, result, exaggeration):
    """Hill-shaded mesh heights (NaN outside the data) with the triangle edges."""
    from matplotlib import colormaps
    from matplotlib.colors import LightSource

    mesh_z = surface.z - ev.error_map
    valid = np.isfinite(mesh_z) & surface.valid
    filled = np.where(valid, mesh_z, np.nanmin(np.where(valid, mesh_z, np.nan)))
    ls = LightSource(azdeg=315, altdeg=40)
    rgb = ls.shade(filled, cmap=colormaps["gist_earth"], vert_exag=exaggeration, blend_mode="soft")
    rgb[~valid] = 1.0
    ax.imshow(rgb, interpolation="bilinear")
    rc = np.asarray(result.vertices_rc, dtype=float)
    ax.triplot(rc[:, 1], rc[:, 0], np.asarray(result.triangles), color="k", lw=0.15, alpha=0.55)
    ax.set_axis_off()


def error_panel(fig, ax, ev, surface):
    err = np.where(surface.valid, ev.error_map, np.nan)
    lim = float(np.nanpercentile(np.abs(err), 99)) or 1.0
    im = ax.imshow(err, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
    fig.colorbar(im, ax=ax, shrink=0.8, label="z − mesh")
    ax.set_axis_off()


def main(argv=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import surfopt

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, nargs="?", default=ROOT / "docs" / "img")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    warm = surfopt.GridSurface.from_array(np.add.outer(np.arange(20.0), np.arange(20.0)) ** 1.5)
    surfopt.optimize(warm, 20, method="greedy")  # first-call costs out of the timed greedy run
    curves = []
    for stem, title, kind, n, evaluations, exaggeration in CASES:
        surface = load(kind)
        t0 = time.perf_counter()
        greedy = surfopt.optimize(surface, n, method="greedy")
        t_greedy = time.perf_counter() - t0
        result = surfopt.optimize(surface, n, seed=0, max_evaluations=evaluations)
        ev = surfopt.evaluate(surface, result.vertices_rc, result.triangles, error_map=True)
        H, W = surface.shape
        fig, axes = plt.subplots(1, 2, figsize=(11, 11 * H / W / 2 + 0.9), layout="constrained")
        relief(axes[0], surface, ev, result, exaggeration)
        axes[0].set_title(
            f"the mesh, n = {n}: SSE {ev.sse:.3g} = {ev.sse / greedy.sse:.2f}× greedy's"
        )
        error_panel(fig, axes[1], ev, surface)
        axes[1].set_title(f"signed error (RMSE {ev.rmse:.3g}, max {ev.max_error:.3g})")
        fig.suptitle(title)
        fig.savefig(args.out / f"{stem}.png", dpi=90)
        plt.close(fig)
        curves.append((title.split(" (")[0], np.asarray(result.history), greedy.sse, t_greedy))
        print(f"{stem}: n = {n}, SSE {ev.sse:.4g}, greedy {greedy.sse:.4g}", flush=True)

    fig, axes = plt.subplots(1, len(curves), figsize=(12, 3.6), layout="constrained")
    for ax, (name, hist, g_sse, g_t) in zip(axes, curves):
        ax.plot(hist[:, 1], hist[:, 2] / g_sse, label="ega (default)")
        ax.plot([g_t], [1.0], "o", color="C3", label="greedy insertion")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds")
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("SSE / greedy insertion's")
    axes[0].legend()
    fig.savefig(args.out / "render_time_to_quality.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
