"""The report's |error| statistics of a tiled mesh, gathered tile by tile.

An untiled conversion takes ``mean_abs_error``, ``abs_error_p95`` and ``abs_error_p99`` from
the whole error map (:func:`surfopt.export.report.error_statistics`). A tiled one never holds
that map: each tile sends back an :class:`ErrorSample` of its points' absolute errors (all of
them up to :data:`SAMPLE_SIZE`, else that many order statistics, each standing for
its share of the points) with their exact count and sum. :func:`merge` then gives the exact mean
and, while every tile fits the sample, the exact percentiles (``numpy.percentile``'s linear
rule, as the untiled report has them); beyond that the percentiles interpolate between the
tiles' order statistics, which are dense near the top (a rank step of 1/2400 of a tile's
points above its 99th percentile), so that the parent's memory stays a small record per tile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Absolute errors a tile sends back at most (with their weights, 1 KB): order statistics at
#: :data:`SAMPLE_QUANTILES`, denser towards the largest errors, where the percentiles are.
SAMPLE_SIZE = 64
SAMPLE_QUANTILES = np.unique(
    np.r_[np.linspace(0, 0.9, 16), np.linspace(0.9, 0.99, 24), np.linspace(0.99, 1, 24)]
)


@dataclass
class ErrorSample:
    """Absolute errors of some grid points, kept whole or as weighted order statistics.

    Attributes
    ----------
    values : ndarray of shape (k,), float64
        Sorted absolute errors (k <= :data:`SAMPLE_SIZE`).
    weights : ndarray of shape (k,), float64
        The points each value stands for (all 1 when kept whole); they sum to ``count``.
    count : int
        Points the sample stands for.
    total : float
        Sum of the absolute errors of all ``count`` points.
    """

    values: np.ndarray
    weights: np.ndarray
    count: int
    total: float

    @classmethod
    def of(cls, abs_errors, size: int = SAMPLE_SIZE) -> ErrorSample:
        """The sample of ``abs_errors`` (any shape, finite; a float64 array is sorted in
        place)."""
        e = np.asarray(abs_errors, dtype=np.float64).reshape(-1)
        e.sort()
        count, total = len(e), float(e.sum())
        if count <= size:
            return cls(e.copy(), np.ones(count), count, total)
        ranks = np.unique(np.round(SAMPLE_QUANTILES * (count - 1)).astype(np.int64))
        # value i stands for the ranks closer to it than to its neighbours
        edges = np.r_[0.0, (ranks[1:] + ranks[:-1]) / 2 + 0.5, float(count)]
        return cls(e[ranks], np.diff(edges), count, total)

    @property
    def whole(self) -> bool:
        return len(self.values) == self.count


def merge(samples) -> dict:
    """``mean_abs_error``, ``abs_error_p95`` and ``abs_error_p99`` of the union of ``samples``
    (0 for no points), as :func:`surfopt.export.report.error_statistics` names them."""
    samples = [s for s in samples if s.count]
    count = sum(s.count for s in samples)
    if not count:
        return {"mean_abs_error": 0.0, "abs_error_p95": 0.0, "abs_error_p99": 0.0}
    values = np.concatenate([s.values for s in samples])
    if all(s.whole for s in samples):
        p95, p99 = np.percentile(values, [95, 99])
    else:
        weights = np.concatenate([s.weights for s in samples])
        p95, p99 = _weighted_percentile(values, weights, [95, 99])
    return {
        "mean_abs_error": float(sum(s.total for s in samples) / count),
        "abs_error_p95": float(p95),
        "abs_error_p99": float(p99),
    }


def _weighted_percentile(values, weights, qs):
    """Percentiles of values each standing for ``weights`` points: the linear rule on the
    points' ranks, a value's points sitting at the middle of its rank span."""
    order = np.argsort(values, kind="stable")
    values, weights = values[order], weights[order]
    del order  # the parent holds every tile's sample: a few arrays of them at most
    n = weights.sum()
    weights *= 0.5
    mid = np.cumsum(weights)
    mid *= 2
    mid -= weights
    mid -= 0.5  # rank (0-based) of each value's middle point
    return [float(np.interp(q / 100 * (n - 1), mid, values)) for q in qs]
