"""θ-periodic cylinders: the periodic triangulation and Eq. (1), greedy on the cylinder, the seam's
triangle quality, closed heads with caps, open face scans, surface distance in compare."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from conftest import load_data_gen
from conftest import run_cli as run
from naive import naive_periodic_delaunay_violations, naive_periodic_sse
from surfopt import evaluate, sse
from surfopt.engine.periodic import periodic_delaunay, periodic_fixed_points, seam_mask
from surfopt.engine.periodic.triangulate import _attempt, hull_area, zip_seam
from surfopt.evaluation.eq1 import delaunay
from surfopt.exceptions import ParameterError
from surfopt.grid import CylinderFrame, GridSurface
from surfopt.io import read_surface
from surfopt.mesh import to_mesh, world_coordinates
from surfopt.optimize import optimize
from surfopt.optimize.periodic import flat_problem
from surfopt.optimize.problem import Problem

FRAME = CylinderFrame((0, 0, 0), ((1, 0, 0), (0, 1, 0), (0, 0, 1)), 0.0, 0.1, 0.0, -1.0, True)


def cylinder(z, valid=None, closed=False):
    H, W = np.shape(z)
    f = CylinderFrame(FRAME.center, FRAME.rotation, 0.0, 2 * np.pi / W, 0.0, -1.0, True, closed)
    return GridSurface.from_array(z, valid, kind="cylinder", cylinder=f)


def random_selection(rng, valid, k, fixed):
    H, W = valid.shape
    free = np.flatnonzero(valid.ravel())
    pick = rng.choice(free, k, replace=False)
    v = np.unique(np.r_[fixed, np.c_[pick // W, pick % W]], axis=0)
    return v


def min_angles(points, tris):
    a, b, c = (points[tris[:, k]] for k in range(3))

    def ang(u, w):
        cos = (u * w).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        return np.degrees(np.arccos(np.clip(cos, -1, 1)))

    return np.minimum(np.minimum(ang(b - a, c - a), ang(a - b, c - b)), ang(a - c, b - c))


# ----------------------------------------------------------------------------------------------
# The periodic triangulation and its Eq. (1) against brute force


@pytest.mark.parametrize("seed", range(4))
def test_periodic_delaunay_tiles_the_cylinder_and_is_delaunay(seed):
    rng = np.random.default_rng(seed)
    H, W = 9, 16
    valid = np.ones((H, W), bool)
    fixed = periodic_fixed_points(valid)
    v = random_selection(rng, valid, 20, fixed)
    z = rng.normal(size=(H, W))
    s = cylinder(z)
    no_corners = v[~((v[:, 1] == W - 1) & np.isin(v[:, 0], [0, H - 1]))]  # not zippable
    for verts in (v, no_corners):  # the zipped path, and the ghost band's
        tris = periodic_delaunay(verts, W, H)
        assert naive_periodic_delaunay_violations(verts, tris, W) == 0
        want, uncovered = naive_periodic_sse(z, valid, verts, tris)
        ev = evaluate(s, verts, tris)
        assert ev.sse == pytest.approx(want, rel=1e-9, abs=1e-12)
        assert ev.uncovered == uncovered
        u = np.asarray(verts)
        area = 0.0
        for a, b, c in tris:
            cols = [u[a, 1], u[b, 1], u[c, 1]]
            cols = [cols[0]] + [cols[0] + (x - cols[0] + W // 2) % W - W // 2 for x in cols[1:]]
            area += 0.5 * ((cols[1] - cols[0]) * (u[c, 0] - u[a, 0])
                           - (cols[2] - cols[0]) * (u[b, 0] - u[a, 0]))  # fmt: skip
        assert area == pytest.approx(hull_area(verts, W))  # each part of the cylinder once
    # A full grid is covered: the hull of the fixed points is the whole cylinder.
    assert evaluate(s, v).uncovered == 0


def test_ghost_band_and_zip_agree_without_ties():
    rng = np.random.default_rng(5)
    H, W = 30, 40
    fixed = periodic_fixed_points(np.ones((H, W), bool))
    v = random_selection(rng, np.ones((H, W), bool), 40, fixed)
    zipped = periodic_delaunay(v, W, H)
    ghost = None
    for g in (10, 20, 40, 80):
        ghost = _attempt(v, W, g, delaunay)
        if ghost is not None:
            break
    assert ghost is not None
    z = rng.normal(size=(H, W))
    a, b = evaluate(cylinder(z), v, zipped).sse, evaluate(cylinder(z), v, ghost).sse
    key = lambda t: sorted(tuple(sorted(x)) for x in np.asarray(t).tolist())  # noqa: E731
    if key(zipped) != key(ghost):  # only cocircular ties may differ, and then Eq. (1) little
        assert a == pytest.approx(b, rel=0.2)


def test_sse_is_the_report_on_a_cylinder_and_order_free():
    rng = np.random.default_rng(1)
    z = 50 + rng.normal(size=(20, 32))
    s = cylinder(z)
    r = optimize(s, 60, method="greedy")
    assert sse(s, r.vertices_rc) == pytest.approx(r.sse, rel=1e-12)
    assert sse(s, r.vertices_rc[::-1]) == pytest.approx(r.sse, rel=1e-12)
    assert seam_mask(r.vertices_rc, r.triangles, 32).any()  # the seam is meshed
    flat = flat_problem(Problem(s, 60)).surface
    assert not flat.periodic
    # A constant radius (a round cylinder) is exact in ρ on any selection.
    assert sse(cylinder(np.full((20, 32), 7.0)), r.vertices_rc) == 0.0


def test_the_model_search_on_a_cylinder_is_refused():
    s = cylinder(np.random.default_rng(0).normal(size=(10, 16)))
    for kw in ({"heights": "lsq", "in_loop": 1.0}, {"positions": "free"}):
        with pytest.raises(ParameterError, match="cylinder"):
            optimize(s, 20, method="greedy", **kw)


# ----------------------------------------------------------------------------------------------
# Least-squares heights and data-dependent flips on the cylinder


def seam_case(seed, H=11, W=18, k=40, holes=True):
    """A cylinder with a ridge across the seam, some no-data cells, and a random selection."""
    rng = np.random.default_rng(seed)
    cols = np.arange(W)
    z = 20 + 3 * np.cos(2 * np.pi * cols / W)[None, :] + rng.normal(scale=0.5, size=(H, W))
    z += np.linspace(0, 2, H)[:, None] * (cols[None, :] % 5)
    valid = np.ones((H, W), bool)
    if holes:
        valid[rng.integers(1, H - 1, 6), rng.integers(0, W, 6)] = False
    s = cylinder(z, valid)
    fixed = periodic_fixed_points(valid)
    v = random_selection(rng, valid, k, fixed)
    return s, v


@pytest.mark.parametrize("seed", range(3))
def test_periodic_lsq_is_dense_least_squares_over_the_cylinder(seed):
    from naive import naive_periodic_design
    from surfopt.evaluation.periodic import evaluate_periodic, periodic_triangles
    from surfopt.optimize.lsq import lsq_heights, normal_equations

    s, v = seam_case(seed, holes=seed > 0)
    tris = periodic_triangles(s, v)
    assert seam_mask(v, tris, s.shape[1]).any()
    A, rhs = naive_periodic_design(s.z, s.valid, v, tris)
    ref, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    h = lsq_heights(s, v, tris)
    assert np.allclose(h, ref, atol=1e-8)
    e = evaluate_periodic(s, v, tris, vertices_z=h).sse
    assert e == pytest.approx(float(np.sum((A @ ref - rhs) ** 2)), rel=1e-9)
    assert e < evaluate_periodic(s, v, tris).sse  # never above the grid heights' (here below)
    # Each cylinder point counted once, as the periodic rasteriser owns it: the normal
    # equations' Eq. (1) is the evaluator's for any heights.
    G, b, zz = normal_equations(s, v, tris)
    for hh in (s.z[v[:, 0], v[:, 1]], h + np.random.default_rng(seed).normal(size=len(v))):
        want = evaluate_periodic(s, v, tris, vertices_z=hh).sse
        assert zz - 2 * b @ hh + hh @ (G @ hh) == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("shift", [3, 9, 14])
def test_periodic_lsq_and_ddt_do_not_see_the_seam(shift):
    """Rolling the image's columns by k and the vertices with them: the same fit and SSE."""
    from surfopt.optimize.refine import fit_model

    s, v = seam_case(7, holes=False)
    H, W = s.shape
    rolled = cylinder(np.roll(s.z, shift, axis=1))
    vr = np.c_[v[:, 0], (v[:, 1] + shift) % W]
    tris = periodic_delaunay(v, W, H)
    for tri in ("delaunay", "ddt"):
        t1, h1, e1, _ = fit_model(s, v, tris, triangulation=tri, heights="lsq")
        t2, h2, e2, _ = fit_model(rolled, vr, tris, triangulation=tri, heights="lsq")
        assert e2 == pytest.approx(e1, rel=1e-9)
        assert np.allclose(h1, h2, atol=1e-8)
        key = lambda t: sorted(tuple(sorted(x)) for x in np.asarray(t).tolist())  # noqa: E731
        assert key(t1) == key(t2)


@pytest.mark.parametrize("seed", range(3))
def test_periodic_ddt_flips_across_the_seam_and_keeps_a_cylinder_mesh(seed):
    from naive import naive_periodic_cover
    from surfopt.engine.periodic.ddt import PeriodicDdt

    s, v = seam_case(10 + seed, holes=seed == 1)
    H, W = s.shape
    start = periodic_delaunay(v, W, H)
    d = PeriodicDdt(s, v, start)
    before = d.sse()
    assert before == pytest.approx(naive_periodic_sse(s.z, s.valid, v, start)[0], rel=1e-9)
    flips = d.optimize()
    tris = d.triangles()
    assert flips > 0 and d.sse() < before
    want, uncovered = naive_periodic_sse(s.z, s.valid, v, tris)
    assert d.sse() == pytest.approx(want, rel=1e-9) and uncovered == 0
    assert evaluate(s, v, tris).sse == pytest.approx(want, rel=1e-9)
    # Still a triangulation of the cylinder: the hull's area once, no point in two triangles,
    # every triangle under half the turn; and the seam's edges were flipped too.
    cover = naive_periodic_cover(v, tris, W, H)
    assert cover.max() == 1
    u = np.asarray(v)
    area = 0.0
    for a, b, c in tris.tolist():
        cols = [u[a, 1]] + [u[a, 1] + (u[k, 1] - u[a, 1] + W // 2) % W - W // 2 for k in (b, c)]
        assert 2 * (max(cols) - min(cols)) < W
        area += 0.5 * ((cols[1] - cols[0]) * (u[c, 0] - u[a, 0])
                       - (cols[2] - cols[0]) * (u[b, 0] - u[a, 0]))  # fmt: skip
    assert area == pytest.approx(hull_area(v, W))
    key = lambda t: {tuple(sorted(x)) for x in np.asarray(t).tolist()}  # noqa: E731
    new = np.array(sorted(key(tris) - key(start)))
    assert seam_mask(v, new, W).any()


def test_lsq_and_ddt_on_a_cylinder_report_the_periodic_sse():
    from surfopt.evaluation.periodic import evaluate_periodic

    s, _ = seam_case(3)
    plain = optimize(s, 50, method="greedy")
    for tri, hh in (("delaunay", "lsq"), ("ddt", "grid"), ("ddt", "lsq")):
        r = optimize(s, 50, method="greedy", triangulation=tri, heights=hh)
        assert np.array_equal(r.vertices_rc, plain.vertices_rc)
        ev = evaluate_periodic(s, r.vertices_rc, r.triangles, vertices_z=r.vertices_z)
        assert r.sse == pytest.approx(ev.sse, rel=1e-9) and ev.uncovered == 0
        assert r.sse < plain.sse
        assert (r.vertices_z is None) == (hh == "grid")


def test_closed_head_with_lsq_heights_and_flips_stays_closed(head, tmp_path):
    from surfopt.evaluation.periodic import evaluate_periodic

    mesh, path = head
    s = read_surface(path, grid="48x96")
    sses = {}
    for opts in ((), ("--heights", "lsq"), ("--triangulation", "ddt", "--heights", "lsq")):
        out, rep = tmp_path / "h.ply", tmp_path / "h.json"
        res = run("convert", path, "-o", out, "-n", 1500, "--grid", "48x96", "--method",
                  "greedy", *opts, "--report", rep, "-q")  # fmt: skip
        assert res.exit_code == 0, res.output
        report = json.loads(rep.read_text())
        m = trimesh.load(out, process=False)
        assert len(m.vertices) == 1500 and m.is_watertight and m.is_winding_consistent
        # Flips lower Eq. (1) in ρ over the (θ, ζ) grid, not the 3-D distance: their long
        # triangles stray more from the scan in 3-D (measured -0.8 %, -0.7 %, -1.1 %).
        assert abs(m.volume / mesh.volume - 1) < (0.015 if "ddt" in opts else 0.01)
        v, vz = np.asarray(report["vertices_rc"]), report.get("vertices_z")
        vz = None if vz is None else np.asarray(vz)
        ev = evaluate_periodic(s, v, np.asarray(report["triangles"]), vertices_z=vz)
        assert report["sse"] == pytest.approx(ev.sse, rel=1e-9)
        sses[opts] = report["sse"]
    a, b, c = sses.values()
    assert c < b < a


# ----------------------------------------------------------------------------------------------
# Greedy on the cylinder vs the cut-open grid


@pytest.mark.parametrize(
    "seed, lat, grid, ns",
    [(seed, 32, "32x64", (20, 41, 60, 102, 150, 205)) for seed in range(8)]
    + [(0, 48, "64x128", (82,))],
)
def test_greedy_on_the_cylinder_is_never_worse_than_cut_open(seed, lat, grid, ns, tmp_path):
    from surfopt.evaluation.periodic import evaluate_periodic

    mesh = load_data_gen("head_mesh").head_mesh(
        np.random.default_rng(seed), n_lat=lat, n_lon=2 * lat
    )
    path = tmp_path / "h.ply"
    mesh.export(path)
    s = read_surface(path, grid=grid)
    assert s.periodic
    flat = flat_problem(Problem(s, 10)).surface
    # 1 % to 10 % of the grid, and the cases where the best greedy run alone lost (seeds 3 and
    # 4 at n = 20, seed 7 at n = 150, the 64 x 128 grid at n = 82: 1.04-1.17x) before the seam
    # search polished it.
    for n in ns:
        periodic = optimize(s, n, method="greedy")
        assert len(periodic.vertices_rc) == n
        assert periodic.sse == pytest.approx(sse(s, periodic.vertices_rc), rel=1e-12)
        # The cut-open grid's error of its own selection, on the evaluator's one mesh of it.
        cut = optimize(flat, n, method="greedy")
        assert periodic.sse <= sse(flat, cut.vertices_rc) * (1 + 1e-12), (seed, n)
        # By construction never worse than the cut-open greedy run on the same fixed points
        # and re-triangulated on the cylinder, nor than any greedy run on the cylinder.
        same = optimize(flat, n, method="greedy", fixed=flat_problem(Problem(s, n)).fixed)
        assert periodic.sse <= evaluate_periodic(s, same.vertices_rc).sse
        runs = periodic.info["greedy_runs"]
        assert len(runs) >= 3 and periodic.sse <= min(runs.values()) * (1 + 1e-12)


def test_greedy_on_the_cylinder_keeps_its_budget():
    s, _ = seam_case(4, holes=False)
    r = optimize(s, 60, method="greedy", max_evaluations=40)
    assert len(r.vertices_rc) == 60 and r.info["stopped_by"] == "max_evaluations"
    assert "greedy_runs" not in r.info  # the budget ran out in the first run: no others
    r = optimize(s, 60, method="greedy", max_error=0.5)
    assert "greedy_runs" not in r.info


# ----------------------------------------------------------------------------------------------
# Closed heads


def test_closed_head_is_watertight_with_the_scans_volume(head, tmp_path):
    mesh, path = head
    out, rep = tmp_path / "h.ply", tmp_path / "h.json"
    res = run("convert", path, "-o", out, "-n", 1500, "--grid", "48x96", "--method", "greedy",
              "--report", rep, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    m = trimesh.load(out, process=False)
    report = json.loads(rep.read_text())
    assert len(m.vertices) == 1500 and report["caps"] is True
    assert m.is_watertight and m.is_winding_consistent
    assert abs(m.volume / mesh.volume - 1) < 0.01
    # Seam triangles measure like the rest (minimum angle in the world), the old strip did not.
    s = read_surface(path, grid="48x96")
    v = np.asarray(report["vertices_rc"])
    tris = np.asarray(report["triangles"])
    p = world_coordinates(s, v[:, 0], v[:, 1], s.z[v[:, 0], v[:, 1]])
    ang = min_angles(p, tris)
    seam = seam_mask(v, tris, 96)
    assert seam.sum() >= 20
    assert np.median(ang[seam]) >= 0.9 * np.median(ang)
    assert np.percentile(ang[seam], 10) >= 0.8 * np.percentile(ang, 10)
    strip = min_angles(p, zip_seam(v, 96))
    assert np.median(strip) < 0.6 * np.median(ang)
    sd = report["surface_distance"]
    assert sd["points"] == len(mesh.vertices) and sd["max"] < 10  # mm


def test_head_point_cloud_is_closed_but_an_open_tube_is_not(head, tmp_path):
    mesh, _ = head
    pts, _ = trimesh.sample.sample_surface(mesh, 60000, seed=1)
    xyz = tmp_path / "head.xyz"
    np.savetxt(xyz, pts, fmt="%.5f")
    s = read_surface(xyz, grid="30x60")
    assert s.periodic and s.cylinder.closed == bool(s.valid[[0, -1]].all())
    tube = np.c_[80 * np.sin(t := np.random.default_rng(0).uniform(-np.pi, np.pi, 40000)),
                 np.random.default_rng(1).uniform(-50, 50, 40000), 80 * np.cos(t)]  # fmt: skip
    path = tmp_path / "tube.xyz"
    np.savetxt(path, tube, fmt="%.5f")
    t = read_surface(path, grid="20x40")
    assert t.periodic and not t.cylinder.closed
    m = to_mesh(t, optimize(t, 100, method="greedy"))
    assert not m.is_watertight and m.euler_number == 0  # an open tube, round the seam


def test_face_scan_stays_open(tmp_path):
    from pathlib import Path

    import pymeshlab

    face = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "rangemaps" / "face000.ply"
    out, rep = tmp_path / "f.ply", tmp_path / "f.json"
    res = run("convert", face, "--kind", "cylinder", "-o", out, "-n", 400, "--method", "greedy",
              "--report", rep, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    m = trimesh.load(out, process=False)
    assert report["caps"] is False and not m.is_watertight
    s = read_surface(face, kind="cylinder")
    assert not s.periodic and not s.cylinder.closed
    sd = report["surface_distance"]
    assert 0 < sd["mean"] <= sd["rms"] <= sd["max"]


def test_compare_lists_surface_distance_for_every_method(head):
    from surfopt.workflows.compare import compare
    from surfopt.workflows.compare.tables import markdown_table, table_rows

    _, path = head
    s = read_surface(path, grid="32x64")
    runs = compare(s, 300, methods="greedy,uniform,fast-simplification", time_limit=2)
    ok = [r for r in runs if r.ok]
    assert len(ok) == 3, [r.message for r in runs]
    for r in ok:
        d = r.surface_distance
        assert 0 <= d["mean"] <= d["rms"] <= d["max"], r.method
        assert r.row()["surface_rms"] == d["rms"]
    table = markdown_table(table_rows(runs))
    assert "Distance from the scan's points" in table
    assert all(f"| {r.method} |" in table.split("Distance")[1] for r in ok)


def test_cylinder_pictures_are_pngs(head):
    import io

    from PIL import Image

    from surfopt.plots.cylinder import unwrapped_png, views_png

    _, path = head
    s = read_surface(path, grid="24x48")
    r = optimize(s, 120, method="greedy")
    for data in (unwrapped_png(s, r), views_png(s, r)):
        img = Image.open(io.BytesIO(data))
        assert img.format == "PNG" and img.size[0] > 500
        px = np.asarray(img.convert("L"))
        assert px.std() > 10  # something was drawn


def test_seam_search_only_lowers_the_cylinders_error(head):
    from surfopt.evaluation.periodic import evaluate_periodic

    _, path = head
    s = read_surface(path, grid="24x48")
    flat = flat_problem(Problem(s, 10)).surface
    for n in (40, 150):
        cut = optimize(
            flat, n, method="uniform", fixed=flat_problem(Problem(s, n)).fixed
        )  # what it runs
        r = optimize(s, n, method="uniform")
        assert r.sse <= evaluate_periodic(s, cut.vertices_rc).sse
        assert r.sse == pytest.approx(sse(s, r.vertices_rc), rel=1e-12)
        assert "seam search kept" in r.info["periodic"]
    # An evaluation budget bounds it (the uniform grid itself spends none).
    r = optimize(s, 150, method="uniform", max_evaluations=5)
    assert r.info["periodic"].endswith("kept 0 moves") or r.evaluations <= 5


def test_the_seam_search_gets_its_time_inside_the_limit(head):
    """The cut-open method is given the limit less the seam search's estimated time (at most
    SEAM_TIME_SHARE of it), and the seam search stops at the limit."""
    from surfopt.optimize import periodic
    from surfopt.optimize.budget import Termination
    from surfopt.optimize.ega.workers import default_search_limit

    _, path = head
    s = read_surface(path, grid="24x48")
    r = optimize(s, 60, seed=0)  # ega's default: stall or the size-scaled cap
    cap = r.info["default_budget"]["time_cap"]
    limit = default_search_limit(s.z.size)
    assert limit * (1 - periodic.SEAM_TIME_SHARE) - 1e-9 <= cap < limit
    # Under a time limit the seam search's budget ends with it; none without one.
    t = Termination(time_limit=3.0)
    seam = periodic._seam_budget(t, 2.5)
    assert seam.time_limit == 2.5 and seam.start == t.start and seam.max_evaluations is None
    assert periodic._seam_budget(Termination(), None) is None
    t = Termination(time_limit=1.0)
    t.start -= 2.0  # its time is up
    assert periodic._seam_budget(t, 1.0) is False
    # A seam search whose time is up keeps no move (without one it would, see above).
    v = np.asarray(r.vertices_rc)
    out, moves = periodic.seam_search(Problem(s, 60), v, t)
    assert moves == 0 and (out == v).all()


def test_the_engines_planar_delaunay_is_the_evaluators():
    from surfopt.engine.periodic.triangulate import planar_delaunay
    from surfopt.evaluation.eq1 import same_triangles

    rng = np.random.default_rng(2)
    for _ in range(5):
        flat = rng.choice(12 * 15, 40, replace=False)
        v = np.c_[flat // 15, flat % 15]
        assert same_triangles(planar_delaunay(v), delaunay(v))
