"""Two-level orthogonal arrays L_f(2^(f-1)) in the Taguchi column order of the paper's Table 1.

The array for ``F`` factors has ``f = 2**ceil(log2(F + 1))`` rows (experiments) and uses the
first ``F`` of the ``f - 1`` columns. Entry ``L[r, c-1] = 1 + parity(bitreverse(r) & c)`` for
row ``r = 0..f-1`` and 1-based column ``c``: the basic columns 1, 2, 4, 8, ... are the bits of the
row index from the most significant down (column 1 is level 1 on the first half of the rows),
and column ``2**k + s`` is the XOR of columns ``2**k`` and ``s``. This is the construction of
Leung & Wang (2001) and of the Ho lab's IGA code; the Sylvester (Hadamard) order holds the same
columns in another order and does not reproduce Table 1.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..exceptions import ParameterError


def n_experiments(n_factors: int) -> int:
    """Rows ``f = 2**ceil(log2(n_factors + 1))`` of the array for ``n_factors`` factors.

    Examples
    --------
    >>> [n_experiments(a) for a in (1, 7, 8, 9, 15, 16)]
    [2, 8, 16, 16, 16, 32]
    """
    if isinstance(n_factors, bool) or int(n_factors) != n_factors or n_factors < 1:
        raise ParameterError(f"n_factors must be a whole number >= 1, got {n_factors!r}")
    return 1 << int(n_factors).bit_length()  # smallest power of two > n_factors


@lru_cache(maxsize=64)
def _full_array(f: int) -> np.ndarray:
    J = f.bit_length() - 1
    r = np.arange(f)
    rev = np.zeros(f, dtype=np.int64)
    for b in range(J):  # bit-reverse the J-bit row index
        rev |= ((r >> b) & 1) << (J - 1 - b)
    c = np.arange(1, f)
    bits = rev[:, None] & c[None, :]
    parity = np.zeros_like(bits)
    while bits.any():
        parity ^= bits & 1
        bits >>= 1
    out = (1 + parity).astype(np.int8)
    out.setflags(write=False)
    return out


def orthogonal_array(n_factors: int) -> np.ndarray:
    """The first ``n_factors`` columns of the two-level orthogonal array ``L_f(2^(f-1))``.

    Parameters
    ----------
    n_factors : int
        Number of factors ``F >= 1`` (OAX segments).

    Returns
    -------
    ndarray of shape (f, n_factors), int8
        Levels 1 and 2; ``f = 2**ceil(log2(F + 1))``. Row 0 is all level 1. Every pair of
        columns holds each of the level pairs (1,1), (1,2), (2,1), (2,2) exactly ``f/4`` times.

    Examples
    --------
    >>> orthogonal_array(3)
    array([[1, 1, 1],
           [1, 2, 2],
           [2, 1, 2],
           [2, 2, 1]], dtype=int8)
    """
    f = n_experiments(n_factors)
    return np.array(_full_array(f)[:, : int(n_factors)])
