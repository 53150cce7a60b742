"""Time-to-quality figure: SSE against wall seconds, our methods' curves and the peers' points."""

from __future__ import annotations

from .common import png, pyplot


def time_to_quality_png(panels) -> bytes:
    """PNG of one log-log panel per surface.

    Parameters
    ----------
    panels : list of (title, curves, points)
        ``curves``: ``{label: (seconds, sse)}`` with two equal-length sequences (a best-so-far
        history, drawn as steps); ``points``: ``{label: (seconds, sse)}`` single runs (peers
        and one-shot methods), drawn as markers.

    Returns
    -------
    bytes
    """
    plt = pyplot()
    k = len(panels)
    cols = min(k, 3)
    rows = (k + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    markers = "osD^v<>"
    for ax, (title, curves, points) in zip(axes.flat, panels):
        for label, (sec, sse) in curves.items():
            ax.step(sec, sse, where="post", label=label)
        for j, (label, (sec, sse)) in enumerate(points.items()):
            ax.plot([sec], [sse], markers[j % len(markers)], label=label, ms=6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("seconds (wall)")
        ax.set_ylabel("SSE, Eq. (1)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[k:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    return png(fig, dpi=90)
