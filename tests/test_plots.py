"""``plots/``: every figure stays bounded in size, whatever the grid's shape (issue 10 item 10)."""

import io

import numpy as np
import pytest
from PIL import Image

from surfopt import GridSurface, optimize
from surfopt.evaluation.eq1 import evaluate
from surfopt.plots.common import MAX_ASPECT, bounded_aspect


def _size(png: bytes) -> tuple[int, int]:
    return Image.open(io.BytesIO(png)).size


def test_bounded_aspect():
    assert bounded_aspect(30, 40) == (0.75, "equal")
    assert bounded_aspect(3000, 2) == (MAX_ASPECT, "auto")
    assert bounded_aspect(2, 3000) == (1 / MAX_ASPECT, "auto")


@pytest.mark.parametrize("shape", [(3000, 2), (2, 3000), (1376, 40)])
def test_overview_and_compare_pictures_are_bounded(shape):
    from surfopt.plots.compare import errors_png, meshes_png
    from surfopt.plots.overview import overview_png
    from surfopt.workflows.compare import score_method

    s = GridSurface.from_array(np.random.default_rng(0).normal(size=shape).cumsum(0))
    res = optimize(s, 30, method="uniform")
    ev = evaluate(s, res.vertices_rc, res.triangles, error_map=True)
    W, H = _size(overview_png(s, res, ev))
    assert W <= 2000 and H <= 2000
    runs = [score_method(s, "uniform", 30, error_map=True)]
    for png in (meshes_png(s, runs), errors_png(s, runs)):
        W, H = _size(png)
        assert W <= 2000 and H <= 2000
