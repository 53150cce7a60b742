import numpy as np
import pytest

from surfopt import GridSurface
from surfopt.exceptions import ParameterError
from surfopt.optimize.problem import Problem, Termination, hull_points


def test_from_array_masks_nan_inf_and_sentinel():
    z = np.array([[1, 2, np.nan], [np.inf, 5, -9], [7, 8, 9]], dtype=float)
    s = GridSurface.from_array(z, invalid_value=-9, z_scale=2)
    assert s.valid.tolist() == [[True, True, False], [False, True, False], [True, True, True]]
    assert s.z[0, 1] == 4.0 and np.isnan(s.z[~s.valid]).all()
    assert s.n_valid == 6 and s.shape == (3, 3) and s.z.dtype == np.float64


def test_nan_holes_and_explicit_mask_agree():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(6, 7))
    mask = rng.random((6, 7)) > 0.3
    a = GridSurface.from_array(np.where(mask, z, np.nan))
    b = GridSurface.from_array(z, valid=mask)
    assert (a.valid == b.valid).all()
    np.testing.assert_array_equal(a.z, b.z)


def test_surface_is_read_only():
    s = GridSurface.from_array(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        s.z[0, 0] = 1


@pytest.mark.parametrize(
    "z, match",
    [
        (np.zeros(5), "2-D"),
        (np.zeros((1, 5)), "at least 2x2"),
        (np.full((4, 4), np.nan), "valid points"),
        (np.array([["a", "b"], ["c", "d"]]), "numeric"),
        (np.zeros((2, 2, 2)), "2-D"),
    ],
)
def test_bad_arrays_are_named(z, match):
    with pytest.raises(ParameterError, match=match):
        GridSurface.from_array(z)


def test_bad_parameters_are_named():
    with pytest.raises(ParameterError, match="spacing"):
        GridSurface.from_array(np.zeros((3, 3)), spacing=(0, 1))
    with pytest.raises(ParameterError, match="kind"):
        GridSurface.from_array(np.zeros((3, 3)), kind="volume")
    with pytest.raises(ParameterError, match="valid must have the shape"):
        GridSurface.from_array(np.zeros((3, 3)), valid=np.ones((2, 2)))


def test_hull_points_full_grid_is_corners():
    assert hull_points(np.ones((5, 7), bool)).tolist() == [[0, 0], [0, 6], [4, 0], [4, 6]]


def test_hull_points_of_a_disc_are_its_convex_hull():
    from scipy.spatial import ConvexHull

    rr, cc = np.mgrid[0:41, 0:41]
    valid = (rr - 20) ** 2 + (cc - 20) ** 2 <= 18**2
    hull = hull_points(valid)
    pts = np.argwhere(valid)
    ref = pts[ConvexHull(pts).vertices]
    assert sorted(map(tuple, hull)) == sorted(map(tuple, ref))


def test_problem_validates_budget():
    s = GridSurface.from_array(np.zeros((4, 4)))
    with pytest.raises(ParameterError, match="at least 3"):
        Problem(s, 2)
    with pytest.raises(ParameterError, match="exceeds the 16 valid"):
        Problem(s, 17)
    with pytest.raises(ParameterError, match="whole number"):
        Problem(s, 3.5)
    z = np.zeros((9, 9))
    z[0, 0] = z[0, 8] = z[8, 0] = z[8, 8] = np.nan  # an octagon-ish hull with 8 vertices
    with pytest.raises(ParameterError, match="convex hull"):
        Problem(GridSurface.from_array(z), 5)


def test_termination_budgets():
    t = Termination(max_evaluations=100, generations=10)
    assert not t.done(99, 9) and t.done(100, 0) and t.done(0, 10)
    assert t.progress(50, 0) == 0.5
    assert not Termination().bounded and not Termination().done(10**9, 10**9)
    with pytest.raises(ParameterError, match="time_limit"):
        Termination(time_limit=-1)


def test_metadata_is_read_only_and_pickles():
    import pickle

    s = GridSurface.from_array(np.zeros((3, 3)), metadata={"source": "a"})
    with pytest.raises(TypeError, match="read-only"):
        s.metadata["max_nodata"] = 0.0
    with pytest.raises(TypeError, match="read-only"):
        s.metadata.update(x=1)
    t = s.with_metadata(units="m")
    assert dict(t.metadata) == {"source": "a", "units": "m"} and dict(s.metadata) == {"source": "a"}
    back = pickle.loads(pickle.dumps(t))
    assert dict(back.metadata) == dict(t.metadata) and np.array_equal(back.z, t.z)


def test_export_options_travel_as_arguments(tmp_path):
    """Issue 11: read_surface no longer hides export options in the surface for the mesh to
    read back; they are arguments of to_mesh."""
    from surfopt import read_surface
    from surfopt.exceptions import ParameterError
    from surfopt.mesh import faces_to_keep

    z = np.arange(36.0).reshape(6, 6)
    z[2, 2:4] = np.nan
    np.save(tmp_path / "z.npy", z)
    with pytest.raises(ParameterError, match="export option"):
        read_surface(tmp_path / "z.npy", max_nodata=0.0)
    s = read_surface(tmp_path / "z.npy")
    v = np.array([[0, 0], [0, 5], [5, 0], [5, 5]])
    t = np.array([[0, 2, 1], [1, 2, 3]])
    assert faces_to_keep(s, v, t).all()  # 2 of 36 points: under the default 10 %
    assert not faces_to_keep(s, v, t, max_nodata=0.0).any()


def test_transform_crs_and_colour_are_validated():
    from surfopt.exceptions import ParameterError
    from surfopt.grid import CRSInfo

    z = np.zeros((3, 4))
    with pytest.raises(ParameterError, match="degenerate"):
        GridSurface.from_array(z, transform=(1, 2, 0, 2, 4, 0))
    with pytest.raises(ParameterError, match="6 finite"):
        GridSurface.from_array(z, transform=(1, 0, 0, 0, 1))
    with pytest.raises(ParameterError, match="height fields"):
        GridSurface.from_array(z, transform=(1, 0, 0, 0, -1, 0), kind="range")
    with pytest.raises(ParameterError, match="CRSInfo"):
        GridSurface.from_array(z, crs="EPSG:4326")
    with pytest.raises(ParameterError, match="WKT"):
        CRSInfo(wkt="")
    with pytest.raises(ParameterError, match="color"):
        GridSurface.from_array(z, color=np.zeros((3, 4, 3)))
    s = GridSurface.from_array(z, transform=(30, 0, 5e5, 0, -30, 5e6))
    assert s.georeferenced and s.transform == (30.0, 0.0, 5e5, 0.0, -30.0, 5e6)
    assert s.with_z(np.ones((3, 4))).transform == s.transform
