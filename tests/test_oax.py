"""The orthogonal arrays, Eq. (2) and the OAX, against the paper's worked examples."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surfopt.exceptions import ParameterError
from surfopt.optimize import oax
from surfopt.optimize.oax import (
    OAX,
    block_counts,
    main_effects,
    orthogonal_array,
    pick_factor,
    print_ranks,
    segments,
)

# Table 1 of the paper, typed in from the text.
TABLE1_L = np.array(
    [
        [1, 1, 1, 1, 1, 1, 1, 1, 1],
        [1, 1, 1, 1, 1, 1, 1, 2, 2],
        [1, 1, 1, 2, 2, 2, 2, 1, 1],
        [1, 1, 1, 2, 2, 2, 2, 2, 2],
        [1, 2, 2, 1, 1, 2, 2, 1, 1],
        [1, 2, 2, 1, 1, 2, 2, 2, 2],
        [1, 2, 2, 2, 2, 1, 1, 1, 1],
        [1, 2, 2, 2, 2, 1, 1, 2, 2],
        [2, 1, 2, 1, 2, 1, 2, 1, 2],
        [2, 1, 2, 1, 2, 1, 2, 2, 1],
        [2, 1, 2, 2, 1, 2, 1, 1, 2],
        [2, 1, 2, 2, 1, 2, 1, 2, 1],
        [2, 2, 1, 1, 2, 2, 1, 1, 2],
        [2, 2, 1, 1, 2, 2, 1, 2, 1],
        [2, 2, 1, 2, 1, 1, 2, 1, 2],
        [2, 2, 1, 2, 1, 1, 2, 2, 1],
    ]
)
TABLE1_Y = np.array([56, 54, 58, 56, 60, 58, 58, 56, 60, 58, 58, 56, 60, 58, 54, 52], dtype=float)
TABLE1_S1 = [2.469, 2.469, 2.566, 2.387, 2.566, 2.566, 2.469, 2.387, 2.474]
TABLE1_S2 = [2.479, 2.479, 2.382, 2.561, 2.382, 2.382, 2.479, 2.561, 2.474]
TABLE1_MED = [9.84497, 9.84497, 183.385, 174.2441, 183.3853, 183.3853, 9.845215, 174.2441, 0.704102]
TABLE1_RANK = [3, 2, 7, 6, 9, 8, 4, 5, 1]

# Fig. 6 / Table 2: the parents' chromosomes, segment by segment.
FIG6_C1 = [
    "010",
    "1",
    "001",
    "0011",
    "100001210010",
    "010200100",
    "1011211002000100121000",
    "010101",
    "1010",
]
FIG6_C2 = [
    "001",
    "1",
    "001",
    "0200",
    "000000102102",
    "000011011",
    "0000000101121011110221",
    "020100",
    "0002",
]
TABLE2_D1 = ["001", "1", "001", "0200", "100001210010", "010200100", None, "020100", "1010"]
TABLE2_D2 = ["001", "1", "001", "0200", "000000102102", "010200100", None, "020100", "1010"]


def genes(strings) -> list[int]:
    return [int(ch) for s in strings for ch in s.replace(" ", "")]


def masks_from_counts(c1, c2, shape, block=2):
    """Two parents with the given block counts whose points never share a cell inside a block
    holding 1..block²-1 points: parent 1 fills each block's cells first-to-last, parent 2
    last-to-first, so equal count strings still differ in configuration."""
    H, W = shape
    Mx = W // block
    out = []
    for counts, reverse in ((c1, False), (c2, True)):
        m = np.zeros(shape, dtype=bool)
        for b, k in enumerate(counts):
            br, bc = divmod(b, Mx)
            cells = [(br * block + i, bc * block + j) for i in range(block) for j in range(block)]
            if reverse:
                cells = cells[::-1]
            for r, c in cells[:k]:
                m[r, c] = True
        out.append(m)
    return out


def repaired_fig6_c2(position: int = 8) -> list[str]:
    """C2 of Fig. 6 with its typo repaired: one nonzero digit of segment 7 lowered by one."""
    s7 = list(FIG6_C2[6])
    assert s7[position - 1] != "0"
    s7[position - 1] = str(int(s7[position - 1]) - 1)
    return FIG6_C2[:6] + ["".join(s7)] + FIG6_C2[7:]


def seg_strings(counts, segs):
    return ["".join(map(str, counts[s:e])) for s, e in segs]


# ------------------------------------------------------------------------ orthogonal arrays
def test_oa9_is_table1():
    np.testing.assert_array_equal(orthogonal_array(9), TABLE1_L)


@pytest.mark.parametrize(
    "a,f", [(1, 2), (2, 4), (3, 4), (7, 8), (8, 16), (9, 16), (15, 16), (16, 32), (63, 64)]
)
def test_oa_rows(a, f):
    assert orthogonal_array(a).shape == (f, a)


def test_oa_orthogonal_up_to_63_factors():
    for F in range(1, 64):
        L = orthogonal_array(F)
        f = len(L)
        assert set(np.unique(L)) <= {1, 2}
        assert (L[0] == 1).all()  # experiment 1 is parent 1
        np.testing.assert_array_equal((L == 1).sum(axis=0), f // 2)
        for i, j in itertools.combinations(range(F), 2):
            for a, b in ((1, 1), (1, 2), (2, 1), (2, 2)):
                assert np.count_nonzero((L[:, i] == a) & (L[:, j] == b)) == f // 4, (F, i, j)


def test_oa_bad_size():
    with pytest.raises(ParameterError):
        orthogonal_array(0)


# ------------------------------------------------------------------------ Eq. (2), Table 1
def test_table1_main_effects():
    S, med = main_effects(TABLE1_L, TABLE1_Y)
    np.testing.assert_array_equal(np.round(S[:, 0] * 1e3, 3), TABLE1_S1)
    np.testing.assert_array_equal(np.round(S[:, 1] * 1e3, 3), TABLE1_S2)
    # The printed MEDs carry float32 rounding (multiples of 2^-12 in units of 1e-6).
    np.testing.assert_allclose(med * 1e6, TABLE1_MED, rtol=1e-3)
    np.testing.assert_array_equal(oax.best_levels(S), [2, 2, 1, 2, 1, 1, 2, 2, 1])
    assert pick_factor(med, "min") == 8  # factor 9
    assert pick_factor(med, "max") == 2  # factor 3 (ties 3, 5, 6: the lowest index)


def test_table1_printed_rank_is_ascending_med():
    np.testing.assert_array_equal(print_ranks(TABLE1_MED), TABLE1_RANK)


def test_main_effects_by_hand():
    # Two factors, f = 4: rows (1,1) (1,2) (2,1) (2,2); Y = 1/y.
    y = np.array([1.0, 2.0, 4.0, 5.0])
    S, med = main_effects(orthogonal_array(2), y)
    Y2 = 1 / y**2
    np.testing.assert_allclose(S, [[Y2[0] + Y2[1], Y2[2] + Y2[3]], [Y2[0] + Y2[2], Y2[1] + Y2[3]]])
    np.testing.assert_allclose(med, np.abs(S[:, 0] - S[:, 1]))
    Smax, _ = main_effects(orthogonal_array(2), y, minimize=False)
    np.testing.assert_allclose(Smax[0], [1 + 4, 16 + 25])


def test_main_effects_rejects_bad_input():
    with pytest.raises(ParameterError):
        main_effects(orthogonal_array(2), [1.0, 0.0, 1.0, 1.0])
    with pytest.raises(ParameterError):
        main_effects(orthogonal_array(2), [1.0, 1.0])


# ------------------------------------------------------------------------ segmentation
def test_fig4_segmentation_a8():
    c1 = genes(["1120", "1011", "1010", "0101"])
    c2 = genes(["2101", "0111", "1010", "0101"])
    p1, p2 = masks_from_counts(c1, c2, (8, 8))
    np.testing.assert_array_equal(block_counts(p1), c1)
    np.testing.assert_array_equal(block_counts(p2), c2)
    segs = segments(p1, p2)
    assert len(segs) == 8
    assert seg_strings(c1, segs) == ["1120", "10", "1", "1", "1", "01", "001", "01"]
    assert seg_strings(c2, segs) == ["2101", "01", "1", "1", "1", "01", "001", "01"]


def test_fig4_identical_segment_is_merged():
    c1 = genes(["1120", "1011", "1010", "0101"])
    c2 = genes(["2101", "0111", "1010", "0101"])
    p1, p2 = masks_from_counts(c1, c2, (8, 8))
    # Make segment 3 (0-based block 6, one point) hold the same cell in both parents.
    p2[2:4, 4:6] = p1[2:4, 4:6]
    segs = segments(p1, p2)
    assert len(segs) == 7
    assert (4, 7) in segs  # block 6 went into the previous segment (4, 6)


@pytest.mark.parametrize("position", [p for p in range(8, 22) if FIG6_C2[6][p - 1] != "0"])
def test_fig6_segmentation_repaired(position):
    c1 = genes(FIG6_C1)
    c2 = genes(repaired_fig6_c2(position))
    assert len(c1) == len(c2) == 64 and sum(c1) == sum(c2) == 34
    p1, p2 = masks_from_counts(c1, c2, (16, 16))
    segs = segments(p1, p2)
    assert [e - s for s, e in segs] == [3, 1, 3, 4, 12, 9, 22, 6, 4]


def test_fig6_typo_is_real():
    assert sum(genes(FIG6_C1)) == 34 and sum(genes(FIG6_C2)) == 35


def test_segments_rejects_unequal_counts():
    p1 = np.zeros((4, 4), bool)
    p2 = p1.copy()
    p1[0, 0] = True
    with pytest.raises(ParameterError):
        segments(p1, p2)


def naive_segments(p1, p2, block):
    """Walk the blocks keeping running counts; cut where they agree on a new value in (0, n)."""
    H, W = p1.shape
    My, Mx = H // block, W // block

    def cells(b):
        br, bc = divmod(b, Mx)
        r1 = H if br == My - 1 else (br + 1) * block
        c1 = W if bc == Mx - 1 else (bc + 1) * block
        return [(r, c) for r in range(br * block, r1) for c in range(bc * block, c1)]

    n = int(p1.sum())
    cuts, seen, a, b = [], set(), 0, 0
    for k in range(My * Mx):
        a += sum(p1[r, c] for r, c in cells(k))
        b += sum(p2[r, c] for r, c in cells(k))
        if a == b and 0 < a < n and a not in seen:
            seen.add(a)
            cuts.append(k + 1)
    bounds = [0] + cuts + [My * Mx]
    raw = list(zip(bounds[:-1], bounds[1:]))
    same = [all(p1[r, c] == p2[r, c] for k in range(s, e) for r, c in cells(k)) for s, e in raw]
    out = []
    for (s, e), eq in zip(raw, same):
        if eq and out:
            out[-1] = (out[-1][0], e)
        elif not eq:
            out.append((s, e))
    if not out:
        return [(0, My * Mx)]
    out[0] = (0, out[0][1])
    out[-1] = (out[-1][0], My * Mx)
    return out


def random_parents(rng, H, W, n, corners=True, share=0.0):
    fixed = np.zeros((H, W), bool)
    if corners:
        fixed[[0, 0, -1, -1], [0, -1, 0, -1]] = True
    out = []
    free = np.flatnonzero(~fixed.ravel())
    base = rng.choice(free, size=n - fixed.sum(), replace=False)
    for _ in range(2):
        pick = base.copy()
        # keep a share of the first parent's points, re-draw the rest
        redo = rng.random(len(pick)) >= share
        pool = np.setdiff1d(free, pick[~redo])
        pick[redo] = rng.choice(pool, size=int(redo.sum()), replace=False)
        m = fixed.ravel().copy()
        m[pick] = True
        out.append(m.reshape(H, W))
    return out[0], out[1], fixed


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    H=st.integers(3, 17),
    W=st.integers(3, 17),
    block=st.sampled_from([1, 2, 3]),
    frac=st.floats(0.05, 0.6),
    share=st.sampled_from([0.0, 0.5, 0.9]),
)
def test_segments_match_naive(seed, H, W, block, frac, share):
    rng = np.random.default_rng(seed)
    n = max(5, int(frac * H * W))
    p1, p2, _ = random_parents(rng, H, W, n, share=share)
    segs = segments(p1, p2, block)
    assert segs == naive_segments(p1, p2, block)
    # corresponding segments hold equal counts, at least one point, and differ in configuration
    bmap, m = oax.block_map((H, W), block)
    if len(segs) > 1:
        for s, e in segs:
            cells = (bmap >= s) & (bmap < e)
            assert p1.ravel()[cells].sum() == p2.ravel()[cells].sum() >= 1
            assert (p1.ravel()[cells] != p2.ravel()[cells]).any()


# ------------------------------------------------------------------------ OAX children
class SegmentAdditive:
    """y = base + sum_j w_j [segment j taken from parent 2]: an exactly additive fitness."""

    def __init__(self, p1, p2, segs, weights, base, block=2):
        self.p1, self.p2 = p1.ravel(), p2.ravel()
        bmap, _ = oax.block_map(p1.shape, block)
        self.cells = [(bmap >= s) & (bmap < e) for s, e in segs]
        self.w = np.asarray(weights, float)
        self.base = base
        self.calls = 0

    def __call__(self, flat):
        self.calls += 1
        y = self.base
        for j, c in enumerate(self.cells):
            if np.array_equal(flat[c], self.p2[c]):
                y += self.w[j]
            else:
                assert np.array_equal(flat[c], self.p1[c])
        return float(y)


def fig6_parents():
    c1 = genes(FIG6_C1)
    c2 = genes(repaired_fig6_c2(8))
    return masks_from_counts(c1, c2, (16, 16)), c1, c2


@pytest.mark.parametrize(
    "flip,flipped,e_d2", [("max_med", {2, 4, 5}, 54.0), ("min_med", {8}, 52.0)]
)
def test_table2_children(flip, flipped, e_d2):
    (p1, p2), c1, c2 = fig6_parents()
    segs = segments(p1, p2)
    # Table 1's y is additive in the factors: 56 + 2[f3] - 2[f4] + 2[f5] + 2[f6] - 2[f8] (level 2)
    fit = SegmentAdditive(p1, p2, segs, [0, 0, 2, -2, 2, 2, 0, -2, 0], 56.0)
    op = OAX((16, 16), child2_flip=flip)
    out = op(p1.ravel(), p2.ravel(), fit, y1=56.0, y2=None)
    np.testing.assert_array_equal(out.y, TABLE1_Y)
    # experiment 1 is parent 1 and D1 is OA row 16: 15 experiments + D2
    assert out.a == 9 and out.evaluations == 16 == fit.calls
    (d1, e1), (d2, e2) = out.children
    assert e1 == 52.0 and e2 == e_d2
    np.testing.assert_array_equal(out.child_levels[0], [2, 2, 1, 2, 1, 1, 2, 2, 1])
    diff = np.flatnonzero(out.child_levels[0] != out.child_levels[1]).tolist()
    assert len(diff) == 1 and diff[0] in flipped
    c7 = repaired_fig6_c2(8)[6]
    assert seg_strings(block_counts(d1.reshape(16, 16)), segs) == [s or c7 for s in TABLE2_D1]


def test_table2_d2_is_the_largest_printed_med_flipped():
    # In float64 factors 3, 5 and 6 tie for the largest MED (the lowest index, 3, is flipped);
    # the authors' float32 MEDs make 5 and 6 the largest, and Table 2's D2 flips factor 5.
    (p1, p2), _, _ = fig6_parents()
    segs = segments(p1, p2)
    k = pick_factor(TABLE1_MED, "max")
    assert k == 4
    d2 = np.array([2, 2, 1, 2, 1, 1, 2, 2, 1])
    d2[k] = 3 - d2[k]
    child = OAX((16, 16)).assemble(p1.ravel(), p2.ravel(), segs, d2)
    c7 = repaired_fig6_c2(8)[6]
    assert seg_strings(block_counts(child.reshape(16, 16)), segs) == [s or c7 for s in TABLE2_D2]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), share=st.sampled_from([0.0, 0.5, 0.8]))
def test_additive_fitness_d1_is_optimum(seed, share):
    rng = np.random.default_rng(seed)
    p1, p2, _ = random_parents(rng, 16, 16, 34, corners=False, share=share)
    segs = segments(p1, p2)
    if len(segs) < 2:
        return
    w = rng.integers(-3, 4, size=len(segs))
    # base large against the effects, so the 1/y^2 transform is close to linear
    fit = SegmentAdditive(p1, p2, segs, w, 1e4)
    out = OAX((16, 16))(p1.ravel(), p2.ravel(), fit)
    assert out.children[0][1] == 1e4 + np.minimum(w, 0).sum()


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    H=st.integers(4, 20),
    W=st.integers(4, 20),
    block=st.sampled_from([1, 2, 3]),
    frac=st.floats(0.05, 0.5),
    share=st.sampled_from([0.0, 0.7]),
    flip=st.sampled_from(["min_med", "max_med"]),
    a_max=st.sampled_from([None, 3]),
)
def test_oax_children_feasible(seed, H, W, block, frac, share, flip, a_max):
    rng = np.random.default_rng(seed)
    n = max(6, int(frac * H * W))
    p1, p2, fixed = random_parents(rng, H, W, n, share=share)
    weights = rng.random(H * W) + 0.1
    calls = []

    def fitness(flat):
        calls.append(1)
        return float(weights @ flat)

    op = OAX((H, W), block, flip, a_max)
    out = op(p1.ravel(), p2.ravel(), fitness, y1=float(weights @ p1.ravel()))
    if out is None:
        assert len(segments(p1, p2, block)) == 1
        return
    if a_max is not None:
        assert out.a <= a_max
    assert out.evaluations == len(calls)
    for child, y in list(out.children) + [(x, None) for x in out.experiments]:
        assert child.sum() == n
        assert child[fixed.ravel()].all()
        # every cell comes from a parent; the selected cells are distinct by construction
        assert ((child == p1.ravel()) | (child == p2.ravel())).all()
        v = np.flatnonzero(child)
        assert len(np.unique(v)) == n
        if y is not None:
            assert y == pytest.approx(float(weights @ child))


def test_oax_skips_equal_parents():
    rng = np.random.default_rng(1)
    p1, _, _ = random_parents(rng, 8, 8, 10)
    assert OAX((8, 8))(p1.ravel(), p1.ravel(), lambda m: 1.0) is None
    assert oax.crossover(p1, p1, lambda m: 1.0) is None


def test_crossover_public_wrapper():
    (p1, p2), _, _ = fig6_parents()
    opt = p1 & p2
    out = oax.crossover(p1, p2, lambda m: float(np.count_nonzero(m != opt)) + 1, y1=None)
    assert out.a == 9 and len(out.y) == 16 and out.evaluations >= 16
    assert out.children[0][1] <= out.y.min()


def test_oax_stops_at_a_perfect_experiment():
    (p1, p2), _, _ = fig6_parents()
    segs = segments(p1, p2)
    target = OAX((16, 16)).assemble(p1.ravel(), p2.ravel(), segs, orthogonal_array(9)[5])
    out = OAX((16, 16))(p1.ravel(), p2.ravel(), lambda m: float(np.count_nonzero(m != target)))
    assert len(out.y) == 6 and out.y[-1] == 0
    assert np.array_equal(out.children[0][0], target)
