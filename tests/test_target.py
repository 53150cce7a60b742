"""--target-rmse / --target-max-error: the (local) smallest n that meets the bound."""

import numpy as np
import pytest

from conftest import random_surface
from surfopt import GridSurface
from surfopt.evaluation.eq1 import evaluate
from surfopt.exceptions import ParameterError
from surfopt.optimize import optimize
from surfopt.optimize.target import smallest_n


@pytest.fixture(scope="module")
def surface():
    return GridSurface.from_array(random_surface(np.random.default_rng(11), 26, 30))


def _measure(surface, n, **kw):
    r = optimize(surface, n, **kw)
    return evaluate(surface, r.vertices_rc, r.triangles, vertices_z=r.vertices_z)


@pytest.mark.parametrize(
    "model", [{}, {"triangulation": "ddt", "heights": "lsq"}], ids=["pure", "ddt+lsq"]
)
def test_rmse_target_smallest_n(surface, model):
    bound = 0.5 * float(np.std(surface.z))
    r = smallest_n(surface, target_rmse=bound, method="greedy", **model)
    n = r.n_vertices
    assert r.info["target"]["n"] == n
    ev = evaluate(surface, r.vertices_rc, r.triangles, vertices_z=r.vertices_z)
    assert ev.rmse <= bound
    # n - 1, measured directly, fails
    assert _measure(surface, n - 1, method="greedy", **model).rmse > bound
    if model:  # the richer model needs no more vertices than greedy's own
        assert n <= r.info["target"]["greedy_n"]


def test_max_error_target_matches_greedy_threshold(surface):
    bound = 0.6 * float(np.abs(surface.z - surface.z.mean()).max())
    r = smallest_n(surface, target_max_error=bound, method="greedy")
    # The search runs greedy with max-error ties (while inserting, and on the mesh reported):
    # its own threshold stop is the bracket, and n - 1 measured directly fails.
    assert r.info["ties"] == "max_error" and r.n_vertices <= r.info["target"]["greedy_n"]
    assert _measure(surface, r.n_vertices, method="greedy", ties="max_error").max_error <= bound
    assert _measure(surface, r.n_vertices - 1, method="greedy", ties="max_error").max_error > bound
    g = optimize(surface, surface.n_valid, method="greedy", max_error=bound, ties="max_error")
    assert r.info["target"]["greedy_n"] == len(g.vertices_rc)


def test_both_bounds_and_errors(surface):
    r = smallest_n(surface, target_rmse=1.0, target_max_error=3.0, method="greedy", heights="lsq")
    ev = evaluate(surface, r.vertices_rc, r.triangles, vertices_z=r.vertices_z)
    assert ev.rmse <= 1.0 and ev.max_error <= 3.0
    with pytest.raises(ParameterError):
        smallest_n(surface, method="greedy")
    with pytest.raises(ParameterError):
        smallest_n(surface, target_rmse=-1, method="greedy")
    with pytest.raises(ParameterError):  # the cap is too small for the bound
        smallest_n(surface, target_rmse=1e-6, method="greedy", n_max=10)
