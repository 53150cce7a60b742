"""The practical optimizer (``ega``, the default preset): its contract, and its OAX children against the
paper operator's own assembly."""

from __future__ import annotations

import numpy as np
import pytest

import surfopt
from conftest import random_surface
from naive import assert_delaunay
from naive_ties import assert_fits
from surfopt import engine as _tin
from surfopt.engine import Tin
from surfopt.exceptions import ParameterError
from surfopt.grid import GridSurface
from surfopt.optimize.budget import Termination
from surfopt.optimize.ega.crossover import IncrementalChildren, cross
from surfopt.optimize.ega.individual import Individual
from surfopt.optimize.ega.practical import Practical
from surfopt.optimize.greedy import greedy_insert
from surfopt.optimize.oax import OAX, orthogonal_array
from surfopt.optimize.problem import Problem, hull_points


def smooth_surface(seed, H=26, W=30):
    rng = np.random.default_rng(seed)
    return GridSurface.from_array(random_surface(rng, H, W))


def disc_surface(seed, H=28, W=30):
    rng = np.random.default_rng(seed)
    z = random_surface(rng, H, W)
    yy, xx = np.mgrid[0:H, 0:W]
    z[(yy - H / 2) ** 2 + (xx - W / 2) ** 2 > (H / 2 - 1) ** 2] = np.nan
    return GridSurface.from_array(z)


def greedy_best(s, n):
    return min(greedy_insert(s, n, v)[2] for v in ("max_error", "sse"))


@pytest.mark.parametrize("masked", [False, True])
def test_contract_exact_n_fixed_kept_better_than_greedy_and_measured_right(masked):
    s = disc_surface(40) if masked else smooth_surface(41)
    n = 45
    r = surfopt.optimize(s, n, method="ega", seed=3, max_evaluations=40_000)
    v = r.vertices_rc
    assert v.shape == (n, 2) and len(np.unique(v, axis=0)) == n
    assert s.valid[v[:, 0], v[:, 1]].all()
    assert {tuple(p) for p in hull_points(s.valid)} <= {tuple(p) for p in v}
    ev = surfopt.evaluate(s, v, r.triangles)
    assert r.sse == pytest.approx(ev.sse, rel=1e-12) and ev.uncovered == 0
    assert_delaunay(v, r.triangles)
    g = greedy_best(s, n)
    assert r.sse < g  # strictly better than both greedy variants
    # Population 1 (the default) seeds from greedy "sse" alone (the other seed never
    # won on the benchmark surfaces and cost time); its SSE is that seed's.
    g_sse = surfopt.optimize(s, n, method="greedy", variant="sse").sse
    assert r.info["greedy_sse"] == pytest.approx(g_sse, rel=1e-9)
    h = np.array(r.history)
    # Non-increasing up to the rounding of summing the same triangles in another order.
    assert (np.diff(h[:, 0]) >= 0).all() and (np.diff(h[:, 2]) <= 1e-9 * h[0, 2]).all()
    assert h[-1, 2] == pytest.approx(r.sse, rel=1e-9)
    assert r.evaluations <= 40_000 + n  # the budget is checked between kernel calls


def test_deterministic_for_a_seed_with_an_evaluation_budget():
    s = smooth_surface(42)
    a = surfopt.optimize(s, 40, method="ega", seed=5, max_evaluations=15_000)
    b = surfopt.optimize(s, 40, method="ega", seed=5, max_evaluations=15_000)
    assert a.vertices_rc.tolist() == b.vertices_rc.tolist()
    assert a.sse == b.sse and a.evaluations == b.evaluations


def test_never_worse_than_its_greedy_seed_even_with_almost_no_budget():
    s = smooth_surface(43)
    n = 50
    g = surfopt.optimize(s, n, method="greedy", variant="sse").sse  # the default's one seed
    for budget in (1, 10, 300):
        r = surfopt.optimize(s, n, method="ega", seed=0, max_evaluations=budget)
        assert r.n_vertices == n
        assert r.sse <= g * (1 + 1e-12)
    # With a population of 2 the seeds are both greedy variants: never worse than the better.
    r = surfopt.optimize(s, n, method="ega", seed=0, max_evaluations=10, population=2)
    assert r.sse <= greedy_best(s, n) * (1 + 1e-12)


def test_time_limit_progress_and_options():
    s = smooth_surface(44, 60, 64)
    calls = []
    r = surfopt.optimize(
        s, 90, method="ega", seed=1, time_limit=1.0, progress=lambda f, m: calls.append((f, m))
    )
    assert r.seconds < 4.0  # the budget is honoured (JIT warm-up is outside it)
    assert r.n_vertices == 90 and r.sse < greedy_best(s, 90)
    assert calls and all(0.0 <= f <= 1.0 for f, _ in calls)
    assert all("ega" in m for _, m in calls)
    for kw in ({"population": 4}, {"population": 3, "crossover": False}, {"radius": 1},
               {"workers": 2}):  # fmt: skip
        r2 = surfopt.optimize(s, 90, method="ega", seed=1, max_evaluations=5_000, **kw)
        assert r2.n_vertices == 90 and r2.sse < greedy_best(s, 90)
    for bad in ({"population": 0}, {"radius": 0}, {"block": 1.5}, {"default_time_limit": -1},
                {"workers": 0}):  # fmt: skip
        with pytest.raises(ParameterError):
            surfopt.optimize(s, 90, method="ega", max_evaluations=10, **bad)


def test_population_runs_oax_generations():
    s = smooth_surface(47, 20, 20)
    r = surfopt.optimize(s, 30, method="ega", seed=2, max_evaluations=200_000, population=4)
    assert r.info["oax"] > 0 and r.info["generations"] > 0
    assert r.sse < greedy_best(s, 30)
    h = np.array(r.history)
    assert (np.diff(h[:, 2]) <= 1e-9 * h[0, 2]).all()


def test_oax_children_are_the_paper_assembly_built_incrementally():
    s = smooth_surface(45, 24, 24)
    n = 60
    p = Problem(s, n)
    rng = np.random.default_rng(0)
    budget = Termination(max_evaluations=10**9)
    opt = Practical(p, rng, budget, population=2)
    seeds = opt.seeds()
    a, b = seeds[0], seeds[1]
    m1, m2 = a.mask(), b.mask()
    op = OAX(s.shape, 2)
    segs = op.segments(m1, m2)
    assert len(segs) >= 2
    L = orthogonal_array(len(segs))
    build = IncrementalChildren(op, a, m1, m2, segs, budget)
    spent = budget.evaluations
    for row in L[1:]:
        child, y = build(row)
        assert y == child.sse
        want = op.assemble(m1, m2, segs, row)
        np.testing.assert_array_equal(child.mask(), want)
        assert child.mask().sum() == n
        # The incremental child is exactly the canonical mesh of its point set, built afresh.
        W = s.shape[1]
        pts = np.c_[np.flatnonzero(want) // W, np.flatnonzero(want) % W]
        ref = Tin(s, pts, canonical=True)
        assert child.sse == pytest.approx(ref.sse(), rel=1e-9)
        assert_fits(child.tin.surface, child.tin.vertices_rc(), child.tin.triangles())
    assert budget.evaluations == spent + len(L) - 1  # one evaluation per child built
    # The parents are untouched by building children from them.
    np.testing.assert_array_equal(a.mask(), m1)
    assert isinstance(a, Individual) and a.sse == pytest.approx(a.tin.sse(), rel=1e-12)


def test_incremental_oax_picks_the_children_the_mask_operator_picks():
    """The practical optimizer's OAX is the shared operator: same experiments, fitness,
    children as the paper's mask-based OAX scoring each assembled mask afresh."""
    s = smooth_surface(48, 24, 24)
    p = Problem(s, 60)
    opt = Practical(p, np.random.default_rng(1), Termination(max_evaluations=10**9), population=2)
    a, b = sorted(opt.seeds(), key=lambda i: i.sse)
    m1, m2 = a.mask(), b.mask()
    op = OAX(s.shape, 2)
    W = s.shape[1]

    def fresh(mask):
        idx = np.flatnonzero(mask)
        return Tin(s, np.c_[idx // W, idx % W], canonical=True).sse()

    ref = op(m1, m2, fresh, a.sse, b.sse)
    kids, best_exp = cross(op, a, b, Termination(max_evaluations=10**9))
    assert ref is not None and len(kids) == len(ref.children)
    for kid, (mask, y) in zip(kids, ref.children):
        np.testing.assert_array_equal(kid.mask(), mask)
        assert kid.sse == pytest.approx(y, rel=1e-9)
    t = int(np.argmin(ref.y))
    np.testing.assert_array_equal(best_exp.mask(), ref.experiments[t])


def test_ega_is_the_default_and_its_presets_dispatch():
    from surfopt.optimize import DEFAULT_METHOD, registry

    assert DEFAULT_METHOD == "ega" and "ega" in registry.names()
    s = smooth_surface(46, 20, 24)
    practical = surfopt.optimize(s, 30, seed=2, max_evaluations=3_000)
    paper = surfopt.optimize(s, 30, seed=2, max_evaluations=3_000, preset="paper")
    assert "greedy_sse" in practical.info and "best_per_generation" in paper.info
    assert practical.sse <= practical.info["greedy_sse"]
    with pytest.raises(surfopt.ParameterError, match="preset"):
        surfopt.optimize(s, 30, max_evaluations=10, preset="fast")


def test_nothing_to_move_returns_at_once():
    s = smooth_surface(46, 8, 9)
    for n in (4, s.n_valid):  # only the fixed corners; every cell selected
        r = surfopt.optimize(s, n, method="ega", seed=0)  # no budget: 20 s default
        assert r.seconds < 5.0
        assert r.n_vertices == n
        assert r.sse == pytest.approx(surfopt.evaluate(s, r.vertices_rc, r.triangles).sse)
    assert r.sse == pytest.approx(0.0, abs=1e-20)


def test_a_limit_spent_before_the_seeding_still_gets_a_complete_greedy_seed():
    """A time limit that is over before the search starts leaves the greedy seed, whole, and
    the result says so."""
    s = smooth_surface(7, 40, 48)
    r = surfopt.optimize(s, 60, seed=0, time_limit=1e-6)
    assert r.info["stopped_by"] == "time_limit"
    assert r.info["relocated"] == 0 and r.info["ils_iterations"] == 0
    assert "before any search" in r.info["note"]
    # Not a few greedy points topped up by the largest errors: a complete greedy run.
    assert r.info["origin"] == "greedy sse 1" and r.sse == pytest.approx(r.info["greedy_sse"])
    r2 = surfopt.optimize(s, 60, seed=0, time_limit=0.5)
    assert r2.info["relocated"] > 0 and r2.sse < r2.info["greedy_sse"] and "note" not in r2.info


def test_same_seed_same_workers_same_mesh():
    """Region-parallel ILS in threads: the mesh depends on the seed and the worker count only."""
    s = smooth_surface(8, 50, 56)
    runs = [surfopt.optimize(s, 80, seed=3, max_evaluations=60_000, workers=w) for w in (2, 2, 3)]
    a, b, c = runs
    assert a.info["workers"] == 2 and c.info["workers"] == 3
    assert a.vertices_rc.tolist() == b.vertices_rc.tolist() and a.sse == b.sse
    assert a.evaluations == b.evaluations <= 60_000 + 30
    for r in runs:
        assert r.info["ils_iterations"] > 0 and r.sse < r.info["greedy_sse"]
    assert c.vertices_rc.tolist() != a.vertices_rc.tolist()  # a different split, another mesh


def test_region_slice_merges_the_moves_of_every_stripe():
    """Regression: worker 0's copy still had the other stripes' vertices fixed when their
    moves were merged into it, so none landed and K workers did one stripe's work."""
    s = smooth_surface(11, 60, 64)
    p = Problem(s, 300)
    opt = Practical(p, np.random.default_rng(5), Termination(max_evaluations=10**8), workers=2)
    ind = opt.seeds()[0]
    opt.local_search(ind, max_rounds=1)  # stripes relocated in threads, then the border
    start = ind.tin.vertices_rc().copy()
    before = ind.sse
    mov = ind.movable
    opt.regions.slice(ind, 4000)
    _, part = opt.regions._last_split
    moved = (ind.tin.vertices_rc()[mov] != start[mov]).any(axis=1)
    assert ind.sse < before
    assert len(set(part[moved].tolist())) == 2  # moves of both stripes are in the mesh
    assert ind.sse == pytest.approx(surfopt.sse(s, ind.tin.vertices_rc()), rel=1e-9)


def half_flat_surface(seed, H=60, W=64):
    z = random_surface(np.random.default_rng(seed), H, W)
    z[:, W // 2 :] *= 0.01
    return GridSurface.from_array(z)


@pytest.mark.parametrize(
    "surface, seed, recut",
    [(lambda: smooth_surface(12, 60, 64), 8, False), (lambda: half_flat_surface(4), 2, True)],
)
def test_parallel_relocation_is_deterministic_and_a_local_optimum(
    surface, seed, recut, monkeypatch
):
    """Also when unbalanced stripes are cut anew (``recut``: ``RESPLIT_MIN`` lowered, since on a
    test-sized surface the queues part only at the end): deterministic, exact, and near a
    local optimum."""
    from surfopt.optimize.ega import regions

    if recut:
        monkeypatch.setattr(regions, "RESPLIT_MIN", 1)
    s = surface()
    runs = []
    for _ in range(2):
        p = Problem(s, 300)
        # the plain greedy seed (not the decimated one), whose unpolished mesh is what the
        # relocation phase is for
        opt = Practical(p, np.random.default_rng(seed), Termination(max_evaluations=10**8),
                        workers=2, decimate=1)  # fmt: skip
        ind = opt.seeds()[0]
        greedy = ind.sse
        opt._relocate(ind, opt.near)
        runs.append((ind.tin.vertices_rc().tolist(), ind.sse))
        if recut:
            assert opt.regions.round > 1  # cut again after the first split
        assert ind.sse < greedy
        assert ind.sse == pytest.approx(surfopt.sse(s, ind.tin.vertices_rc()), rel=1e-9)
        # The serial border pass ends the phase near a local optimum of the 8-neighbour moves
        # (the queue re-tries only a moved vertex's neighbours, so serial relocation too
        # leaves a few; a move may also re-triangulate a cocircular cell beside its star;
        # without the border pass 60 of the 300 vertices could still move).
        tr, acc, _ = _tin.relocate_pass(
            ind.tin.state, ind.movable, opt.near[0], opt.near[1], 1e-12, 1, 1 << 40
        )
        assert tr > 0 and acc <= len(ind.movable) // 40
    assert runs[0] == runs[1]
