"""One quantized-mesh 1.0 tile as bytes, and back (Cesium's ``.terrain`` format).

Layout (little-endian), after github.com/CesiumGS/quantized-mesh: an 88-byte header (centre,
minimum / maximum height, bounding sphere, horizon occlusion point), the vertices as zig-zag
deltas of u, v and h (0..32767 across the tile's rectangle and height range), the triangles
high-water-mark coded, the west, south, east and north edge vertices, then the
``octvertexnormals`` extension (id 1, two bytes per vertex).

The tile's vertices are given on its sample grid (:mod:`surfopt.terrain.scheme`): column
``c`` is ``u = 151 c`` and row ``r`` (from the north) is ``v = 151 (CELLS - r)``, exactly.
Heights are quantized over a range shared by the whole tileset, so a vertex two neighbours
share gets the same (u, v, h) in both (with the edge's u or v at 0 in one and 32767 in the
other).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..export.tms import CELLS, UNITS_PER_CELL, WGS84_A, rectangle

WGS84_B = 6356752.314245179
EXT_OCT_NORMALS = 1
HEADER = struct.Struct("<3d2f4d3d")


@dataclass
class TileMesh:
    """A tile's mesh on its sample grid.

    Attributes
    ----------
    rows, cols : ndarray of shape (n,), int64
        Sample indices, rows from the north, in ``0 .. CELLS``.
    heights : ndarray of shape (n,), float64
        Metres (as in the DEM).
    faces : ndarray of shape (m, 3), int64
        Indices into the vertices.
    """

    rows: np.ndarray
    cols: np.ndarray
    heights: np.ndarray
    faces: np.ndarray


def quantize_heights(h, h_range) -> np.ndarray:
    """Quantized heights (0..32767) over ``h_range = (minimum, maximum)``."""
    lo, hi = h_range
    q = np.rint((np.asarray(h, dtype=np.float64) - lo) / (hi - lo) * 32767.0)
    return np.clip(q, 0, 32767).astype(np.int64)


def dequantize_heights(q, h_range) -> np.ndarray:
    """Heights as Cesium decodes them, ``lerp(minimum, maximum, q / 32767)``."""
    lo, hi = h_range
    return lo + (np.asarray(q, dtype=np.float64) / 32767.0) * (hi - lo)


def ecef(lon_deg, lat_deg, h) -> np.ndarray:
    """(n, 3) Earth-centred positions on WGS 84, metres."""
    lon, lat = np.radians(lon_deg), np.radians(lat_deg)
    e2 = 1.0 - (WGS84_B / WGS84_A) ** 2
    n = WGS84_A / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    cl = np.cos(lat)
    return np.c_[
        (n + h) * cl * np.cos(lon), (n + h) * cl * np.sin(lon), (n * (1 - e2) + h) * np.sin(lat)
    ]


def tile_positions(level, x, y, u, v, h) -> np.ndarray:
    """ECEF positions of quantized (u, v) with heights ``h`` in TMS tile ``level/x/y``."""
    w, s, e, n = rectangle(level, x, y)
    lon = w + (np.asarray(u) / 32767.0) * (e - w)
    lat = s + (np.asarray(v) / 32767.0) * (n - s)
    return ecef(lon, lat, np.asarray(h, dtype=np.float64))


def _occlusion_point(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Cesium's horizon culling point (``EllipsoidalOccluder.computeHorizonCullingPoint``):
    along the direction of ``centre``, in the ellipsoid-scaled space."""
    radii = np.array([WGS84_A, WGS84_A, WGS84_B])
    p = points / radii
    d = centre / radii
    d = d / np.linalg.norm(d)
    mag2 = np.maximum((p * p).sum(axis=1), 1.0)
    mag = np.sqrt(mag2)
    unit = p / mag[:, None]
    cos_a = unit @ d
    sin_a = np.linalg.norm(np.cross(unit, d), axis=1)
    cos_b = 1.0 / mag
    sin_b = np.sqrt(mag2 - 1.0) * cos_b
    denom = cos_a * cos_b - sin_a * sin_b
    m = np.where(denom > 0, 1.0 / np.maximum(denom, 1e-300), np.inf).max(initial=1.0)
    if not np.isfinite(m):  # some point is beyond the horizon of any point on this ray
        m = 1.0
    return d * m * radii


def _oct_encode(n: np.ndarray) -> np.ndarray:
    """Cesium's ``AttributeCompression.octEncode`` (range 255) of unit vectors (k, 3)."""
    p = n[:, :2] / np.abs(n).sum(axis=1, keepdims=True)
    neg = n[:, 2] < 0
    sx, sy = np.where(p[:, 0] < 0, -1.0, 1.0), np.where(p[:, 1] < 0, -1.0, 1.0)
    x = np.where(neg, (1 - np.abs(p[:, 1])) * sx, p[:, 0])
    y = np.where(neg, (1 - np.abs(p[:, 0])) * sy, p[:, 1])
    out = np.rint((np.clip(np.c_[x, y], -1, 1) * 0.5 + 0.5) * 255.0)
    return out.astype(np.uint8)


def _vertex_normals(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (k, 3); the ellipsoid's up where no face is."""
    acc = np.zeros_like(pos)
    if len(faces):
        a, b, c = pos[faces[:, 0]], pos[faces[:, 1]], pos[faces[:, 2]]
        fn = np.cross(b - a, c - a)  # length = 2 area: weights by area
        for k in range(3):
            np.add.at(acc, faces[:, k], fn)
    up = pos / np.array([WGS84_A, WGS84_A, WGS84_B]) ** 2
    norm = np.linalg.norm(acc, axis=1)
    acc = np.where(norm[:, None] > 0, acc, up)
    return acc / np.linalg.norm(acc, axis=1, keepdims=True)


def _zigzag_deltas(a: np.ndarray) -> np.ndarray:
    d = np.diff(np.r_[0, a.astype(np.int64)])
    return ((d << 1) ^ (d >> 63)).astype(np.uint16)


def encode_tile(level: int, x: int, y: int, mesh: TileMesh, h_range) -> bytes:
    """The ``.terrain`` bytes of TMS tile ``level/x/y``.

    Parameters
    ----------
    level, x, y : int
        The tile (y from the south).
    mesh : TileMesh
        Faces are wound counter-clockwise seen from above here, whatever their order.
    h_range : (float, float)
        The tileset's (minimum, maximum) height: the header's heights and the quantization.

    Returns
    -------
    bytes
        Vertices are stored by first use in the faces (the index coding needs it), then the
        vertices no face uses (edge vertices a neighbour's faces use).
    """
    rows = np.asarray(mesh.rows, dtype=np.int64)
    cols = np.asarray(mesh.cols, dtype=np.int64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    n = len(rows)
    u_all = cols * UNITS_PER_CELL
    v_all = (CELLS - rows) * UNITS_PER_CELL
    if len(faces):  # counter-clockwise in (u, v): east x north points up
        e1 = np.c_[u_all[faces[:, 1]] - u_all[faces[:, 0]], v_all[faces[:, 1]] - v_all[faces[:, 0]]]
        e2 = np.c_[u_all[faces[:, 2]] - u_all[faces[:, 0]], v_all[faces[:, 2]] - v_all[faces[:, 0]]]
        cw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
        faces[cw] = faces[cw][:, [0, 2, 1]]
    flat = faces.reshape(-1)
    uniq, first = np.unique(flat, return_index=True)
    order = np.r_[uniq[np.argsort(first, kind="stable")], np.setdiff1d(np.arange(n), uniq)]
    order = order.astype(np.int64)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    u, v = u_all[order], v_all[order]
    hq = quantize_heights(np.asarray(mesh.heights, dtype=np.float64)[order], h_range)
    h = dequantize_heights(hq, h_range)
    faces = rank[faces]

    pos = tile_positions(level, x, y, u, v, h)
    if n:
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        centre = (lo + hi) / 2
        radius = float(np.linalg.norm(pos - centre, axis=1).max())
        occ = _occlusion_point(pos, centre)
    else:  # an empty tile: the centre of its rectangle on the ellipsoid
        w, s, e, nn = rectangle(level, x, y)
        centre = ecef([(w + e) / 2], [(s + nn) / 2], [0.0])[0]
        radius, occ = 0.0, centre.copy()
    out = bytearray(
        HEADER.pack(*centre, float(h_range[0]), float(h_range[1]), *centre, radius, *occ)
    )
    out += struct.pack("<I", n)
    for comp in (u, v, hq):
        out += _zigzag_deltas(comp).tobytes()
    wide = n > 65536
    itype = np.uint32 if wide else np.uint16
    if len(out) % itype().itemsize:
        out += b"\0" * (itype().itemsize - len(out) % itype().itemsize)
    out += struct.pack("<I", len(faces))
    out += _high_water_mark(faces.reshape(-1)).astype(itype).tobytes()
    # Edge vertices in the order Cesium sorts them to: west and east south to north, south and
    # north west to east.
    for on_edge, key in ((u == 0, v), (v == 0, u), (u == 32767, v), (v == 32767, u)):
        idx = np.flatnonzero(on_edge)
        idx = idx[np.argsort(key[idx], kind="stable")]
        out += struct.pack("<I", len(idx)) + idx.astype(itype).tobytes()
    normals = _oct_encode(_vertex_normals(pos, faces)) if n else np.zeros((0, 2), np.uint8)
    out += struct.pack("<BI", EXT_OCT_NORMALS, 2 * n) + normals.tobytes()
    return bytes(out)


def _high_water_mark(indices: np.ndarray) -> np.ndarray:
    """``highest - index`` coding: each code is how far below the next new index it is."""
    idx = np.asarray(indices, dtype=np.int64)
    if not len(idx):
        return idx
    highest = np.maximum.accumulate(np.r_[0, idx[:-1] + 1])
    codes = highest - idx
    if codes.min() < 0:
        raise ValueError("vertices must be in order of first use")
    return codes


@dataclass
class DecodedTile:
    """A ``.terrain`` tile read back (:func:`decode_tile`)."""

    centre: np.ndarray
    min_height: float
    max_height: float
    sphere: tuple
    occlusion: np.ndarray
    u: np.ndarray
    v: np.ndarray
    hq: np.ndarray
    faces: np.ndarray
    edges: dict  # "west", "south", "east", "north" -> vertex indices as stored
    normals: np.ndarray | None

    @property
    def heights(self) -> np.ndarray:
        return dequantize_heights(self.hq, (self.min_height, self.max_height))


def decode_tile(data: bytes) -> DecodedTile:
    """Read a ``.terrain`` tile (gzip or not): the inverse of :func:`encode_tile`."""
    if data[:2] == b"\x1f\x8b":
        import gzip

        data = gzip.decompress(data)
    head = HEADER.unpack_from(data, 0)
    pos = HEADER.size
    (n,) = struct.unpack_from("<I", data, pos)
    pos += 4
    comps = []
    for _ in range(3):
        zz = np.frombuffer(data, dtype=np.uint16, count=n, offset=pos).astype(np.int64)
        pos += 2 * n
        comps.append(np.cumsum((zz >> 1) ^ -(zz & 1)))
    wide = n > 65536
    itype, size = (np.uint32, 4) if wide else (np.uint16, 2)
    if pos % size:
        pos += size - pos % size
    (m,) = struct.unpack_from("<I", data, pos)
    pos += 4
    codes = np.frombuffer(data, dtype=itype, count=3 * m, offset=pos).astype(np.int64)
    pos += size * 3 * m
    # the highest index so far + 1 before code k is the number of zero codes before it
    idx = np.r_[0, np.cumsum(codes == 0)[:-1]].astype(np.int64) - codes if m else codes
    edges = {}
    for name in ("west", "south", "east", "north"):
        (k,) = struct.unpack_from("<I", data, pos)
        pos += 4
        edges[name] = np.frombuffer(data, dtype=itype, count=k, offset=pos).astype(np.int64)
        pos += size * k
    normals = None
    while pos < len(data):
        ext_id, length = struct.unpack_from("<BI", data, pos)
        pos += 5
        if ext_id == EXT_OCT_NORMALS:
            normals = np.frombuffer(data, dtype=np.uint8, count=length, offset=pos).reshape(-1, 2)
        pos += length
    return DecodedTile(
        np.array(head[0:3]),
        head[3],
        head[4],
        (np.array(head[5:8]), head[8]),
        np.array(head[9:12]),
        comps[0],
        comps[1],
        comps[2],
        idx.reshape(-1, 3),
        edges,
        normals,
    )
