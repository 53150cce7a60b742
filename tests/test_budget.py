"""The one budget (:class:`surfopt.optimize.budget.Termination`): its rules, why each method's
run stopped, runs bounded by evaluations independent of the clock, and clear API errors."""

from __future__ import annotations

import time

import numpy as np
import pytest

import surfopt
from conftest import random_surface
from surfopt.exceptions import ParameterError
from surfopt.grid import GridSurface
from surfopt.optimize import registry
from surfopt.optimize.budget import STOP_REASONS, Stall, Termination
from surfopt.optimize.ega import workers


def surface(seed=0, H=24, W=28, holes=False):
    return GridSurface.from_array(random_surface(np.random.default_rng(seed), H, W, holes))


# ----------------------------------------------------------------------- the rules
def test_stall_rule_by_hand():
    t = Termination(stall=Stall(window=100, rtol=0.1))
    t.note(100.0)  # anchor (0, 100)
    t.spend(60)
    t.note(95.0)  # 5 % gain: not progress, the anchor stays at 0
    assert not t.done()
    t.spend(39)
    assert not t.done()  # 99 evaluations since the anchor
    t.note(89.0)  # 11 % below the anchor: new anchor at 99
    t.spend(1)
    assert not t.done()
    t.spend(98)
    assert not t.done() and t.progress() == pytest.approx(0.99)
    t.spend(1)
    assert t.done() and t.stopped_by == "stalled"


def test_first_spent_budget_names_the_stop_and_later_stops_keep_it():
    t = Termination(max_evaluations=10, generations=3)
    t.spend(10)
    assert t.done() and t.stopped_by == "max_evaluations"
    t.stop("converged")
    assert t.stopped_by == "max_evaluations"
    t2 = Termination(time_limit=1e-9)
    time.sleep(1e-6)
    assert t2.done() and t2.stopped_by == "time_limit" and t2.left_seconds() == 0.0
    assert set(STOP_REASONS) >= {"stalled", "time_limit", "max_evaluations", "generations"}


def test_shares_keep_the_clock_and_split_evaluations():
    t = Termination(time_limit=50, max_evaluations=100)
    a = t.share(60)
    assert a.start == t.start and a.time_limit == 50 and a.max_evaluations == 60
    a.spend(60)
    assert a.done() and not t.done()
    d = Termination().with_defaults(time_limit=5, stall=Stall(10))
    assert d.time_limit == 5 and d.stall.window == 10
    u = Termination(max_evaluations=3)
    assert u.with_defaults(time_limit=5) is u


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"time_limit": "2"}, "time_limit must be a positive number, got '2'"),
        ({"time_limit": -1}, "time_limit"),
        ({"time_limit": float("nan")}, "time_limit"),
        ({"max_evaluations": 2.5}, "max_evaluations must be a positive whole number"),
        ({"max_evaluations": True}, "max_evaluations"),
        ({"generations": "3"}, "generations"),
    ],
)
def test_bad_budgets_are_parameter_errors(kw, match):
    with pytest.raises(ParameterError, match=match):
        Termination(**kw)
    with pytest.raises(ParameterError, match=match):
        surfopt.optimize(surface(), 20, method="greedy", **kw)


# ----------------------------------------------------------------------- stopped_by
@pytest.mark.parametrize(
    "method, kw, why",
    [
        ("greedy", {}, "completed"),
        ("greedy", {"max_evaluations": 5}, "max_evaluations"),
        ("greedy", {"max_error": 1e9}, "target"),
        ("uniform", {}, "completed"),
        ("random", {}, "completed"),
        ("pydelatin", {}, "completed"),
        ("pydelatin", {"max_evaluations": 10}, "max_evaluations"),
        ("ega", {"max_evaluations": 2000}, "max_evaluations"),
        ("ega", {"time_limit": 0.3}, "time_limit"),
        ("ega", {"stall_window": 300, "default_time_limit": 300}, "stalled"),
        ("ega", {"preset": "paper", "generations": 2, "npop": 6}, "generations"),
        ("ega", {"preset": "paper", "max_evaluations": 15, "npop": 6}, "max_evaluations"),
        ("fga", {"generations": 2, "npop": 6}, "generations"),
    ],
)
def test_every_method_says_why_it_stopped(method, kw, why):
    s = surface(1)
    r = surfopt.optimize(s, 30, method=method, seed=0, **kw)
    assert r.info["stopped_by"] == why
    assert r.n_vertices == (4 if kw.get("max_error") else 30)
    assert r.sse == pytest.approx(surfopt.evaluate(s, r.vertices_rc, r.triangles).sse, rel=1e-9)
    if "max_evaluations" in kw:  # the practical ega checks between kernel calls: n slack
        assert r.evaluations <= kw["max_evaluations"] + (30 if method == "ega" else 0)


def test_pydelatin_cut_short_by_evaluations_still_gives_n_valid_points():
    s = surface(2, holes=True)
    r = surfopt.optimize(s, 40, method="pydelatin", max_evaluations=12)
    assert r.n_vertices == 40 and r.info["topped_up"] > 0
    assert s.valid[r.vertices_rc[:, 0], r.vertices_rc[:, 1]].all()
    assert r.evaluations <= 12


def test_the_default_ega_stops_when_stalled_long_before_its_cap():
    s = surface(3, 30, 32)
    r = surfopt.optimize(s, 40, seed=0)
    assert r.info["stopped_by"] == "stalled" and r.seconds < 5
    d = r.info["default_budget"]
    assert d["time_cap"] == 5.0 and d["stall_window"] == workers.STALL_PER_VERTEX * 40
    # It stopped exactly one window after its last gain of at least rtol.
    h = np.array(r.history)
    anchor = h[0]
    for ev, _, best in h:
        if best < anchor[2] * (1 - d["stall_rtol"]):
            anchor = (ev, _, best)
    assert anchor[0] + d["stall_window"] <= r.evaluations <= anchor[0] + d["stall_window"] + 25_000


def test_the_default_cap_holds(monkeypatch):

    monkeypatch.setattr(workers, "STALL_PER_VERTEX", 10**9)  # never stalls
    s = surface(4, 40, 40)
    t0 = time.perf_counter()
    r = surfopt.optimize(s, 60, seed=0, default_time_limit=0.5)
    assert r.info["stopped_by"] == "time_limit"
    assert time.perf_counter() - t0 < 3.0


# ----------------------------------------------------------------------- the clock
class SlowClock:
    """``time.perf_counter`` running ``factor`` times faster than real time, with jitter: to
    the code it looks like a machine ``factor`` times slower under an uneven load."""

    def __init__(self, factor=10.0, seed=0):
        self.real = time.perf_counter
        self.t0 = self.real()
        self.factor = factor
        self.rng = np.random.default_rng(seed)
        self.offset = 0.0

    def __call__(self):
        self.offset += float(self.rng.exponential(1e-3))
        return self.t0 + self.factor * (self.real() - self.t0) + self.offset


# Without a budget only the 60-s cap reads the clock; lifted here, the stall rule decides.
@pytest.mark.parametrize(
    "kw", [{"max_evaluations": 60_000}, {"default_time_limit": 1e6, "stall_window": 500}]
)
def test_evaluation_and_stall_bounded_runs_do_not_depend_on_the_clock(monkeypatch, kw):
    s = surface(5, 30, 34)
    n = 45
    surfopt.optimize(s, n, seed=1, max_evaluations=100)  # compile outside the slowed runs
    fast = surfopt.optimize(s, n, seed=1, **kw)
    monkeypatch.setattr(time, "perf_counter", SlowClock(10.0))
    slow = surfopt.optimize(s, n, seed=1, **kw)
    monkeypatch.setattr(time, "perf_counter", SlowClock(3.0, seed=7))
    jittery = surfopt.optimize(s, n, seed=1, **kw)
    for r in (slow, jittery):
        assert r.info["stopped_by"] == fast.info["stopped_by"] != "time_limit"
        assert r.vertices_rc.tolist() == fast.vertices_rc.tolist()
        assert r.triangles.tolist() == fast.triangles.tolist()
        assert r.sse == fast.sse and r.evaluations == fast.evaluations


# ----------------------------------------------------------------------- API messages
def test_a_bare_array_is_named():
    z = np.random.default_rng(0).random((10, 10))
    with pytest.raises(
        ParameterError,
        match="surface: expected a GridSurface, got ndarray; use GridSurface.from_array",
    ):
        surfopt.optimize(z, 20)


@pytest.mark.parametrize("method", registry.names())
def test_misspelled_options_are_rejected_by_name_for_every_method(method):
    with pytest.raises(ParameterError, match=rf"unknown option 'popluation' for method '{method}'"):
        surfopt.optimize(surface(), 20, method=method, max_evaluations=10, popluation=1)


def test_known_options_are_listed():
    with pytest.raises(ParameterError, match="known: .*population") as e:
        surfopt.optimize(surface(), 20, popluation=1)
    assert "radius" in str(e.value) and "workers" in str(e.value)
    with pytest.raises(ParameterError, match="known: .*npop"):
        surfopt.optimize(surface(), 20, preset="paper", population=2)
    with pytest.raises(ParameterError, match="known: none"):
        surfopt.optimize(surface(), 20, method="uniform", variant="sse")


def test_n_below_the_hull_says_so():
    z = np.zeros((9, 9))
    z[0, 0] = z[0, 8] = z[8, 0] = z[8, 8] = np.nan  # 8 hull vertices
    with pytest.raises(ParameterError, match="n = 5 is below the 8 hull points needed"):
        surfopt.optimize(GridSurface.from_array(z), 5)
    with pytest.raises(ParameterError, match="n = 3 is below the 4 hull points needed"):
        surfopt.optimize(surface(), 3)


def test_the_report_says_why_the_run_stopped(tmp_path):
    import json

    from conftest import run_cli

    # Small enough to stall (a window of 4000 x 12 trials) well inside the 5-s default cap.
    z = random_surface(np.random.default_rng(9), 16, 16)
    np.save(tmp_path / "z.npy", z)
    for extra, why in ((["--max-evaluations", "3000"], "max_evaluations"), ([], "stalled")):
        rep = tmp_path / "r.json"
        res = run_cli("convert", tmp_path / "z.npy", "-o", tmp_path / "m.ply", "-n", 12,
                      "--report", rep, *extra)  # fmt: skip
        assert res.exit_code == 0, res.output
        assert json.loads(rep.read_text())["stopped_by"] == why


def test_ega_cut_short_while_seeding_still_returns_n_valid_points():
    s = surface(6, 40, 44, holes=True)
    r = surfopt.optimize(s, 120, seed=0, time_limit=1e-9)
    assert r.info["stopped_by"] == "time_limit" and r.info["origin"].startswith("greedy")
    assert r.n_vertices == 120 and len(np.unique(r.vertices_rc, axis=0)) == 120
    assert s.valid[r.vertices_rc[:, 0], r.vertices_rc[:, 1]].all()
    assert r.sse == pytest.approx(surfopt.evaluate(s, r.vertices_rc, r.triangles).sse, rel=1e-9)


def test_a_conversions_time_limit_covers_its_reading_and_writing():
    """The optimizer gets the conversion's limit (or ega's default cap) less the time the
    conversion has spent and the encoding's reserve; other budgets set no clock."""
    from surfopt.optimize.ega.workers import default_search_limit
    from surfopt.workflows.convert import ConvertOptions
    from surfopt.workflows.deadline import conversion_deadline, encode_reserve

    s = GridSurface.from_array(np.zeros((30, 40)))
    keep = encode_reserve(s.z.size, 50)
    assert keep == pytest.approx(0.05 + 4e-8 * 1200 + 2e-6 * 50)
    t0 = time.perf_counter() - 1.0  # a second spent reading

    def keywords(**options):
        return conversion_deadline(
            ConvertOptions(n=50, **options), s.z.size, t0
        ).optimizer_keywords(keep)

    run = keywords(method="ega", time_limit=3.0)
    assert set(run) == {"time_limit"}
    assert 3.0 - 1.5 - keep < run["time_limit"] <= 3.0 - 1.0 - keep
    run = keywords(method="ega")
    limit = default_search_limit(s.z.size)
    assert set(run) == {"default_time_limit"}
    assert limit - 1.5 - keep < run["default_time_limit"] <= limit - 1.0 - keep
    assert keywords(method="ega", max_evaluations=100) == {}
    assert keywords(method="greedy") == {}
    run = keywords(method="ega", time_limit=0.5)  # nothing left: the smallest positive limit
    assert run["time_limit"] == 1e-3


def test_until_ends_the_clock_earlier_and_keeps_the_counts():
    """A stage budget from :meth:`Termination.until`: its own (earlier) clock, the parent's
    counts, stall rule and stop reason, and the parent's limit untouched."""
    from surfopt.optimize.budget import Stall, Termination

    parent = Termination(time_limit=100.0, max_evaluations=50, stall=Stall(10, 0.0))
    stage = parent.until(1e-9)
    assert parent.time_limit == 100.0 and stage.time_limit == 1e-9
    assert stage.done() and stage.stopped_by == "time_limit" == parent.stopped_by
    parent.stopped_by = None
    stage.note(5.0)  # the stall window starts here, in the parent
    stage.spend(7)
    assert parent.evaluations == 7 == stage.evaluations
    assert parent.left_evaluations() == 3  # the stall window (10) is the nearer bound
    assert not parent.done()
    stage.spend(43)
    assert parent.done() and parent.stopped_by == "max_evaluations"
