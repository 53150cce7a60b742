"""``limits.py``: which heights and coordinates every stage can represent (issue 10 item 8)."""

import numpy as np
import pytest

from surfopt.grid import CylinderFrame, GridSurface, Intrinsics
from surfopt.limits import F32_MAX, coordinate_problem, height_problem, world_extent
from surfopt.mesh import world_coordinates


def _all_world(s: GridSurface) -> np.ndarray:
    r, c = np.nonzero(s.valid)
    return world_coordinates(s, r, c, s.z[r, c])


def test_heights_limits():
    ok = GridSurface.from_array(np.full((3, 3), 3.0e38))
    assert height_problem(ok) is None
    assert "float32" in height_problem(GridSurface.from_array(np.full((3, 3), 3.5e38)))
    assert "float32" in height_problem(GridSurface.from_array([[1e308, -1e308], [0, 1]]))
    # no data does not count, however large its stored value
    s = GridSurface.from_array([[1e300, 1.0], [2.0, 3.0]], invalid_value=1e300)
    assert height_problem(s) is None


@pytest.mark.parametrize("seed", range(6))
def test_world_extent_bounds_every_valid_point(seed):
    """The bound is never below the largest coordinate mesh.world_coordinates gives."""
    rng = np.random.default_rng(seed)
    z = rng.random((7, 9)) * 10 ** rng.uniform(-3, 3) + 0.1
    kinds = [
        GridSurface.from_array(z, spacing=tuple(rng.uniform(0.1, 50, 2)), origin=(3.0, -7.0)),
        GridSurface.from_array(
            z,
            kind="range",
            intrinsics=Intrinsics(*rng.uniform(0.01, 100, 2), *rng.uniform(-20, 20, 2)),
        ),
        GridSurface.from_array(
            z,
            kind="cylinder",
            cylinder=CylinderFrame(
                tuple(rng.normal(size=3) * 5),
                tuple(map(tuple, np.linalg.qr(rng.normal(size=(3, 3)))[0])),
                0.0,
                2 * np.pi / 9,
                float(rng.normal()),
                float(rng.uniform(0.1, 2)),
            ),
        ),
    ]
    for s in kinds:
        assert world_extent(s) >= np.abs(_all_world(s)).max() * (1 - 1e-12)


def test_coordinate_limits():
    z = np.ones((4, 4))
    assert coordinate_problem(GridSurface.from_array(z, spacing=(1e30, 1e30))) is None
    assert "float32" in coordinate_problem(GridSurface.from_array(z, spacing=(2e38, 2e38)))
    assert "float64" in coordinate_problem(GridSurface.from_array(z, spacing=(1e308, 1e308)))
    tiny = GridSurface.from_array(z, kind="range", intrinsics=Intrinsics(1e-320, 1.0, 1.0, 1.0))
    assert coordinate_problem(tiny) is not None
    assert np.abs(_all_world(GridSurface.from_array(z, spacing=(1e37, 1)))).max() < F32_MAX
