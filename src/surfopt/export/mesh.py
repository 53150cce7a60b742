"""Mesh encoders: trimesh mesh -> bytes of a mesh file, registered by extension.

Every writer is a pure function ``writer(mesh, *, ascii=False, name=None)``; it returns the
bytes of the file, or, for a format that needs companion files (a textured OBJ: ``.mtl`` and
the image), a dict ``{file name: bytes}`` whose names start from ``name`` (the mesh file's
name). Vertex order is kept by every writer, so vertex k is the report's ``vertices_rc[k]``.

Axes: glTF is written +Y up in metres (:mod:`surfopt.export.gltf`); PLY, OBJ and STL keep the
mesh's coordinates unless :func:`encode_mesh` is asked for another up axis.

Precision: PLY writes float32 coordinates when float32 keeps them to 1e-6 of the mesh's extent
and float64 (``property double``) otherwise; OBJ writes 12 significant digits; STL, glTF and
GLB are float32 formats and refuse coordinates float32 would round by more than that (subtract
a world offset first, ``--origin auto``).
"""

from __future__ import annotations

import io

import numpy as np

from ..exceptions import ParameterError
from .gltf import glb_bytes, gltf_bytes
from .orient import oriented

#: float32 is used while its rounding stays within this share of the bounding-box diagonal.
FLOAT32_TOLERANCE = 1e-6


def needs_float64(vertices: np.ndarray) -> bool:
    """True when float32 would move a coordinate by more than :data:`FLOAT32_TOLERANCE` of the
    vertices' bounding-box diagonal (large world coordinates such as UTM metres)."""
    v = np.asarray(vertices, dtype=np.float64)
    if not len(v):
        return False
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    err = float(np.abs(v.astype(np.float32).astype(np.float64) - v).max())
    return err > FLOAT32_TOLERANCE * max(diag, np.finfo(np.float32).tiny)


def _require_float32(mesh, fmt: str):
    if needs_float64(mesh.vertices):
        raise ParameterError(
            f"{fmt} stores float32 coordinates, which would round these world coordinates; "
            "subtract a world offset (--origin auto) or write PLY"
        )


def vertex_colors(mesh) -> np.ndarray | None:
    """(n, 3) uint8 colours of the vertices: the texture's pixel under each texture coordinate
    (nearest, no blending), or the mesh's vertex colours; None when the mesh has neither."""
    visual = mesh.visual
    if getattr(visual, "kind", None) == "texture" and visual.uv is not None:
        img = np.asarray(visual.material.image.convert("RGB"))
        H, W = img.shape[:2]
        uv = np.asarray(visual.uv, dtype=np.float64)
        col = np.clip(np.floor(uv[:, 0] * W), 0, W - 1).astype(np.int64)
        row = np.clip(np.floor((1.0 - uv[:, 1]) * H), 0, H - 1).astype(np.int64)
        return img[row, col]
    if getattr(visual, "kind", None) == "vertex":
        return np.asarray(visual.vertex_colors)[:, :3].astype(np.uint8)
    return None


def ply_bytes(mesh, *, ascii: bool = False, name=None) -> bytes:
    """PLY (binary little-endian by default) with vertex normals and, when the mesh has a
    texture or vertex colours, ``red green blue``; float64 coordinates when float32 would round
    them (:func:`needs_float64`).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    ascii : bool
    name : str, optional
        Unused (PLY is one file).
    """
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64) if len(verts) else verts
    colors = vertex_colors(mesh)
    ftype = "double" if needs_float64(verts) else "float"
    fields = [("x", ftype), ("y", ftype), ("z", ftype), ("nx", "float"), ("ny", "float")]
    fields.append(("nz", "float"))
    if colors is not None:
        fields += [("red", "uchar"), ("green", "uchar"), ("blue", "uchar")]
    np_type = {"double": "<f8", "float": "<f4", "uchar": "u1"}
    vdtype = np.dtype([(n, np_type[t]) for n, t in fields])
    vrec = np.empty(len(verts), dtype=vdtype)
    for i, key in enumerate("xyz"):
        vrec[key] = verts[:, i]
        vrec["n" + key] = normals[:, i]
    if colors is not None:
        for i, key in enumerate(("red", "green", "blue")):
            vrec[key] = colors[:, i]
    header = [
        "ply",
        f"format {'ascii' if ascii else 'binary_little_endian'} 1.0",
        "comment surfopt",
        f"element vertex {len(verts)}",
        *(f"property {t} {n}" for n, t in fields),
        f"element face {len(faces)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    head = ("\n".join(header) + "\n").encode("ascii")
    if not ascii:
        frec = np.empty(len(faces), dtype=[("k", "u1"), ("v", "<i4", (3,))])
        frec["k"] = 3
        frec["v"] = faces
        return head + vrec.tobytes() + frec.tobytes()
    buf = io.StringIO()
    vfmt = ["%.17g" if t == "double" else "%.9g" for _, t in fields[:3]] + ["%.7g"] * 3
    vfmt += ["%d"] * (3 if colors is not None else 0)
    cols = [vrec[n].astype(np.float64) for n, _ in fields]
    if len(verts):
        np.savetxt(buf, np.column_stack(cols), fmt=vfmt)
    if len(faces):
        np.savetxt(buf, np.c_[np.full(len(faces), 3), faces], fmt="%d")
    return head + buf.getvalue().encode("ascii")


def obj_bytes(mesh, *, ascii: bool = True, name=None):
    """Wavefront OBJ with vertex normals (``f a//a b//b c//c``); vertex order kept.

    A textured mesh also gets texture coordinates (``f a/a/a``), and, when ``name`` is given,
    a material file and the texture image beside it.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    ascii : bool
        Ignored: OBJ is text.
    name : str, optional
        The OBJ's file name (``terrain.obj``): companions are ``terrain.mtl`` and
        ``terrain.png``.

    Returns
    -------
    bytes, or dict of {str: bytes}
        A dict ``{name: obj, stem.mtl: material, stem.png: image}`` for a textured mesh with a
        name, the OBJ's bytes otherwise.
    """
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3) + 1
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64) if len(verts) else verts
    visual = mesh.visual
    textured = getattr(visual, "kind", None) == "texture" and visual.uv is not None
    stem = None if name is None else str(name).rsplit(".", 1)[0]
    buf = io.StringIO()
    buf.write("# surfopt\n")
    if textured and stem is not None:
        buf.write(f"mtllib {stem}.mtl\nusemtl surface\n")
    np.savetxt(buf, verts, fmt="v %.12g %.12g %.12g")
    if textured:
        np.savetxt(buf, np.asarray(visual.uv, dtype=np.float64), fmt="vt %.9g %.9g")
    np.savetxt(buf, normals, fmt="vn %.7g %.7g %.7g")
    if textured:
        f = np.repeat(faces, 3, axis=1)
        np.savetxt(buf, f, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    else:
        np.savetxt(buf, np.repeat(faces, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")
    text = buf.getvalue().encode("utf-8")
    if not (textured and stem is not None):
        return text
    png = io.BytesIO()
    visual.material.image.convert("RGB").save(png, format="PNG")
    mtl = f"newmtl surface\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {stem}.png\n"
    return {str(name): text, f"{stem}.mtl": mtl.encode("utf-8"), f"{stem}.png": png.getvalue()}


def stl_bytes(mesh, *, ascii: bool = False, name=None) -> bytes:
    """Binary STL (float32 facets, normals from the winding); ``ascii`` gives ASCII STL."""
    from trimesh.exchange.stl import export_stl, export_stl_ascii

    _require_float32(mesh, "STL")
    if ascii:
        return export_stl_ascii(mesh).encode("ascii")
    return export_stl(mesh)


def terrain_bytes(mesh, *, ascii: bool = False, name=None) -> bytes:
    """Cesium quantized-mesh 1.0 (``.terrain``) with the oct-encoded vertex normals extension.

    The mesh's vertices must be longitude, latitude (degrees, WGS 84) and height (metres), as
    :func:`surfopt.export.bundle.bundle` makes them from a georeferenced surface. The format
    quantizes u, v, h to 15 bits over the mesh's bounds, and its index coding needs the
    vertices in order of first use by the faces: the file's vertex j is the mesh's vertex
    :func:`terrain_order` ``[j]`` (vertices no face uses come last).
    """
    import quantized_mesh_encoder as qme

    v = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.uint32).reshape(-1, 3)
    if not len(faces):
        raise ParameterError("quantized-mesh needs at least one face")
    if not (np.abs(v[:, 0]).max() <= 180 and np.abs(v[:, 1]).max() <= 90):
        raise ParameterError(
            "quantized-mesh needs longitude/latitude vertices: convert a georeferenced input "
            "(one with a CRS)"
        )
    order = terrain_order(faces, len(v))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    positions = v[order].astype(np.float32)
    faces = rank[faces].astype(np.uint32)
    buf = io.BytesIO()
    ext = qme.VertexNormalsExtension(indices=faces, positions=positions)
    # u, v over the rectangle of the true tile the mesh lies in (bundle sets it), so that
    # Cesium places it where it is
    rect = mesh.metadata.get("terrain_rectangle")
    qme.encode(buf, positions, faces, bounds=None if rect is None else list(rect), extensions=[ext])
    return buf.getvalue()


def terrain_order(faces: np.ndarray, n: int) -> np.ndarray:
    """The vertex order of a quantized-mesh file: by first use in ``faces`` (high-water-mark
    index coding), then the unused vertices.

    Returns
    -------
    ndarray of shape (n,), int64
        ``order[j]`` is the mesh vertex stored as the file's vertex j.
    """
    flat = np.asarray(faces, dtype=np.int64).reshape(-1)
    uniq, first = np.unique(flat, return_index=True)
    used = uniq[np.argsort(first, kind="stable")]
    unused = np.setdiff1d(np.arange(n), used)
    return np.concatenate([used, unused]).astype(np.int64)


#: Extensions whose coordinates are float32 only.
FLOAT32_FORMATS = (".stl", ".glb", ".gltf")

#: extension -> writer(mesh, ascii=..., name=...) -> bytes or {file name: bytes}
MESH_WRITERS = {
    ".ply": ply_bytes,
    ".obj": obj_bytes,
    ".stl": stl_bytes,
    ".glb": glb_bytes,
    ".gltf": gltf_bytes,
    ".terrain": terrain_bytes,
}

#: Formats whose up axis ``--up`` chooses (glTF is +Y up by its specification; a terrain tile
#: lies on the globe).
UP_FORMATS = (".ply", ".obj", ".stl")


def encode_mesh(mesh, ext: str, *, ascii: bool = False, name=None, up: str = "z"):
    """The file of ``mesh`` in format ``ext`` (:data:`MESH_WRITERS`), turned so that ``up`` is
    its up axis for the formats that let the user choose (:data:`UP_FORMATS`).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    ext : str
        ``".ply"``, ``".glb"``, ...
    ascii : bool
    name : str, optional
        The file's name (companions of a textured OBJ are named after it).
    up : {"z", "y"}
        z keeps surfopt's coordinates; y turns Z-up meshes to Y-up
        (:func:`surfopt.export.orient.up_rotation`).

    Returns
    -------
    bytes, or dict of {str: bytes}
        As the writer returns.
    """
    if ext in UP_FORMATS:
        mesh = oriented(mesh, up)
    return MESH_WRITERS[ext](mesh, ascii=ascii, name=name)
