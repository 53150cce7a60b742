"""The EGA and FGA: fitness plumbing, feasibility, budgets, determinism and options."""

from __future__ import annotations

import numpy as np
import pytest

import surfopt
from naive import naive_sse
from surfopt.exceptions import ParameterError
from surfopt.grid import GridSurface
from surfopt.optimize import registry
from surfopt.optimize.ega import EGA
from surfopt.optimize.fga import FGA
from surfopt.optimize.ga import MatchingFitness, SurfaceFitness
from surfopt.optimize.problem import Problem, Termination


def small_surface(H=12, W=14, holes=False):
    t = np.linspace(-2.5, 2.5, W)
    s = np.linspace(-2.5, 2.5, H)
    X, Y = np.meshgrid(t, s)
    z = -0.5 * X * np.exp(-(X**2 + Y**2)) + 0.05 * np.sin(3 * Y)
    if holes:
        z[4:6, 5:8] = np.nan
    return GridSurface.from_array(z)


def small_target(seed=3, shape=(10, 10), ones=14):
    rng = np.random.default_rng(seed)
    opt = np.zeros(shape[0] * shape[1], bool)
    opt[rng.choice(opt.size, ones, replace=False)] = True
    return opt.reshape(shape)


FAST = dict(npop=12)


def random_mask(rng, fitness):
    m = np.asarray(fitness.fixed, bool).ravel().copy()
    free = np.flatnonzero(np.asarray(fitness.allowed).ravel() & ~m)
    m[rng.choice(free, fitness.n - m.sum(), replace=False)] = True
    return m


# ------------------------------------------------------------------------ fitness
@pytest.mark.parametrize("holes", [False, True])
def test_surface_fitness_is_eq1(holes):
    s = small_surface(holes=holes)
    prob = Problem(s, 30)
    fit = SurfaceFitness.from_problem(prob)
    rng = np.random.default_rng(0)
    for _ in range(20):
        m = random_mask(rng, fit)
        idx = np.flatnonzero(m)
        v = np.c_[idx // s.shape[1], idx % s.shape[1]]
        y = fit.evaluate(m.reshape(s.shape))
        assert y == pytest.approx(surfopt.sse(s, v), rel=1e-12, abs=1e-15)
        ref, _, _ = naive_sse(s.z, s.valid, v, surfopt.evaluation.eq1.delaunay(v, s))
        assert y == pytest.approx(ref, rel=1e-9, abs=1e-12)


def test_matching_fitness_counts_mismatches():
    opt = small_target()
    fit = MatchingFitness(opt)
    rng = np.random.default_rng(1)
    for _ in range(10):
        m = random_mask(rng, fit).reshape(opt.shape)
        assert fit.evaluate(m) == sum(a != b for a, b in zip(m.ravel(), opt.ravel()))
        assert fit.evaluate(m) == 2 * (fit.n - np.count_nonzero(m & opt))
    assert fit.evaluate(opt) == 0


# ------------------------------------------------------------------------ runs
@pytest.mark.parametrize("cls", [EGA, FGA])
def test_feasible_deterministic_and_generations_budget(cls):
    s = small_surface()
    prob = Problem(s, 24)
    runs = []
    for _ in range(2):
        fit = SurfaceFitness.from_problem(prob)
        res = cls(
            fit, rng=np.random.default_rng(7), termination=Termination(generations=3), **FAST
        ).run()
        runs.append(res)
    a, b = runs
    np.testing.assert_array_equal(a.vertices_rc, b.vertices_rc)
    assert a.sse == b.sse and a.evaluations == b.evaluations
    assert [h[0] for h in a.history] == [h[0] for h in b.history]
    assert a.info["generations"] == 3 and len(a.info["best_per_generation"]) == 4
    v = a.vertices_rc
    assert len(v) == 24 and len(np.unique(v, axis=0)) == 24
    assert {tuple(p) for p in prob.fixed} <= {tuple(p) for p in v}
    assert a.sse == pytest.approx(surfopt.sse(s, v))
    best = [h[2] for h in a.history]
    assert best == sorted(best, reverse=True)  # best-so-far never worsens
    assert a.history[-1][0] == a.evaluations


def test_other_seed_differs():
    s = small_surface()
    fit = SurfaceFitness.from_problem(Problem(s, 24))
    r = [
        EGA(fit, rng=np.random.default_rng(k), termination=Termination(generations=2), **FAST).run()
        for k in (1, 2)
    ]
    assert not np.array_equal(r[0].vertices_rc, r[1].vertices_rc)


@pytest.mark.parametrize("cls", [EGA, FGA])
@pytest.mark.parametrize("budget", [5, 40, 333])
def test_evaluation_budget_is_exact(cls, budget):
    fit = MatchingFitness(small_target())
    calls = []
    inner = fit.evaluate
    fit.evaluate = lambda m: calls.append(1) or inner(m)
    res = cls(
        fit, rng=np.random.default_rng(0), termination=Termination(max_evaluations=budget), **FAST
    ).run()
    assert res.evaluations == len(calls) == budget
    assert res.history[-1][0] == budget


def test_time_budget():
    fit = SurfaceFitness.from_problem(Problem(small_surface(), 24))
    term = Termination(time_limit=0.5)
    res = EGA(fit, rng=np.random.default_rng(0), termination=term, **FAST).run()
    assert term.elapsed() < 3.0
    assert res.evaluations > 0 and len(res.vertices_rc) == 24


def test_unbounded_runs_the_paper_generations():
    fit = MatchingFitness(small_target())
    res = FGA(fit, rng=np.random.default_rng(0), termination=Termination(), npop=4).run()
    assert res.info["generations"] == 50


@pytest.mark.parametrize("cls", [EGA, FGA])
def test_progress_each_generation(cls):
    fit = MatchingFitness(small_target())
    calls = []
    cls(
        fit,
        rng=np.random.default_rng(0),
        termination=Termination(generations=4),
        progress=lambda f, msg: calls.append((f, msg)),
        **FAST,
    ).run()
    assert len(calls) == 4
    assert [round(f, 6) for f, _ in calls] == [0.25, 0.5, 0.75, 1.0]
    assert "generation 4" in calls[-1][1]


def test_initial_population_is_used():
    opt = small_target()
    fit = MatchingFitness(opt)
    res = EGA(
        fit,
        rng=np.random.default_rng(0),
        termination=Termination(generations=1),
        initial=[opt],
        **FAST,
    ).run()
    assert res.info["best_per_generation"][0] == 0 and res.sse == 0
    vr = np.argwhere(opt)
    res = FGA(
        fit,
        rng=np.random.default_rng(0),
        termination=Termination(generations=1),
        initial=[vr],
        **FAST,
    ).run()
    assert res.sse == 0
    with pytest.raises(ParameterError, match="initial"):
        EGA(fit, rng=np.random.default_rng(0), initial=[vr[:-1]], **FAST).run()


def test_ega_beats_its_initial_population_on_matching():
    fit = MatchingFitness(small_target())
    res = EGA(
        fit, rng=np.random.default_rng(0), termination=Termination(generations=10), npop=20
    ).run()
    g = res.info["best_per_generation"]
    assert g[-1] < g[0]


# ------------------------------------------------------------------------ operators
@pytest.mark.parametrize("nb", [4, 8])
def test_mutation_moves_to_free_neighbours(nb):
    s = small_surface(holes=True)
    fit = SurfaceFitness.from_problem(Problem(s, 40))
    ga = EGA(
        fit,
        rng=np.random.default_rng(0),
        termination=Termination(generations=1),
        pm=1.0,
        neighbourhood=nb,
        **FAST,
    )
    W = s.shape[1]
    rng = np.random.default_rng(5)
    for _ in range(20):
        m = random_mask(rng, fit)
        before = m.copy()
        ga._mutate_one(m)
        assert m.sum() == before.sum()
        assert m[ga.fixed].all() and not (m & ~ga.allowed).any()
        gone = np.flatnonzero(before & ~m)
        new = np.flatnonzero(m & ~before)
        assert len(gone) == len(new) > 0
        # every new cell is a neighbour of some vacated or moved cell
        moved_from = np.flatnonzero(before)
        for q in new:
            r, c = divmod(q, W)
            d = [
                max(abs(r - a // W), abs(c - a % W))
                if nb == 8
                else abs(r - a // W) + abs(c - a % W)
                for a in moved_from
            ]
            assert min(d) == 1


def test_fga_children_are_repaired():
    fit = MatchingFitness(small_target())
    for repair in ("grid", "swapped"):
        ga = FGA(fit, rng=np.random.default_rng(0), repair=repair, **FAST)
        ga.initialize()
        ga.crossover(np.array([[0, 1], [2, 3], [4, 5]]))
        assert (ga.pop.sum(axis=1) == fit.n).all()
        for i in range(6):
            assert ga.fit[i] == fit.evaluate(ga.pop[i])


def test_ega_replacement_keeps_best_two_distinct():
    fit = MatchingFitness(small_target())
    ga = EGA(fit, rng=np.random.default_rng(0), **FAST)
    ga.initialize()
    before = [(ga.pop[i].copy(), ga.fit[i]) for i in (0, 1)]
    ga._cross_pair(0, 1)
    after = sorted([ga.fit[0], ga.fit[1]])
    assert after[0] <= min(b[1] for b in before) and after[1] <= max(b[1] for b in before)
    assert not np.array_equal(ga.pop[0], ga.pop[1])
    for i in (0, 1):
        assert ga.fit[i] == fit.evaluate(ga.pop[i])


def test_step2_keeps_the_best_slot_best():
    fit = MatchingFitness(small_target())
    ga = EGA(fit, rng=np.random.default_rng(0), **FAST)
    ga.initialize()
    b = int(np.argmin(ga.fit))
    ga.elitist_pass()
    assert ga.fit[b] == ga.fit.min()


@pytest.mark.parametrize(
    "opts",
    [
        dict(child2_flip="max_med"),
        dict(step2_partner="previous"),
        dict(step2_partner="skip"),
        dict(pool="parents+children+experiments"),
        dict(a_max=4),
        dict(block=3),
        dict(selection="best"),
        dict(pairing="best_first"),
        dict(pm_mode="chromosome"),
        dict(neighbourhood=8),
    ],
)
def test_ega_options_run(opts):
    fit = MatchingFitness(small_target())
    res = EGA(
        fit, rng=np.random.default_rng(0), termination=Termination(generations=2), **FAST, **opts
    ).run()
    assert len(res.vertices_rc) == fit.n
    assert res.sse == fit.evaluate(
        np.isin(np.arange(100), res.vertices_rc[:, 0] * 10 + res.vertices_rc[:, 1]).reshape(10, 10)
    )


@pytest.mark.parametrize(
    "bad",
    [
        dict(npop=1),
        dict(pm=1.5),
        dict(ps=0.9),
        dict(child2_flip="x"),
        dict(step2_partner="x"),
        dict(pool="x"),
        dict(neighbourhood=6),
        dict(a_max=1),
        dict(nonsense=3),
    ],
)
def test_bad_options(bad):
    fit = MatchingFitness(small_target())
    with pytest.raises(ParameterError):
        EGA(fit, rng=np.random.default_rng(0), **bad)


def test_fga_bad_repair():
    with pytest.raises(ParameterError):
        FGA(MatchingFitness(small_target()), rng=np.random.default_rng(0), repair="x")


# ------------------------------------------------------------------------ registry
@pytest.mark.parametrize("method", ["ega", "fga"])
def test_registered_methods(method):
    assert method in registry.names()
    s = small_surface(holes=True)
    paper = {"preset": "paper"} if method == "ega" else {}
    r1 = surfopt.optimize(s, 26, method=method, seed=3, generations=2, npop=10, **paper)
    r2 = surfopt.optimize(s, 26, method=method, seed=3, generations=2, npop=10, **paper)
    np.testing.assert_array_equal(r1.vertices_rc, r2.vertices_rc)
    assert r1.sse == pytest.approx(surfopt.sse(s, r1.vertices_rc))
    assert len(r1.vertices_rc) == 26 and s.valid[r1.vertices_rc[:, 0], r1.vertices_rc[:, 1]].all()
    fixed = Problem(s, 26).fixed
    assert {tuple(p) for p in fixed} <= {tuple(p) for p in r1.vertices_rc}
    assert r1.info["generations"] == 2
    r3 = surfopt.optimize(s, 26, method=method, seed=3, max_evaluations=25, npop=10, **paper)
    assert r3.evaluations == 25


def test_same_seed_same_initial_population():
    # The paper runner compares the methods per seed from the same start.
    fit = MatchingFitness(small_target())
    runs = [
        cls(
            fit, rng=np.random.default_rng(4), termination=Termination(max_evaluations=12), **FAST
        ).run()
        for cls in (EGA, FGA)
    ]
    assert runs[0].sse == runs[1].sse
    np.testing.assert_array_equal(runs[0].vertices_rc, runs[1].vertices_rc)
