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
    d, uncovered = _point_errors(z, valid, vertices_rc, triangles, vertices_z)
    return float((d * d).sum()), float(np.abs(d).max(initial=0.0)), uncovered


def _point_errors(z, valid, vertices_rc, triangles, vertices_z=None):
    """Signed errors at the covered valid points (first triangle holding a point wins) and the
    count of uncovered ones: the barycentric loop of :func:`naive_sse` and :func:`naive_errors`."""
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
    return z[rr, cc][done] - interp[done], int((~done).sum())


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


def naive_mesh_heights(z, valid, vertices, triangles, nudge=(1e-6, 1e-9), tol=1e-9):
    """Mesh heights point by point, for meshes with float vertices (twin of ``rasterize_mesh``).

    A triangle owns a grid point when the point moved by ``nudge`` = (dx, dy) lies strictly
    inside it (barycentric weights all > 0); it covers the point when the unmoved point is
    within ``tol`` grid units of it. The height comes from barycentric interpolation; among
    several owners of a valid point the one farthest from ``z`` wins.

    Parameters
    ----------
    z : ndarray of shape (H, W)
    valid : ndarray of shape (H, W), bool
    vertices : ndarray of shape (k, 3)
        (x, y, z) = (col, row, height).
    triangles : ndarray of shape (m, 3), int

    Returns
    -------
    height : ndarray of shape (H, W)
        NaN where uncovered.
    count : ndarray of shape (H, W), int
    covered : ndarray of shape (H, W), bool
    """
    H, W = z.shape
    v = np.asarray(vertices, dtype=float)
    height = np.full((H, W), np.nan)
    count = np.zeros((H, W), dtype=int)
    covered = np.zeros((H, W), dtype=bool)
    for r in range(H):
        for c in range(W):
            owners, border = [], []
            for a, b, cc in np.asarray(triangles):
                (xa, ya, za), (xb, yb, zb), (xc, yc, zc) = v[a], v[b], v[cc]
                corners = ((xa, ya), (xb, yb), (xc, yc))
                if (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya) == 0:
                    continue
                w = _barycentric(corners, c + nudge[0], r + nudge[1])
                l0, l1, l2 = _barycentric(corners, float(c), float(r))
                h = l0 * za + l1 * zb + l2 * zc
                if min(w) > 0:
                    owners.append(h)
                    continue
                # distance from the point to the triangle, when outside: to its nearest edge
                if min(l0, l1, l2) >= 0:
                    border.append(h)
                    continue
                dist = min(
                    _segment_distance(c, r, p, q)
                    for p, q in (((xa, ya), (xb, yb)), ((xb, yb), (xc, yc)), ((xc, yc), (xa, ya)))
                )
                if dist <= tol:
                    border.append(h)
            count[r, c] = len(owners)
            if owners:
                covered[r, c] = True
                if valid[r, c]:
                    height[r, c] = max(owners, key=lambda h: abs(z[r, c] - h))
                else:
                    height[r, c] = owners[0]
            elif border:
                covered[r, c] = True
                height[r, c] = border[0]
    return height, count, covered


def _segment_distance(px, py, p, q):
    (x0, y0), (x1, y1) = p, q
    dx, dy = x1 - x0, y1 - y0
    t = ((px - x0) * dx + (py - y0) * dy) / (dx * dx + dy * dy)
    t = min(max(t, 0.0), 1.0)
    return float(np.hypot(px - (x0 + t * dx), py - (y0 + t * dy)))


def _barycentric(corners, px, py):
    (xa, ya), (xb, yb), (xc, yc) = corners
    det = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
    l1 = ((px - xa) * (yc - ya) - (xc - xa) * (py - ya)) / det
    l2 = ((xb - xa) * (py - ya) - (px - xa) * (yb - ya)) / det
    return 1.0 - l1 - l2, l1, l2


def naive_errors(z, valid, vertices_rc, triangles):
    """Signed errors ``z - mesh`` at the covered valid points, point by point (barycentric).

    Returns
    -------
    ndarray of shape (k,)
        One error per covered valid grid point (in no particular order).
    """
    return _point_errors(z, valid, vertices_rc, triangles)[0]


def decode_quantized_mesh(data: bytes) -> dict:
    """A Cesium quantized-mesh 1.0 tile, decoded by the spec (quantized-mesh-encoder has no
    decoder): header, u/v/height (0..32767, zig-zag delta coded), high-water-mark indices,
    edge lists, extensions.

    Returns
    -------
    dict with ``header`` (dict), ``uvh`` (n, 3) int, ``faces`` (m, 3) int, ``edges`` (dict of
    4 arrays) and ``extensions`` ({id: bytes})
    """
    import struct

    names = ["centerX", "centerY", "centerZ", "minimumHeight", "maximumHeight"]
    names += ["sphereX", "sphereY", "sphereZ", "sphereRadius", "horizonX", "horizonY", "horizonZ"]
    header = dict(zip(names, struct.unpack_from("<3d2f4d3d", data, 0), strict=True))
    pos = 88
    (n,) = struct.unpack_from("<I", data, pos)
    pos += 4
    uvh = []
    for _ in range(3):
        zz = np.frombuffer(data, dtype="<u2", count=n, offset=pos).astype(np.int64)
        pos += 2 * n
        uvh.append(np.cumsum((zz >> 1) ^ -(zz & 1)))
    uvh = np.stack(uvh, axis=1)
    wide = n > 65536
    size = 4 if wide else 2
    pos += (-pos) % size
    (m,) = struct.unpack_from("<I", data, pos)
    pos += 4
    codes = np.frombuffer(data, dtype="<u4" if wide else "<u2", count=3 * m, offset=pos)
    pos += size * 3 * m
    highest = 0
    faces = []
    for code in codes.tolist():
        faces.append(highest - code)
        if code == 0:
            highest += 1
    edges = {}
    for side in ("west", "south", "east", "north"):
        (k,) = struct.unpack_from("<I", data, pos)
        pos += 4
        edges[side] = np.frombuffer(data, dtype="<u4" if wide else "<u2", count=k, offset=pos)
        pos += size * k
    extensions = {}
    while pos < len(data):
        ext_id, length = struct.unpack_from("<BI", data, pos)
        pos += 5
        extensions[ext_id] = data[pos : pos + length]
        pos += length
    return {
        "header": header,
        "uvh": uvh,
        "faces": np.asarray(faces, dtype=np.int64).reshape(-1, 3),
        "edges": edges,
        "extensions": extensions,
    }


def naive_mesh_defects(vertices_rc, triangles):
    """Topology of a triangulation of grid points, edge by edge and point by point.

    Returns
    -------
    dict
        ``over_shared``: undirected edges in more than two triangles; ``flipped``: directed
        edges used twice (inconsistent orientation or overlap); ``t_junctions``: (edge,
        vertex) pairs with a vertex strictly inside an edge; ``boundary``: list of boundary
        edges (in one triangle) as ((r, c), (r, c)); ``degenerate``: zero-area triangles.
    """
    v = np.asarray(vertices_rc, dtype=np.int64)
    t = np.asarray(triangles, dtype=np.int64)
    directed: dict = {}
    undirected: dict = {}
    degenerate = 0
    for a, b, c in t:
        (ra, ca), (rb, cb), (rc, cc) = v[a], v[b], v[c]
        if (cb - ca) * (rc - ra) - (cc - ca) * (rb - ra) == 0:
            degenerate += 1
        for p, q in ((a, b), (b, c), (c, a)):
            directed[(p, q)] = directed.get((p, q), 0) + 1
            k = (min(p, q), max(p, q))
            undirected[k] = undirected.get(k, 0) + 1
    t_junctions = 0
    for p, q in undirected:
        (r0, c0), (r1, c1) = v[p], v[q]
        for r, c in v:
            if (r, c) == (r0, c0) or (r, c) == (r1, c1):
                continue
            if (r1 - r0) * (c - c0) - (c1 - c0) * (r - r0) == 0:
                if min(r0, r1) <= r <= max(r0, r1) and min(c0, c1) <= c <= max(c0, c1):
                    t_junctions += 1
    return {
        "over_shared": sum(1 for k in undirected.values() if k > 2),
        "flipped": sum(1 for k in directed.values() if k > 1),
        "t_junctions": t_junctions,
        "boundary": [(tuple(v[p]), tuple(v[q])) for (p, q), k in undirected.items() if k == 1],
        "degenerate": degenerate,
    }


def naive_cover_counts(vertices_rc, triangles, points_rc):
    """How many triangles hold each point strictly inside (points off every edge)."""
    v = np.asarray(vertices_rc, dtype=float)
    pts = np.asarray(points_rc, dtype=float)
    counts = np.zeros(len(pts), dtype=np.int64)
    for a, b, c in np.asarray(triangles):
        (ra, ca), (rb, cb), (rc, cc) = v[a], v[b], v[c]
        d1 = (cb - ca) * (pts[:, 0] - ra) - (pts[:, 1] - ca) * (rb - ra)
        d2 = (cc - cb) * (pts[:, 0] - rb) - (pts[:, 1] - cb) * (rc - rb)
        d3 = (ca - cc) * (pts[:, 0] - rc) - (pts[:, 1] - cc) * (ra - rc)
        inside = ((d1 > 0) & (d2 > 0) & (d3 > 0)) | ((d1 < 0) & (d2 < 0) & (d3 < 0))
        counts += inside
    return counts


def naive_periodic_sse(z, valid, vertices_rc, triangles, vertices_z=None):
    """Eq. (1) on a cylinder of W columns, by brute force over every grid point.

    Each triangle is placed in its minimal unwrap (columns within W/2 of its first vertex's) and
    tried at the shifts -W, 0, +W; a grid point takes the first triangle that holds it
    (barycentric coordinates >= 0, exact rationals). Returns (sse, uncovered count).
    """
    from fractions import Fraction

    z = np.asarray(z, dtype=float)
    H, W = z.shape
    v = np.asarray(vertices_rc, dtype=np.int64)
    vz = z[v[:, 0], v[:, 1]] if vertices_z is None else np.asarray(vertices_z, float)
    placed = []
    for a, b, c in np.asarray(triangles).tolist():
        cols = [int(v[a, 1])]
        for k in (b, c):
            d = (int(v[k, 1]) - cols[0] + W // 2) % W - W // 2
            cols.append(cols[0] + d)
        placed.append(([int(v[a, 0]), int(v[b, 0]), int(v[c, 0])], cols, [vz[a], vz[b], vz[c]]))
    total, uncovered = 0.0, 0
    for r in range(H):
        for col in range(W):
            if not valid[r, col]:
                continue
            hit = None
            for rows, cols, zs in placed:
                for x in (col - W, col, col + W):
                    (y0, y1, y2), (x0, x1, x2) = rows, cols
                    den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
                    if den == 0:
                        continue
                    l0 = Fraction((y1 - y2) * (x - x2) + (x2 - x1) * (r - y2), den)
                    l1 = Fraction((y2 - y0) * (x - x2) + (x0 - x2) * (r - y2), den)
                    l2 = 1 - l0 - l1
                    if l0 >= 0 and l1 >= 0 and l2 >= 0:
                        hit = float(l0) * zs[0] + float(l1) * zs[1] + float(l2) * zs[2]
                        break
                if hit is not None:
                    break
            if hit is None:
                uncovered += 1
            else:
                total += (z[r, col] - hit) ** 2
    return total, uncovered


def naive_periodic_delaunay_violations(vertices_rc, triangles, W):
    """Triangles of a cylinder mesh with a vertex (any copy) strictly inside their circumcircle."""
    v = np.asarray(vertices_rc, dtype=np.int64).tolist()
    bad = 0
    for a, b, c in np.asarray(triangles).tolist():
        (ya, xa), (yb, xb), (yc, xc) = v[a], v[b], v[c]
        xb = xa + (xb - xa + W // 2) % W - W // 2
        xc = xa + (xc - xa + W // 2) % W - W // 2
        if (xb - xa) * (yc - ya) - (yb - ya) * (xc - xa) < 0:
            xb, yb, xc, yc = xc, yc, xb, yb
        for y, x0 in v:
            for x in (x0 - W, x0, x0 + W):
                if (y, x) in ((ya, xa), (yb, xb), (yc, xc)):
                    continue
                m = [[xa - x, ya - y], [xb - x, yb - y], [xc - x, yc - y]]
                d = sum(
                    (p[0] ** 2 + p[1] ** 2) * (q[0] * s[1] - s[0] * q[1])
                    for p, q, s in ((m[0], m[1], m[2]), (m[1], m[2], m[0]), (m[2], m[0], m[1]))
                )
                if d > 0:
                    bad += 1
                    break
            else:
                continue
            break
    return bad


def naive_orient(a, b, p):
    """Twice the signed area, (x, y) = (col, row), in Python integers."""
    return (b[1] - a[1]) * (p[0] - a[0]) - (b[0] - a[0]) * (p[1] - a[1])


def hull_edges(tris):
    """Directed edges (u, v) that no other triangle has reversed."""
    edges = {(int(t[k]), int(t[(k + 1) % 3])) for t in tris for k in range(3)}
    return {e for e in edges if (e[1], e[0]) not in edges}


def naive_owned(surface, verts, tris, hull=None):
    """Per triangle: the grid points it owns, by the documented rule, tested point by point
    (``hull``: the mesh's hull edges when ``tris`` is only part of it)."""
    H, W = surface.shape
    hull = hull_edges(tris) if hull is None else hull
    vset = {(int(r), int(c)) for r, c in verts}
    owned = []
    for t in tris:
        P = [tuple(int(x) for x in verts[i]) for i in t]
        rows = range(min(p[0] for p in P), max(p[0] for p in P) + 1)
        cols = range(min(p[1] for p in P), max(p[1] for p in P) + 1)
        mine = []
        for r in rows:
            for c in cols:
                if (r, c) in vset and (r, c) in P:
                    continue
                ok = True
                for k in range(3):
                    a, b = P[k], P[(k + 1) % 3]
                    e = naive_orient(a, b, (r, c))
                    dy, dx = b[0] - a[0], b[1] - a[1]
                    inc = (int(t[k]), int(t[(k + 1) % 3])) in hull or dy < 0 or (dy == 0 and dx > 0)
                    if e < 0 or (e == 0 and not inc):
                        ok = False
                if ok:
                    mine.append((r, c))
        owned.append(mine)
    return owned


def naive_residual(surface, verts, tri, r, c):
    """z - barycentric interpolation at (r, c) on triangle ``tri``."""
    P = [verts[i] for i in tri]
    zv = [surface.z[p[0], p[1]] for p in P]
    area = naive_orient(P[0], P[1], P[2])
    w0 = naive_orient(P[1], P[2], (r, c)) / area
    w1 = naive_orient(P[2], P[0], (r, c)) / area
    w2 = naive_orient(P[0], P[1], (r, c)) / area
    return surface.z[r, c] - (w0 * zv[0] + w1 * zv[1] + w2 * zv[2])


def assert_delaunay(verts, tris):
    """Empty circumcircle: no vertex strictly inside any triangle's circumcircle (exact ints)."""
    v = np.asarray(verts, dtype=object)  # Python ints: no overflow, no round-off
    x, y = v[:, 1], v[:, 0]
    for t in tris:
        a, b, c = (int(i) for i in t)
        ax, ay, bx, by, cx, cy = x[a], y[a], x[b], y[b], x[c], y[c]
        assert (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) > 0, "triangle not counter-clockwise"
        adx, ady, bdx, bdy, cdx, cdy = ax - x, ay - y, bx - x, by - y, cx - x, cy - y
        det = (
            (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
            + (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy)
            + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady)
        )
        inside = np.flatnonzero(np.array([d > 0 for d in det]))
        assert len(inside) == 0, f"vertices {inside} inside the circumcircle of {t}"


def naive_weight(r, c):
    """The tie-breaking weight, in Python integers (the kernel's twin)."""
    m = (1 << 64) - 1
    h = (r * 0x9E3779B97F4A7C15 + c * 0xC2B2AE3D27D4EB4F) & m
    h ^= h >> 29
    h = (h * 0xBF58476D1CE4E5B9) & m
    h ^= h >> 32
    return h & 0xFFFFF


def assert_regular(verts, tris):
    """Canonical empty circle: for every triangle and every other vertex, the lifted
    determinant (exact, then its perturbation term) is never positive."""
    v = [(int(r), int(c)) for r, c in verts]
    w = [naive_weight(r, c) for r, c in v]
    for t in tris:
        a, b, c = (int(i) for i in t)
        (ay, ax), (by, bx), (cy, cx) = v[a], v[b], v[c]
        for d, (dy, dx) in enumerate(v):
            if d in (a, b, c):
                continue
            adx, ady, bdx, bdy, cdx, cdy = ax - dx, ay - dy, bx - dx, by - dy, cx - dx, cy - dy
            m0, m1, m2 = bdx * cdy - cdx * bdy, cdx * ady - adx * cdy, adx * bdy - bdx * ady
            det = (adx**2 + ady**2) * m0 + (bdx**2 + bdy**2) * m1 + (cdx**2 + cdy**2) * m2
            if det == 0:
                det = (w[a] - w[d]) * m0 + (w[b] - w[d]) * m1 + (w[c] - w[d]) * m2
            assert det <= 0, f"vertex {d} inside the (perturbed) circle of {t}"


def naive_hilbert(x, y, order=16):
    """xy2d of the Hilbert curve (Wikipedia's reference algorithm), Python integers."""
    d = 0
    s = 1 << (order - 1)
    while s > 0:
        rx = 1 if x & s else 0
        ry = 1 if y & s else 0
        d += s * s * ((3 * rx) ^ ry)
        if ry == 0:
            if rx == 1:
                x, y = s - 1 - x, s - 1 - y
            x, y = y, x
        s >>= 1
    return d


def naive_owned_sse(z, valid, v, tris, hull, vz):
    """Per-triangle SSE by the rule, point by point: a non-vertex point belongs to a triangle
    when it is strictly inside, on a hull edge of it, or when the point nudged by
    (1e-7, 1e-14) (x, y) lies strictly inside (a float nudge, not the kernel's exact cases)."""
    H, W = z.shape
    is_vertex = np.zeros((H, W), bool)
    is_vertex[v[:, 0], v[:, 1]] = True
    out = np.zeros(len(tris))
    for t, (a, b, c) in enumerate(tris):
        P = [(float(v[k, 1]), float(v[k, 0])) for k in (a, b, c)]
        Z = [vz[a], vz[b], vz[c]]
        det = (P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (P[1][1] - P[0][1])
        for y in range(H):
            for x in range(W):
                if is_vertex[y, x] or not valid[y, x]:
                    continue
                ok = True
                for e in range(3):
                    (xa, ya), (xb, yb) = P[(e + 1) % 3], P[(e + 2) % 3]
                    E = (xb - xa) * (y - ya) - (yb - ya) * (x - xa)
                    if hull[t, e]:
                        ok &= E >= 0
                    else:
                        En = (xb - xa) * (y + 1e-14 - ya) - (yb - ya) * (x + 1e-7 - xa)
                        ok &= E > 0 or (E == 0 and En > 0)
                if not ok:
                    continue
                l1 = (
                    (x - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (y - P[0][1])
                ) / det
                l2 = (
                    (P[1][0] - P[0][0]) * (y - P[0][1]) - (x - P[0][0]) * (P[1][1] - P[0][1])
                ) / det
                f = (1 - l1 - l2) * Z[0] + l1 * Z[1] + l2 * Z[2]
                out[t] += (z[y, x] - f) ** 2
    return out


def naive_design(z, valid, v, tris):
    """Dense design matrix, row by row: each valid point in the first triangle (closed) that
    contains it, barycentric weights from a 3x3 solve; a vertex's own point is a unit row."""
    H, W = z.shape
    rows, rhs = [], []
    vindex = {(int(r), int(c)): k for k, (r, c) in enumerate(v)}
    for y in range(H):
        for x in range(W):
            if not valid[y, x]:
                continue
            row = np.zeros(len(v))
            if (y, x) in vindex:
                row[vindex[(y, x)]] = 1.0
            else:
                for a, b, c in tris:
                    M = np.array(
                        [[v[a, 1], v[b, 1], v[c, 1]], [v[a, 0], v[b, 0], v[c, 0]], [1.0, 1.0, 1.0]]
                    )
                    w = np.linalg.solve(M, [x, y, 1.0])
                    if (w >= -1e-12).all():
                        row[[a, b, c]] = w
                        break
                else:
                    raise AssertionError(f"point {(y, x)} in no triangle")
            rows.append(row)
            rhs.append(z[y, x])
    return np.array(rows), np.array(rhs)


def naive_covered(shape, verts, tris):
    """(H, W) int: 1 at every grid point in some closed triangle (exact integer tests)."""
    H, W = shape
    out = np.zeros((H, W), dtype=np.int64)
    v = np.asarray(verts, dtype=np.int64)
    for t in tris:
        P = [tuple(int(x) for x in v[i]) for i in t]
        for r in range(min(p[0] for p in P), max(p[0] for p in P) + 1):
            for c in range(min(p[1] for p in P), max(p[1] for p in P) + 1):
                o = [naive_orient(P[k], P[(k + 1) % 3], (r, c)) for k in range(3)]
                if min(o) >= 0 or max(o) <= 0:
                    out[r, c] = 1
    return out


def naive_free_sse(z, valid, vertices_rc, triangles, vertices_z):
    """Eq. (1) of a mesh with real vertex positions, by the ownership rule of
    :mod:`surfopt.engine._model`, in exact rational arithmetic.

    Every valid grid point is tested against every triangle: a point at a boundary vertex (an
    end of a hull edge) is that vertex's own term; otherwise a triangle owns it when, for each
    edge a->b, ``E = (xb-xa)(py-ya) - (yb-ya)(px-xa) > 0``, or ``E == 0`` and the edge is on the
    hull, or ``E == 0`` and the point nudged by (eps, eps^2) is on the inner side. Exact
    fractions of the float coordinates, so no rounding decides ownership here.

    Returns
    -------
    sse : float
    owners : ndarray of shape (H, W), int64
        Triangles owning each grid point (boundary-vertex points count 1 apart).
    """
    from fractions import Fraction

    v = np.asarray(vertices_rc, dtype=np.float64).reshape(-1, 2)
    tris = [list(map(int, t)) for t in np.asarray(triangles).reshape(-1, 3)]
    X = [Fraction(float(c)) for c in v[:, 1]]
    Y = [Fraction(float(r)) for r in v[:, 0]]
    hz = np.asarray(vertices_z, dtype=np.float64)

    def area(a, b, c):
        return (X[b] - X[a]) * (Y[c] - Y[a]) - (X[c] - X[a]) * (Y[b] - Y[a])

    tris = [t if area(*t) > 0 else [t[0], t[2], t[1]] for t in tris]
    edges: dict = {}
    for t in tris:
        for e in range(3):
            key = frozenset((t[(e + 1) % 3], t[(e + 2) % 3]))
            edges[key] = edges.get(key, 0) + 1
    boundary = {}
    for key, count in edges.items():
        if count == 1:
            for w in key:
                boundary[(int(v[w, 0]), int(v[w, 1]))] = w

    def inside(a, b, px, py, hull):
        e = (X[b] - X[a]) * (py - Y[a]) - (Y[b] - Y[a]) * (px - X[a])
        if e != 0:
            return e > 0
        if hull:
            return True
        dy = Y[b] - Y[a]
        return dy < 0 if dy != 0 else X[b] > X[a]

    H, W = z.shape
    owners = np.zeros((H, W), dtype=np.int64)
    sse = 0.0
    for r in range(H):
        for c in range(W):
            if not valid[r, c]:
                continue
            if (r, c) in boundary:
                owners[r, c] += 1
                sse += (z[r, c] - hz[boundary[(r, c)]]) ** 2
                continue
            px, py = Fraction(c), Fraction(r)
            for a, b, cc in tris:
                hull = [edges[frozenset((b, cc))] == 1, edges[frozenset((cc, a))] == 1,
                        edges[frozenset((a, b))] == 1]  # fmt: skip
                if not (inside(b, cc, px, py, hull[0]) and inside(cc, a, px, py, hull[1])
                        and inside(a, b, px, py, hull[2])):  # fmt: skip
                    continue
                owners[r, c] += 1
                A = area(a, b, cc)
                wa = float(((X[cc] - X[b]) * (py - Y[b]) - (Y[cc] - Y[b]) * (px - X[b])) / A)
                wb = float(((X[a] - X[cc]) * (py - Y[cc]) - (Y[a] - Y[cc]) * (px - X[cc])) / A)
                wc = 1.0 - wa - wb
                sse += (z[r, c] - (wa * hz[a] + wb * hz[b] + wc * hz[cc])) ** 2
    return float(sse), owners


def naive_periodic_design(z, valid, vertices_rc, triangles):
    """Dense design matrix of the least-squares heights on a cylinder of W columns, point by point.

    Each valid grid point gets the barycentric weights (exact rationals) of the first periodic
    triangle that holds it (closed; the triangle in its minimal unwrap, tried at the shifts -W,
    0, +W); a vertex's own point is a unit row. The mesh is continuous, so which of the
    triangles sharing an edge is taken does not change the row. Returns (A, rhs).
    """
    from fractions import Fraction

    z = np.asarray(z, dtype=float)
    H, W = z.shape
    v = np.asarray(vertices_rc, dtype=np.int64)
    vindex = {(int(r), int(c)): k for k, (r, c) in enumerate(v.tolist())}
    placed = []
    for a, b, c in np.asarray(triangles).tolist():
        cols = [int(v[a, 1])]
        for k in (b, c):
            cols.append(cols[0] + (int(v[k, 1]) - cols[0] + W // 2) % W - W // 2)
        placed.append(((a, b, c), [int(v[a, 0]), int(v[b, 0]), int(v[c, 0])], cols))
    rows, rhs = [], []
    for r in range(H):
        for col in range(W):
            if not valid[r, col]:
                continue
            row = np.zeros(len(v))
            if (r, col) in vindex:
                row[vindex[(r, col)]] = 1.0
            else:
                hit = False
                for ids, (y0, y1, y2), (x0, x1, x2) in placed:
                    den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
                    if den == 0:
                        continue
                    for x in (col - W, col, col + W):
                        l0 = Fraction((y1 - y2) * (x - x2) + (x2 - x1) * (r - y2), den)
                        l1 = Fraction((y2 - y0) * (x - x2) + (x0 - x2) * (r - y2), den)
                        l2 = 1 - l0 - l1
                        if l0 >= 0 and l1 >= 0 and l2 >= 0:
                            row[list(ids)] = [float(l0), float(l1), float(l2)]
                            hit = True
                            break
                    if hit:
                        break
                if not hit:
                    raise AssertionError(f"point {(r, col)} in no triangle")
            rows.append(row)
            rhs.append(z[r, col])
    return np.array(rows), np.array(rhs)


def naive_periodic_cover(vertices_rc, triangles, W, H):
    """(H, W) int: how many periodic triangles hold each grid point strictly inside (any shift).

    A valid cylinder triangulation gives 0 or 1 everywhere (1 only off the edges)."""
    v = np.asarray(vertices_rc, dtype=np.int64)
    out = np.zeros((H, W), dtype=np.int64)
    for a, b, c in np.asarray(triangles).tolist():
        ys = [int(v[a, 0]), int(v[b, 0]), int(v[c, 0])]
        xs = [int(v[a, 1])]
        for k in (b, c):
            xs.append(xs[0] + (int(v[k, 1]) - xs[0] + W // 2) % W - W // 2)
        area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0])
        sgn = 1 if area > 0 else -1
        for r in range(H):
            for col in range(W):
                for x in (col - W, col, col + W):
                    e = [
                        sgn * ((xs[(k + 1) % 3] - xs[k]) * (r - ys[k])
                               - (ys[(k + 1) % 3] - ys[k]) * (x - xs[k]))
                        for k in range(3)
                    ]  # fmt: skip
                    if min(e) > 0:
                        out[r, col] += 1
    return out
