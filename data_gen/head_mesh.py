"""A closed, watertight, head-like mesh for testing full-turn cylindrical scans.

An ellipsoid (half-widths 75 x 110 x 90 mm, y up, the face looking towards +z) with a nose, a
chin, brows, two ears and a few seeded low-bumps, triangulated on a latitude-longitude grid with
one vertex at each pole. Every horizontal ray from the vertical axis through the origin meets it
once, so its cylindrical unwrap is a complete 360° range image.

    python data_gen/head_mesh.py -o head.ply --seed 0
"""

from __future__ import annotations

import argparse

import numpy as np
import trimesh

#: Ellipsoid half-widths (x, y, z) in millimetres.
HALF_WIDTHS = (75.0, 110.0, 90.0)


def _bump(lat, lon, lat0, lon0, width, height):
    dlon = np.angle(np.exp(1j * (lon - lon0)))  # wrap to [-π, π]
    return height * np.exp(-((lat - lat0) ** 2 + (dlon * np.cos(lat0)) ** 2) / (2 * width**2))


def radius_scale(lat, lon, rng):
    """Multiplier of the ellipsoid radius at latitude ``lat``, longitude ``lon`` (radians).

    Longitude 0 faces +z (the nose), +π/2 faces +x.
    """
    s = 1.0
    s = s + _bump(lat, lon, -0.05, 0.0, 0.10, 0.16)  # nose
    s = s + _bump(lat, lon, -0.55, 0.0, 0.22, 0.05)  # chin
    s = s + _bump(lat, lon, 0.22, 0.35, 0.10, 0.03) + _bump(lat, lon, 0.22, -0.35, 0.10, 0.03)
    s = (
        s
        + _bump(lat, lon, 0.0, np.pi / 2, 0.12, 0.07)
        + _bump(lat, lon, 0.0, -np.pi / 2, 0.12, 0.07)
    )
    for _ in range(8):  # seeded individuality
        lat0 = rng.uniform(-1.0, 1.0)
        lon0 = rng.uniform(-np.pi, np.pi)
        s = s + _bump(lat, lon, lat0, lon0, rng.uniform(0.2, 0.5), rng.uniform(-0.03, 0.03))
    return s


def head_mesh(rng=None, *, n_lat: int = 96, n_lon: int = 192) -> trimesh.Trimesh:
    """The head, centred at the origin, in millimetres.

    Parameters
    ----------
    rng : numpy.random.Generator, optional
        Seeds the bumps (``default_rng(0)`` when None).
    n_lat, n_lon : int
        Latitude rings (poles excluded) and vertices per ring.

    Returns
    -------
    trimesh.Trimesh
        Watertight, faces wound outwards; ``n_lat * n_lon + 2`` vertices.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    lat = np.linspace(np.pi / 2, -np.pi / 2, n_lat + 2)[1:-1]
    lon = -np.pi + np.arange(n_lon) * 2 * np.pi / n_lon
    LAT, LON = np.meshgrid(lat, lon, indexing="ij")
    all_lat = np.concatenate([[np.pi / 2], LAT.ravel(), [-np.pi / 2]])
    all_lon = np.concatenate([[0.0], LON.ravel(), [0.0]])
    d = np.c_[np.cos(all_lat) * np.sin(all_lon), np.sin(all_lat), np.cos(all_lat) * np.cos(all_lon)]
    a = np.asarray(HALF_WIDTHS)
    r_ellipsoid = 1.0 / np.sqrt(((d / a) ** 2).sum(axis=1))
    verts = d * (r_ellipsoid * radius_scale(all_lat, all_lon, rng))[:, None]
    idx = 1 + np.arange(n_lat * n_lon).reshape(n_lat, n_lon)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.c_[np.zeros(n_lon, int), nxt[0], idx[0]]]  # north cap
    for i in range(n_lat - 1):
        a0, a1, b0, b1 = idx[i], nxt[i], idx[i + 1], nxt[i + 1]
        faces += [np.c_[a0, a1, b1], np.c_[a0, b1, b0]]
    south = len(verts) - 1
    faces.append(np.c_[np.full(n_lon, south), idx[-1], nxt[-1]])
    mesh = trimesh.Trimesh(verts, np.concatenate(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="head.ply")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    mesh = head_mesh(np.random.default_rng(args.seed))
    mesh.export(args.output)
    print(f"{args.output}: {len(mesh.vertices)} vertices, watertight={mesh.is_watertight}")


if __name__ == "__main__":
    main()
