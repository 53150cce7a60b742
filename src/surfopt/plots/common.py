"""What every figure module shares: a headless pyplot and PNG encoding."""

from __future__ import annotations

import io


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def png(fig, dpi=None) -> bytes:
    """PNG bytes of ``fig``; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi if dpi is None else dpi)
    pyplot().close(fig)
    return buf.getvalue()


def palette_png(fig) -> bytes:
    """PNG bytes, quantised to a 256-colour palette: error maps of a few hundred thousand
    points otherwise make multi-megabyte files for the docs."""
    from PIL import Image

    buf = io.BytesIO(png(fig))
    img = Image.open(buf).convert("RGB").quantize(colors=256)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=True)
    return out.getvalue()


#: A figure panel is at most this many times taller than wide (or wider than tall): a 3000 x 2
#: grid drawn to scale would make a picture tens of thousands of pixels tall.
MAX_ASPECT = 2.0


def bounded_aspect(H: int, W: int) -> tuple[float, str]:
    """Panel height / width for an (H, W) grid, clipped to ``[1/MAX_ASPECT, MAX_ASPECT]``, and
    the ``imshow`` aspect to draw it with: "equal" when not clipped, "auto" (stretched) when."""
    a = H / W
    clipped = min(max(a, 1.0 / MAX_ASPECT), MAX_ASPECT)
    return clipped, ("equal" if clipped == a else "auto")
