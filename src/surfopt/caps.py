"""Closing a full-turn cylinder mesh: a flat cap on each open end, no new vertex.

A closed scan's mesh is a tube whose two rims are the vertices of the grid's first and last
rows (one height ζ each, so each rim is a planar polygon round the axis). Each rim is
triangulated as a polygon in its plane: the Delaunay triangles of the rim's vertices that lie
inside it, or ear clipping when those do not make up the polygon. The caps use only the rim
vertices, so the mesh keeps exactly n vertices, and they wind against the tube's rim edges, so
the closed mesh is consistently oriented.
"""

from __future__ import annotations

import numpy as np


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """The rims of a mesh: closed chains of directed edges that have no reverse twin.

    Returns
    -------
    list of ndarray of shape (k,), int64
        Each loop's vertices in the direction of its faces' edges. Empty when a rim is not a
        simple closed chain (it then cannot be capped).
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    a, b = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
    twins = set(zip(b.tolist(), a.tolist(), strict=True))
    nxt: dict = {}
    for u, w in zip(a.tolist(), b.tolist(), strict=True):
        if (u, w) not in twins:
            if u in nxt:
                return []  # a vertex with two rim edges out: a pinch, not a simple rim
            nxt[u] = w
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, u = [], start
        while u not in seen:
            seen.add(u)
            loop.append(u)
            if u not in nxt:
                return []
            u = nxt[u]
        if u != start:
            return []
        loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def _area2(p):
    x, y = p[:, 0], p[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _ear_clip(p: np.ndarray) -> list:
    """Triangles (indices into p) of a simple counter-clockwise polygon, fattest ear first."""
    idx = list(range(len(p)))
    out = []

    def angle_quality(i, j, k):
        a, b, c = p[i], p[j], p[k]
        e = [b - a, c - b, a - c]
        ln = [np.hypot(*v) + 1e-300 for v in e]
        cos = [-(e[0] @ e[2]) / (ln[0] * ln[2]), -(e[0] @ e[1]) / (ln[0] * ln[1]),
               -(e[1] @ e[2]) / (ln[1] * ln[2])]  # fmt: skip
        return -max(cos)  # larger is better: the smallest angle is largest

    while len(idx) > 3:
        best, best_q = None, -np.inf
        for m in range(len(idx)):
            i, j, k = idx[m - 1], idx[m], idx[(m + 1) % len(idx)]
            a, b, c = p[i], p[j], p[k]
            if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) <= 0:
                continue
            inside = False
            for q in idx:
                if q in (i, j, k):
                    continue
                d = p[q]
                s1 = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0])
                s2 = (c[0] - b[0]) * (d[1] - b[1]) - (c[1] - b[1]) * (d[0] - b[0])
                s3 = (a[0] - c[0]) * (d[1] - c[1]) - (a[1] - c[1]) * (d[0] - c[0])
                if s1 >= 0 and s2 >= 0 and s3 >= 0:
                    inside = True
                    break
            if inside:
                continue
            q = angle_quality(i, j, k)
            if q > best_q:
                best, best_q = m, q
        if best is None:  # numerically degenerate: cut any convex-or-flat corner
            best = 0
        out.append((idx[best - 1], idx[best], idx[(best + 1) % len(idx)]))
        del idx[best]
    out.append(tuple(idx))
    return out


def cap_polygon(p2: np.ndarray) -> np.ndarray:
    """Triangulate a simple polygon given in order (either orientation).

    Parameters
    ----------
    p2 : ndarray of shape (k, 2), float64

    Returns
    -------
    ndarray of shape (k - 2, 3), int64
        Indices into ``p2``, wound like the polygon.
    """
    from matplotlib.path import Path as MplPath
    from scipy.spatial import Delaunay, QhullError

    k = len(p2)
    ccw = _area2(p2) > 0
    q = p2 if ccw else p2[::-1]
    tris = None
    try:
        d = Delaunay(q).simplices
        inside = MplPath(q).contains_points(q[d].mean(axis=1))
        cand = d[inside]
        edges = {
            tuple(sorted(e))
            for t in cand.tolist()
            for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))
        }
        rim = {tuple(sorted((i, (i + 1) % k))) for i in range(k)}
        if len(cand) == k - 2 and rim <= edges:
            tris = cand
    except QhullError:
        pass
    if tris is None:
        tris = np.asarray(_ear_clip(q), dtype=np.int64)
    t = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    a = q[t]
    area = (a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 1, 1] - a[:, 0, 1]) * (
        a[:, 2, 0] - a[:, 0, 0]
    )
    t[area < 0] = t[area < 0][:, [0, 2, 1]]
    if not ccw:
        t = (k - 1 - t)[:, [0, 2, 1]]
    return t


def cap_faces(vertices: np.ndarray, faces: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Faces that close each rim of a tube mesh, wound against the rim's edges.

    Parameters
    ----------
    vertices : ndarray of shape (n, 3)
    faces : ndarray of shape (m, 3), int
        The tube, consistently wound.
    rotation : ndarray of shape (3, 3)
        The cylinder frame's rotation (column 1 is the axis): rims are triangulated in the
        plane of columns 0 and 2.

    Returns
    -------
    ndarray of shape (k, 3), int64
        Empty when the tube has no simple rims.
    """
    rot = np.asarray(rotation, dtype=np.float64)
    out = []
    for loop in boundary_loops(faces):
        if len(loop) < 3:
            continue
        rev = loop[::-1]  # a cap's edges run against the rim's
        local = np.asarray(vertices, dtype=np.float64)[rev] @ rot
        out.append(rev[cap_polygon(local[:, [0, 2]])])
    return np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)
