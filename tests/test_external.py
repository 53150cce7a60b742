"""Decimator wrappers and the pydelatin method: grid mesh, calibration to n, exact n points."""

import numpy as np
import pytest

import surfopt
from conftest import random_surface
from surfopt import GridSurface, ParameterError
from surfopt.baselines import decimators as external
from surfopt.baselines.decimators import compact, decimate, decimate_to, grid_mesh
from surfopt.evaluation.meshscore import score_mesh


def smooth_surface(H=30, W=40, holes=False):
    rr, cc = np.mgrid[0:H, 0:W].astype(float)
    z = 5 * np.sin(rr / 6.0) * np.cos(cc / 7.0) + 0.05 * rr * cc / W
    if holes:
        z[10:14, 5:12] = np.nan
    return GridSurface.from_array(z)


def test_grid_mesh_full_grid():
    s = smooth_surface(7, 9)
    v, t = grid_mesh(s)
    assert v.shape == (63, 3) and t.shape == (2 * 6 * 8, 3)
    np.testing.assert_array_equal(v[:, 2], s.z[v[:, 1].astype(int), v[:, 0].astype(int)])
    sc = score_mesh(s, v, t)
    assert (sc.sse, sc.gaps, sc.folds, sc.overlaps) == (0.0, 0, 0, 0)
    # counter-clockwise in (col, row), like surfopt's own triangulations
    p = v[t][:, :, :2]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    assert (area2 > 0).all()


def test_grid_mesh_with_no_data():
    """A cell's triangle is kept when its 3 corners are valid (hand count)."""
    z = np.zeros((4, 5))
    z[1, 1] = np.nan  # in 6 of the triangles of rows 0-2
    z[3, :] = np.nan
    z[3, 4] = 1.0  # only the upper triangle (2, 3) (2, 4) (3, 4) of its cell reaches it
    s = GridSurface.from_array(z)
    v, t = grid_mesh(s)
    assert len(t) == 2 * 8 - 6 + 1
    # (0, 0) is left out: both triangles of its only cell need (1, 1)
    assert len(v) == 15 - 1 - 1 + 1
    assert (0.0, 0.0) not in {(x, y) for x, y in v[:, :2]}
    sc = score_mesh(s, v, t)
    assert sc.gaps == 1 and (sc.folds, sc.overlaps, sc.sse) == (0, 0, 0.0)


def test_compact_merges_drops_and_reindexes():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [9, 9, 9]], dtype=float)
    t = np.array([[0, 1, 2], [0, 3, 2], [1, 3, 2]])  # vertex 3 repeats 1; the last is degenerate
    cv, ct = compact(v, t)
    assert len(cv) == 3 and len(ct) == 2
    np.testing.assert_array_equal(cv[ct[0]], v[[0, 1, 2]])
    np.testing.assert_array_equal(ct[0], ct[1])


def fake_backend(rate=0.5, offset=7, stall_at=None):
    """A stand-in decimator whose vertex count is a known function of its target."""

    def run(vertices, triangles, target):
        k = int(rate * target) + offset
        if stall_at is not None:
            k = max(k, stall_at)
        k = min(k, len(vertices))
        keep = np.linspace(0, len(vertices) - 1, k).astype(int)
        from scipy.spatial import Delaunay

        tris = Delaunay(vertices[keep, :2]).simplices
        if stall_at is not None and k == stall_at:
            tris = np.concatenate([tris] * 3)[: max(len(tris), int(2 * target))]
        return vertices[keep], tris

    return run


def test_calibration_reaches_n_within_one_percent(monkeypatch):
    s = smooth_surface(40, 50)
    monkeypatch.setitem(external.DECIMATORS, "fake", fake_backend(rate=0.37, offset=11))
    d = decimate_to(s, 300, "fake", z_scale=1.0)
    assert abs(d.n_vertices - 300) <= 3 and d.within_tolerance and not d.stalled
    assert len(d.runs) >= 2 and d.runs[-1][1] == d.n_vertices
    assert d.calibration_seconds >= d.seconds


def test_calibration_gives_up_on_a_stalled_decimator(monkeypatch):
    s = smooth_surface(40, 50)
    monkeypatch.setitem(external.DECIMATORS, "fake", fake_backend(stall_at=900))
    d = decimate_to(s, 300, "fake", z_scale=1.0)
    assert d.stalled and not d.within_tolerance and len(d.runs) == 1


def test_auto_z_scale_retries_flatter_after_a_stall(monkeypatch):
    """A decimator that stalls on steep meshes: "auto" divides the heights by 10 until it runs."""
    s = GridSurface.from_array(50.0 * smooth_surface(40, 50).z)
    good = fake_backend(rate=0.5, offset=0)
    stall = fake_backend(stall_at=900)
    seen = []

    def steep_stalls(vertices, triangles, target):
        relief = float(np.ptp(vertices[:, 2]))  # in the normalised frame: x, y extent 1
        seen.append(relief)
        return (stall if relief > 0.5 else good)(vertices, triangles, target)

    monkeypatch.setitem(external.DECIMATORS, "fake", steep_stalls)
    d = decimate_to(s, 300, "fake")
    assert d.within_tolerance and not d.stalled
    assert d.z_scale == 0.01 and [r[2] for r in d.runs][:2] == [1.0, 0.1]
    assert seen[0] == pytest.approx(10 * seen[1]) == pytest.approx(100 * seen[2])
    # a fixed scale is not retried
    d1 = decimate_to(s, 300, "fake", z_scale=1.0)
    assert d1.stalled and len(d1.runs) == 1


@pytest.mark.parametrize("backend", ["fast-simplification", "open3d"])
@pytest.mark.parametrize("holes", [False, True])
def test_real_decimators_land_within_one_percent(backend, holes):
    if external.available(backend):
        pytest.skip(external.available(backend))
    s = smooth_surface(36, 44, holes=holes)
    n = 150
    d = decimate_to(s, n, backend)
    assert abs(d.n_vertices - n) <= 0.01 * n
    assert d.runs[-1][1] == d.n_vertices or any(k == d.n_vertices for _, k in d.runs)
    # heights come back in the surface's units, positions in grid units
    assert d.vertices[:, 0].min() >= -1e-6 and d.vertices[:, 0].max() <= 43 + 1e-6
    assert d.vertices[:, 1].min() >= -1e-6 and d.vertices[:, 1].max() <= 35 + 1e-6
    assert (
        np.nanmin(s.z) - 1 <= d.vertices[:, 2].min() <= d.vertices[:, 2].max() <= np.nanmax(s.z) + 1
    )
    sc = score_mesh(s, d.vertices, d.triangles)
    assert sc.n_vertices == d.n_vertices and np.isfinite(sc.sse)


@pytest.mark.parametrize("backend", ["fast-simplification", "open3d"])
@pytest.mark.parametrize("z_scale", [1.0, "auto"])
def test_decimating_a_plane_stays_on_it(backend, z_scale):
    if external.available(backend):
        pytest.skip(external.available(backend))
    rr, cc = np.mgrid[0:20, 0:25].astype(float)
    s = GridSurface.from_array(0.3 * rr - 0.2 * cc + 4)
    v, t = decimate(backend, *grid_mesh(s), 60, z_scale=z_scale)
    np.testing.assert_allclose(v[:, 2], 0.3 * v[:, 1] - 0.2 * v[:, 0] + 4, atol=1e-6)


def test_bad_z_scale():
    s = smooth_surface(6, 6)
    for bad in (0, -1, float("inf"), "big"):
        with pytest.raises(ParameterError, match="z_scale"):
            decimate("open3d", *grid_mesh(s), 10, z_scale=bad)


def test_decimate_to_rejects_n_out_of_range():
    s = smooth_surface(6, 6)
    with pytest.raises(ParameterError, match="n"):
        decimate_to(s, 36, "open3d")
    with pytest.raises(ParameterError, match="n"):
        decimate_to(s, 2, "open3d")


# --- the pydelatin method -------------------------------------------------------------------


def test_pydelatin_points_are_pydelatins_own():
    """On a full grid the method returns exactly pydelatin's n points (rows flipped back)."""
    pydelatin = pytest.importorskip("pydelatin")
    rng = np.random.default_rng(2)
    z = random_surface(rng, 23, 31)
    s = GridSurface.from_array(z)
    r = surfopt.optimize(s, 57, method="pydelatin")
    tin = pydelatin.Delatin(z - z.min(), max_error=0.0, max_points=57)
    xyz = np.asarray(tin.vertices)
    # pydelatin's y runs up the raster; its heights tell which row it meant
    rows = 22 - xyz[:, 1].astype(int)
    cols = xyz[:, 0].astype(int)
    np.testing.assert_allclose(xyz[:, 2], (z - z.min())[rows, cols], rtol=1e-6, atol=1e-5)
    got = {tuple(p) for p in r.vertices_rc.tolist()}
    assert got == set(zip(rows.tolist(), cols.tolist()))
    assert r.info["topped_up"] == 0 and r.info["trimmed"] == 0 and len(got) == 57
    assert r.sse == pytest.approx(surfopt.sse(s, r.vertices_rc))


def test_pydelatin_exactly_n_valid_points_with_no_data_and_flat_grids():
    pytest.importorskip("pydelatin")
    rng = np.random.default_rng(4)
    s = GridSurface.from_array(random_surface(rng, 30, 35, holes=True))
    for n in (20, 111):
        r = surfopt.optimize(s, n, method="pydelatin")
        assert len(r.vertices_rc) == n == len(np.unique(r.vertices_rc, axis=0))
        assert s.valid[r.vertices_rc[:, 0], r.vertices_rc[:, 1]].all()
        assert surfopt.evaluate(s, r.vertices_rc).uncovered == 0
        again = surfopt.optimize(s, n, method="pydelatin", seed=99)
        np.testing.assert_array_equal(again.vertices_rc, r.vertices_rc)
    # a plane: pydelatin stops at the corners, the rest is topped up
    flat = GridSurface.from_array(np.ones((10, 12)))
    r = surfopt.optimize(flat, 15, method="pydelatin")
    assert len(r.vertices_rc) == 15 and r.info["topped_up"] == 11 and r.sse == 0.0


def test_pydelatin_close_to_greedy_on_a_jacksboro_crop(jacksboro):
    """Both are the max-error greedy insertion: at equal n, SSE within 10 % of each other."""
    pytest.importorskip("pydelatin")
    s = GridSurface.from_array(jacksboro[50:150, 100:220].astype(float))
    a = surfopt.optimize(s, 120, method="pydelatin")
    b = surfopt.optimize(s, 120, method="greedy")
    assert 0.9 < a.sse / b.sse < 1.1
