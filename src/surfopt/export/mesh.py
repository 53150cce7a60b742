"""Mesh encoders: trimesh mesh -> bytes of a PLY or OBJ file, vertex normals included."""

from __future__ import annotations


def ply_bytes(mesh, *, ascii: bool = False) -> bytes:
    """PLY (binary little-endian by default) with vertex normals; vertex order kept.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    ascii : bool
    """
    from trimesh.exchange.ply import export_ply

    return export_ply(mesh, encoding="ascii" if ascii else "binary", vertex_normal=True)


def obj_bytes(mesh, *, ascii: bool = True) -> bytes:
    """Wavefront OBJ with vertex normals (``f a//a b//b c//c``); vertex order kept.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    ascii : bool
        Ignored: OBJ is text.
    """
    from trimesh.exchange.obj import export_obj

    text = export_obj(
        mesh, include_normals=True, include_color=False, include_texture=False, header=None
    )
    return text.encode("utf-8")


#: extension -> encoder(mesh, ascii=...) -> bytes
MESH_WRITERS = {".ply": ply_bytes, ".obj": obj_bytes}
