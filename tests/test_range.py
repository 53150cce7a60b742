"""Range images: PFM, 16-bit depth PNG with intrinsics, no-data and depth-jump face cuts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import assert_fails_cleanly, load_data_gen
from conftest import run_cli as run
from naive import scipy_sse
from surfopt.engine import _mesh_kernels
from surfopt.exceptions import InputError, ParameterError
from surfopt.grid import GridSurface, Intrinsics
from surfopt.io import guess_kind, read_surface
from surfopt.io.pfm import pfm_bytes, read_pfm
from surfopt.mesh import faces_to_keep, to_mesh
from surfopt.optimize import optimize

ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------------------------
# Naive twins of the kernels


def naive_counts(mask, v, tris):
    """Covered and masked grid points per closed triangle, by exact integer cross products."""
    H, W = mask.shape
    out = []
    for a, b, c in tris:
        (ya, xa), (yb, xb), (yc, xc) = v[a], v[b], v[c]
        # The closed triangle lies in its bounding box (this matters for degenerate ones).
        r0, r1 = max(min(ya, yb, yc), 0), min(max(ya, yb, yc), H - 1)
        c0, c1 = max(min(xa, xb, xc), 0), min(max(xa, xb, xc), W - 1)
        if r0 > r1 or c0 > c1:
            out.append((0, 0))
            continue
        yy, xx = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        e = [
            (xb - xa) * (yy - ya) - (xx - xa) * (yb - ya),
            (xc - xb) * (yy - yb) - (xx - xb) * (yc - yb),
            (xa - xc) * (yy - yc) - (xx - xc) * (ya - yc),
        ]
        inside = ((e[0] >= 0) & (e[1] >= 0) & (e[2] >= 0)) | (
            (e[0] <= 0) & (e[1] <= 0) & (e[2] <= 0)
        )
        out.append((int(inside.sum()), int((inside & mask[r0 : r1 + 1, c0 : c1 + 1]).sum())))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def naive_jump(z, valid, p, q, tau):
    """Walk p -> q pixel by pixel; a jump between valid neighbours on it and ends far apart."""
    za, zb = z[p[0], p[1]], z[q[0], q[1]]
    if not abs(za - zb) > tau * min(abs(za), abs(zb)):
        return False
    dr, dc = q[0] - p[0], q[1] - p[1]
    steps = max(abs(dr), abs(dc))
    samples = []
    for s in range(steps + 1):
        y = int(np.floor(p[0] + dr * s / steps + 0.5))
        x = int(np.floor(p[1] + dc * s / steps + 0.5))
        if valid[y, x]:
            samples.append((s, z[y, x]))
    step_len = np.hypot(dr, dc) / steps
    for (s0, z0), (s1, z1) in zip(samples, samples[1:], strict=False):
        if abs(z1 - z0) > tau * min(abs(z0), abs(z1)) * (s1 - s0) * step_len:
            return True
    return False


def test_triangle_counts_matches_naive():
    rng = np.random.default_rng(1)
    mask = rng.random((23, 31)) < 0.3
    v = np.c_[rng.integers(-2, 25, 40), rng.integers(-2, 33, 40)]
    tris = rng.integers(0, 40, (200, 3))
    tris = np.concatenate([tris, [[0, 0, 1], [2, 3, 3]]])  # degenerate ones too
    v[5] = v[6] + (v[7] - v[6]) * 2  # and collinear
    tris = np.concatenate([tris, [[5, 6, 7]]])
    got = _mesh_kernels.triangle_counts(mask, v[:, 0].copy(), v[:, 1].copy(), tris)
    inside_grid = (v[:, 0] >= 0) & (v[:, 0] < 23) & (v[:, 1] >= 0) & (v[:, 1] < 31)
    want = naive_counts(mask, v, tris)
    assert np.array_equal(got, want)
    assert inside_grid.any() and want[:, 0].max() > 0


def test_edges_jump_matches_naive():
    rng = np.random.default_rng(2)
    z = 1.0 + 0.001 * rng.random((30, 40))
    z[:, 20:] += 1.0  # a step
    z[10, :] += 3.0  # a thin ridge ("spoke") across everything
    valid = rng.random(z.shape) > 0.1
    p = np.c_[rng.integers(0, 30, 300), rng.integers(0, 40, 300)]
    q = np.c_[rng.integers(0, 30, 300), rng.integers(0, 40, 300)]
    for tau in (0.05, 0.5, 5.0):
        got = _mesh_kernels.edges_jump(z, valid, p[:, 0], p[:, 1], q[:, 0], q[:, 1], tau)
        want = [naive_jump(z, valid, a, b, tau) for a, b in zip(p, q, strict=True)]
        assert got.tolist() == want
    got = _mesh_kernels.edges_jump(z, valid, p[:, 0], p[:, 1], q[:, 0], q[:, 1], 0.05)
    assert 0 < got.sum() < len(got)


# ----------------------------------------------------------------------------------------------
# PFM


def test_pfm_round_trip_and_big_endian(tmp_path):
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    a[1, 2] = np.inf
    p = tmp_path / "a.pfm"
    p.write_bytes(pfm_bytes(a))
    b = read_pfm(p)
    assert b.shape == (3, 4) and np.array_equal(a, b)
    # Big-endian (positive scale), rows bottom to top, written by hand.
    raw = b"Pf\n4 3\n1.0\n" + np.ascontiguousarray(a[::-1], dtype=">f4").tobytes()
    (tmp_path / "be.pfm").write_bytes(raw)
    assert np.array_equal(read_pfm(tmp_path / "be.pfm"), a)
    (tmp_path / "short.pfm").write_bytes(raw[:-5])
    with pytest.raises(InputError, match="truncated"):
        read_pfm(tmp_path / "short.pfm")
    (tmp_path / "bad.pfm").write_bytes(b"P6\n4 3\n255\n" + bytes(36))
    with pytest.raises(InputError, match="not a PFM"):
        read_pfm(tmp_path / "bad.pfm")


@pytest.fixture(scope="session")
def motorcycle():
    """scikit-image's real Middlebury disparity map (500, 741) float32, +inf = unknown."""
    import skimage

    path = Path(skimage.__file__).parent / "data" / "motorcycle_disp.npz"
    with np.load(path) as d:
        return d["arr_0"].copy()


@pytest.fixture(scope="session")
def motorcycle_pfm(tmp_path_factory, motorcycle):
    path = tmp_path_factory.mktemp("range") / "motorcycle.pfm"
    path.write_bytes(pfm_bytes(motorcycle))
    return path


def test_motorcycle_pfm_reads_as_range(motorcycle_pfm, motorcycle):
    assert guess_kind(motorcycle_pfm) == "range"
    s = read_surface(motorcycle_pfm)
    finite = np.isfinite(motorcycle)
    assert s.kind == "range" and s.intrinsics is None
    assert np.array_equal(s.valid, finite)
    assert np.array_equal(s.z[finite], motorcycle[finite].astype(np.float64))
    assert 0 < (~finite).sum() < finite.size  # real no-data present


def _faces_rc(report, mesh, surface):
    """Exported faces as rows of vertices_rc (matching exported vertices to the grid)."""
    v = np.asarray(report["vertices_rc"])
    world = np.c_[v[:, 1], v[:, 0], surface.z[v[:, 0], v[:, 1]]]
    assert np.allclose(mesh.vertices, world, atol=1e-4)  # float32 PLY
    return v, np.asarray(mesh.faces)


def test_motorcycle_convert_no_data(motorcycle_pfm, motorcycle, tmp_path):
    out, rep = tmp_path / "m.ply", tmp_path / "m.json"
    res = run("convert", motorcycle_pfm, "-o", out, "-n", 3000, "--method", "uniform",
              "--report", rep, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    finite = np.isfinite(motorcycle)
    assert report["kind"] == "range"
    assert report["valid_points"] == int(finite.sum())
    assert report["uncovered_points"] == 0
    v = np.asarray(report["vertices_rc"])
    assert len(v) == 3000 and finite[v[:, 0], v[:, 1]].all()  # no vertex on an invalid pixel
    # The error triangulation covers every valid pixel; SSE matches an independent evaluator.
    z = np.where(finite, motorcycle, np.nan).astype(np.float64)
    sse, uncovered = scipy_sse(z, finite, v)
    assert uncovered == 0
    # scipy triangulates with Qhull, whose cocircular tie-break differs from the canonical
    # one on these lattice points: our evaluator on Qhull's triangles must give scipy's SSE.
    from scipy.spatial import Delaunay

    from surfopt import evaluate

    gs = GridSurface.from_array(z)
    vs = v[np.lexsort((v[:, 1], v[:, 0]))]
    qhull = Delaunay(vs[:, ::-1].astype(float)).simplices
    assert evaluate(gs, vs, qhull).sse == pytest.approx(sse, rel=1e-6)
    assert report["sse"] == pytest.approx(evaluate(gs, v).sse, rel=1e-9)
    mesh = trimesh.load(out, process=False)
    surface = read_surface(motorcycle_pfm)
    v, faces = _faces_rc(report, mesh, surface)
    assert len(mesh.vertices) == 3000
    counts = naive_counts(~finite, v, faces)
    assert (counts[:, 1] <= 0.1 * counts[:, 0]).all()  # no face over a no-data region (>10%)
    assert 0 < len(faces) < len(report["triangles"])  # some were left out, most kept
    # The faces left out are exactly those the rule names: >10% no data, or across a jump.
    tris = np.asarray(report["triangles"])
    c_all = naive_counts(~finite, v, tris)
    over = c_all[:, 1] > 0.1 * c_all[:, 0]
    exported = {tuple(sorted(f)) for f in faces}
    kept = np.array([tuple(sorted(t)) in exported for t in tris])
    assert not (kept & over).any()
    jumps = np.array(
        [any(naive_jump(z, finite, v[a], v[b], 0.1) for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))) for t in tris]
    )  # fmt: skip
    assert np.array_equal(kept, ~over & ~jumps)


def test_strict_no_data(motorcycle_pfm, motorcycle, tmp_path):
    out = tmp_path / "strict.ply"
    res = run("convert", motorcycle_pfm, "-o", out, "-n", 1500, "--method", "uniform",
              "--max-nodata", 0, "--max-depth-jump", "inf", "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    mesh = trimesh.load(out, process=False)
    v = np.round(mesh.vertices[:, [1, 0]]).astype(int)
    counts = naive_counts(~np.isfinite(motorcycle), v, mesh.faces)
    assert (counts[:, 1] == 0).all() and len(mesh.faces) > 500


def test_depth_jump_cut_on_a_step():
    """Two planes 1 m and 2 m away: faces joining them go, faces on either plane stay."""
    z = np.ones((40, 60))
    z[:, 30:] = 2.0
    z += np.add.outer(np.arange(40), np.arange(60)) * 1e-3  # gently slanted, not a jump
    s = GridSurface.from_array(z, kind="range")
    r = optimize(s, 60, method="uniform")
    v, t = r.vertices_rc, r.triangles
    keep = faces_to_keep(s, v, t)
    side = v[:, 1] >= 30
    mixed = side[t].any(axis=1) & ~side[t].all(axis=1)
    assert mixed.any() and (~mixed).any()
    assert np.array_equal(keep, ~mixed)
    assert faces_to_keep(s, v, t, max_depth_jump=np.inf).all()
    # Height fields are not cut at jumps unless asked.
    h = GridSurface.from_array(z)
    assert faces_to_keep(h, v, t).all()
    assert np.array_equal(faces_to_keep(h, v, t, max_depth_jump=0.05), ~mixed)


def test_thin_foreground_object_does_not_cut_background():
    z = np.full((30, 30), 3.0)
    z[:, 14] = 1.0  # a pole in front of a wall
    s = GridSurface.from_array(z, kind="range")
    v = np.array([[0, 0], [0, 29], [29, 0], [29, 29]])
    t = np.array([[0, 1, 3], [0, 3, 2]])
    assert faces_to_keep(s, v, t).all()


# ----------------------------------------------------------------------------------------------
# 16-bit millimetre depth PNG with intrinsics


@pytest.fixture(scope="module")
def depth_scene(tmp_path_factory):
    mod = load_data_gen("render_depth")
    png, js, labels = mod.write(tmp_path_factory.mktemp("scene") / "scene", 160, 120, 150.0)
    return mod, png, js, labels


def test_auto_takes_png_for_a_height_image_unless_told(depth_scene, jacksboro_png, tmp_path):
    # issue 10 item 6: a 16-bit DEM with a 0 no-data collar (2 % zeros) was taken for a range
    # image (mirrored in y, faces dropped as depth jumps). Under auto a PNG is a height image;
    # --kind range or a range-only option says otherwise.
    import imageio.v3 as iio

    _, png, js, _ = depth_scene
    assert guess_kind(png) == "height"
    assert guess_kind(jacksboro_png) == "height"
    dem = iio.imread(jacksboro_png).astype(np.uint16)
    dem[:2, :] = 0
    dem[:, :2] = 0
    assert 0.01 < np.mean(dem == 0) < 0.03
    collar = tmp_path / "collar.png"
    iio.imwrite(collar, dem)
    s = read_surface(collar)
    assert s.kind == "height"
    np.testing.assert_array_equal(s.z[5], dem[5].astype(float))  # not mirrored
    assert read_surface(png, kind="range").kind == "range"
    assert read_surface(png, intrinsics=str(js)).kind == "range"


def _box_distance(p, lo, hi):
    """Distance from points to the surface of an axis-aligned box."""
    lo, hi = np.asarray(lo), np.asarray(hi)
    outside = np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0), axis=1)
    inside = np.min(np.minimum(p - lo, hi - p), axis=1)
    return np.where(outside > 0, outside, inside)


@pytest.mark.parametrize("how", ["json", "flags"])
def test_depth_png_exports_metric_vertices(depth_scene, tmp_path, how):
    mod, png, js, labels = depth_scene
    out, rep = tmp_path / "d.ply", tmp_path / "d.json"
    intr = json.loads(js.read_text())
    if how == "json":
        extra = ["--intrinsics", js]
    else:
        extra = ["--depth-scale", 0.001] + [
            x for k in ("fx", "fy", "cx", "cy") for x in (f"--{k}", intr[k])
        ]
    res = run("convert", png, "-o", out, "-n", 400, "--method", "uniform", "--report", rep,
              "-q", *extra)  # fmt: skip
    assert res.exit_code == 0, res.output
    v = np.asarray(json.loads(rep.read_text())["vertices_rc"])
    p = trimesh.load(out, process=False).vertices
    lab = labels[v[:, 0], v[:, 1]]
    assert (lab >= 0).all()
    tol = 1.5e-3  # millimetre quantisation along the ray, plus the sphere's tessellation
    on = lab == 0
    d = np.abs(np.linalg.norm(p[on] - mod.SPHERE["center"], axis=1) - mod.SPHERE["radius"])
    assert on.sum() > 10 and d.max() < tol
    on = lab == 1
    assert on.sum() > 5 and _box_distance(p[on], mod.BOX["min"], mod.BOX["max"]).max() < tol
    on = lab == 2
    assert on.sum() > 50 and np.abs(p[on, 1] - mod.FLOOR_Y).max() < tol
    # Normals face the camera at the origin.
    mesh = trimesh.load(out, process=False)
    facing = np.einsum("ij,ij->i", mesh.face_normals, -mesh.triangles_center)
    assert (facing > 0).mean() > 0.95


def test_depth_png_without_intrinsics_is_pixels(depth_scene, tmp_path):
    _, png, _, _ = depth_scene
    import imageio.v3 as iio

    raw = iio.imread(png).astype(float)
    s = read_surface(png, kind="range", depth_scale=0.001)
    r = optimize(s, 50, method="uniform")
    m = to_mesh(s, r)
    v = r.vertices_rc
    assert np.allclose(m.vertices, np.c_[v[:, 1], v[:, 0], raw[v[:, 0], v[:, 1]] * 0.001])


def test_intrinsics_sources(tmp_path):
    from surfopt.io.range import read_intrinsics_file, resolve_intrinsics

    (tmp_path / "k.json").write_text(json.dumps({"K": [[500, 0, 320], [0, 501, 240], [0, 0, 1]]}))
    (tmp_path / "o3d.json").write_text(
        json.dumps({"width": 640, "height": 480, "intrinsic_matrix": [500, 0, 0, 0, 501, 0, 320, 240, 1]})
    )  # fmt: skip
    want = Intrinsics(500.0, 501.0, 320.0, 240.0)
    assert resolve_intrinsics(intrinsics=tmp_path / "k.json") == want
    assert resolve_intrinsics(intrinsics=tmp_path / "o3d.json") == want
    assert resolve_intrinsics(fx=1, intrinsics=tmp_path / "k.json").fx == 1.0
    assert resolve_intrinsics() is None
    assert read_intrinsics_file(tmp_path / "k.json")["cy"] == 240.0
    with pytest.raises(ParameterError, match="cy missing"):
        resolve_intrinsics(fx=1, fy=1, cx=1)


def test_invalid_conventions(tmp_path):
    import tifffile

    z = np.full((6, 7), 2.5, dtype=np.float32)
    z[0, 0], z[1, 1], z[2, 2], z[3, 3] = np.nan, np.inf, 0.0, -1.0
    z[4, 4] = 7.0
    np.save(tmp_path / "d.npy", z)
    tifffile.imwrite(tmp_path / "d.tif", z)
    want = np.ones(z.shape, bool)
    want[[0, 1, 2, 3], [0, 1, 2, 3]] = False
    for name in ("d.npy", "d.tif"):
        s = read_surface(tmp_path / name, kind="range")
        assert np.array_equal(s.valid, want)
        s = read_surface(tmp_path / name, kind="range", invalid_value=7.0)
        w2 = want.copy()
        w2[4, 4] = False
        assert np.array_equal(s.valid, w2)


# ----------------------------------------------------------------------------------------------
# Bad input: one line, no output


def test_bad_range_input_one_line(tmp_path, depth_scene):
    import imageio.v3 as iio

    _, png, js, _ = depth_scene
    zero = tmp_path / "zero.png"
    iio.imwrite(zero, np.zeros((20, 30), np.uint16))
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"fx": 100, "fy": 100, "cx": 10}))
    notjson = tmp_path / "nj.json"
    notjson.write_text("{fx: 1")
    out = tmp_path / "out.ply"
    cases = [
        ([zero, "--kind", "range"], "all zero"),
        ([png, "--fx", 100, "--fy", 100, "--cx", 50], "cy missing"),
        ([png, "--intrinsics", partial], "cy missing"),
        ([png, "--intrinsics", tmp_path / "none.json"], "no such intrinsics file"),
        ([png, "--intrinsics", notjson], "not a JSON file"),
        ([png, "--depth-scale", -1], "depth_scale"),
        ([png, "--kind", "range", "--z-scale", 2], "--depth-scale"),
        ([png, "--max-depth-jump", -1], "max_depth_jump"),
        ([png, "--max-nodata", 2], "max_nodata"),
    ]
    for args, message in cases:
        res = run("convert", *args, "-o", out, "-n", 50, "--method", "uniform")
        assert_fails_cleanly(res, message, tmp_path, out)
