"""Slow, obvious references that the fast kernels are checked against.

Nothing here shares code with ``src/surfopt`` beyond reading the surface's arrays.
"""

from __future__ import annotations

import numpy as np


def naive_sse(z, valid, vertices_rc, triangles, vertices_z=None):
    """Eq. (1) point by point: find a triangle holding the point, interpolate barycentrically.

    Parameters
    ----------
    z : ndarray of shape (H, W)
    valid : ndarray of shape (H, W), bool
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int
    vertices_z : ndarray of shape (n,), optional

    Returns
    -------
    sse : float
    max_abs : float
    uncovered : int
        Valid points in no triangle.
    """
    H, W = z.shape
    v = np.asarray(vertices_rc, dtype=float)
    vz = z[vertices_rc[:, 0], vertices_rc[:, 1]] if vertices_z is None else np.asarray(vertices_z)
    rr, cc = np.nonzero(valid)
    done = np.zeros(len(rr), dtype=bool)
    interp = np.zeros(len(rr))
    for a, b, c in np.asarray(triangles):
        (ra, ca), (rb, cb), (rc, cc_) = v[a], v[b], v[c]
        det = (cb - ca) * (rc - ra) - (cc_ - ca) * (rb - ra)
        if det == 0:
            continue
        # barycentric weights of every grid point for this triangle
        l1 = ((cc - ca) * (rc - ra) - (cc_ - ca) * (rr - ra)) / det
        l2 = ((cb - ca) * (rr - ra) - (cc - ca) * (rb - ra)) / det
        l0 = 1.0 - l1 - l2
        inside = (l0 >= -1e-12) & (l1 >= -1e-12) & (l2 >= -1e-12) & ~done
        interp[inside] = l0[inside] * vz[a] + l1[inside] * vz[b] + l2[inside] * vz[c]
        done |= inside
    d = z[rr, cc][done] - interp[done]
    return float((d * d).sum()), float(np.abs(d).max(initial=0.0)), int((~done).sum())


def scipy_sse(z, valid, vertices_rc):
    """Eq. (1) through scipy: Delaunay + LinearNDInterpolator on the row-major sorted points."""
    from scipy.interpolate import LinearNDInterpolator

    v = np.asarray(vertices_rc)
    v = v[np.lexsort((v[:, 1], v[:, 0]))]
    f = LinearNDInterpolator(v[:, ::-1].astype(float), z[v[:, 0], v[:, 1]])
    rr, cc = np.nonzero(valid)
    zi = f(cc.astype(float), rr.astype(float))
    ok = np.isfinite(zi)
    d = z[rr, cc][ok] - zi[ok]
    return float((d * d).sum()), int((~ok).sum())


def matplotlib_sse(z, valid, vertices_rc, triangles, vertices_z=None):
    """Eq. (1) for a given triangulation through matplotlib's own triangle finder.

    Returns
    -------
    sse : float
    max_abs : float
    uncovered : int
        Valid grid points no triangle contains.
    """
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    v = np.asarray(vertices_rc, dtype=float)
    vz = z[vertices_rc[:, 0], vertices_rc[:, 1]] if vertices_z is None else np.asarray(vertices_z)
    tri = Triangulation(v[:, 1], v[:, 0], np.asarray(triangles))
    rr, cc = np.nonzero(valid)
    zi = LinearTriInterpolator(tri, vz)(cc.astype(float), rr.astype(float))
    ok = ~np.ma.getmaskarray(zi)
    d = z[rr, cc][ok] - np.asarray(zi)[ok]
    return float((d * d).sum()), float(np.abs(d).max(initial=0.0)), int((~ok).sum())
