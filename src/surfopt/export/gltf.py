"""glTF 2.0 by its specification: +Y up, right-handed, metres, an honest material.

The writer is our own (not trimesh's) so that the three things viewers get wrong otherwise are
decided here: positions are turned to +Y up (:func:`surfopt.export.orient.oriented`; a height
field then lies flat, north towards -Z), scaled to metres when the units are known
(``metres_per_unit``), and the material is a non-metallic, fully rough PBR material, white
under a texture or vertex colours (the image is the colour) and a neutral grey without. Vertex
k of the file is still vertex k of the mesh, so ``vertices_rc[k]`` of the report.
"""

from __future__ import annotations

import base64
import io
import json
import struct

import numpy as np

from .orient import oriented

#: glTF's numeric codes.
_FLOAT, _UINT32 = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071
#: The base colour of a mesh without colours: a neutral mid grey (linear).
GREY = [0.5, 0.5, 0.5, 1.0]


def _texture_png(mesh) -> bytes | None:
    """PNG bytes of a textured mesh's image (None when it has no texture coordinates)."""
    visual = mesh.visual
    if getattr(visual, "kind", None) != "texture" or visual.uv is None:
        return None
    material = visual.material
    image = getattr(material, "image", None) or getattr(material, "baseColorTexture", None)
    if image is None:
        return None
    buf = io.BytesIO()
    image.convert("RGB").save(buf, format="PNG")
    return buf.getvalue()


def _linear(srgb: np.ndarray) -> np.ndarray:
    """sRGB bytes -> linear floats in [0, 1] (glTF's ``COLOR_0`` is linear)."""
    c = np.asarray(srgb, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _unit_normals(mesh, n: int) -> np.ndarray:
    """(n, 3) float32 unit normals; a vertex no face uses gets +Y (the validator wants unit
    length everywhere)."""
    nrm = np.array(mesh.vertex_normals, dtype=np.float64).reshape(n, 3)
    length = np.linalg.norm(nrm, axis=1)
    bad = ~(np.isfinite(length) & (length > 1e-12))
    nrm[bad] = (0.0, 1.0, 0.0)
    length[bad] = 1.0
    return (nrm / length[:, None]).astype(np.float32)


def gltf_document(mesh, *, name: str = "surface") -> tuple[dict, bytes]:
    """The glTF JSON and its one binary buffer for ``mesh``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        In any frame of :mod:`surfopt.export.orient` (none named: Z-up).
    name : str
        The node's and mesh's name.

    Returns
    -------
    document : dict
        glTF 2.0 JSON; ``buffers[0]`` has its ``byteLength`` and no ``uri`` yet.
    buffer : bytes
        Positions (n, 3) float32, normals (n, 3) float32, then texture coordinates (n, 2) or
        linear vertex colours (n, 3) float32, indices (m, 3) uint32 and the PNG texture, each
        starting at a multiple of 4 bytes.
    """
    from .mesh import vertex_colors

    m = oriented(mesh, "y")
    scale = float(m.metadata.get("metres_per_unit") or 1.0)
    verts = np.asarray(m.vertices, dtype=np.float64)
    n = len(verts)
    faces = np.asarray(m.faces, dtype=np.int64).reshape(-1, 3)
    if n == 0:
        from ..exceptions import ParameterError

        raise ParameterError("glTF: the mesh has no vertices")
    pos = (verts * scale).astype(np.float32)
    png = _texture_png(m)
    attrs = {"POSITION": pos, "NORMAL": _unit_normals(m, n)}
    colors = None if png is not None else vertex_colors(m)
    if png is not None:
        uv = np.asarray(m.visual.uv, dtype=np.float64).reshape(n, 2)
        # glTF's v runs down the image (OBJ's and trimesh's up)
        attrs["TEXCOORD_0"] = np.c_[uv[:, 0], 1.0 - uv[:, 1]].astype(np.float32)
    elif colors is not None:
        attrs["COLOR_0"] = _linear(colors).astype(np.float32)

    chunks: list[bytes] = []
    views: list[dict] = []

    def add_view(data: bytes, target=None) -> int:
        offset = sum(len(c) for c in chunks)
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        views.append(view)
        chunks.append(data + b"\0" * (-len(data) % 4))
        return len(views) - 1

    accessors: list[dict] = []
    attributes = {}
    for key, arr in attrs.items():
        acc = {
            "bufferView": add_view(arr.tobytes(), _ARRAY_BUFFER),
            "componentType": _FLOAT,
            "count": n,
            "type": f"VEC{arr.shape[1]}",
        }
        if key == "POSITION":  # required; exact, as the float32 values are
            acc["min"] = [float(x) for x in pos.min(axis=0)]
            acc["max"] = [float(x) for x in pos.max(axis=0)]
        attributes[key] = len(accessors)
        accessors.append(acc)
    solid = bool(m.metadata.get("solid"))
    pbr = {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0}
    pbr["roughnessFactor"] = 1.0
    if png is None and colors is None:
        pbr["baseColorFactor"] = list(GREY)
    # an open surface is seen from below too; a closed solid's back faces never show
    material = {"name": "surface", "pbrMetallicRoughness": pbr, "doubleSided": not solid}
    primitive = {"attributes": attributes, "material": 0, "mode": 4}
    if len(faces):
        primitive["indices"] = len(accessors)
        idx = faces.astype(np.uint32)
        accessors.append(
            {
                "bufferView": add_view(idx.tobytes(), _ELEMENT_ARRAY_BUFFER),
                "componentType": _UINT32,
                "count": int(idx.size),
                "type": "SCALAR",
            }
        )
    else:
        primitive["mode"] = 0  # points: a mesh without faces
    doc = {
        "asset": {"version": "2.0", "generator": "surfopt"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [{"name": name, "primitives": [primitive]}],
        "materials": [material],
        "accessors": accessors,
        "bufferViews": views,
    }
    if png is not None:
        pbr["baseColorTexture"] = {"index": 0}
        doc["images"] = [{"bufferView": add_view(png), "mimeType": "image/png"}]
        doc["samplers"] = [
            {
                "magFilter": _LINEAR,
                "minFilter": _LINEAR_MIPMAP_LINEAR,
                "wrapS": _CLAMP_TO_EDGE,
                "wrapT": _CLAMP_TO_EDGE,
            }
        ]
        doc["textures"] = [{"sampler": 0, "source": 0}]
    buffer = b"".join(chunks)
    doc["buffers"] = [{"byteLength": len(buffer)}]
    return doc, buffer


def _json(doc: dict) -> bytes:
    return json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")


def glb_bytes(mesh, *, ascii: bool = False, name=None) -> bytes:
    """Binary glTF 2.0 (GLB): +Y up, metres when known, normals, and the texture embedded when
    the mesh has one (:func:`gltf_document`).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    ascii, name : optional
        Unused (GLB is one binary file).
    """
    from .mesh import _require_float32

    _require_float32(mesh, "glTF")
    doc, buffer = gltf_document(mesh)
    text = _json(doc)
    text += b" " * (-len(text) % 4)  # the JSON chunk is padded with spaces, the binary with 0
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    body += struct.pack("<II", len(buffer), 0x004E4942) + buffer
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def gltf_bytes(mesh, *, ascii: bool = False, name=None) -> bytes:
    """glTF 2.0 JSON with its buffer (and texture) embedded as a data URI: one file."""
    from .mesh import _require_float32

    _require_float32(mesh, "glTF")
    doc, buffer = gltf_document(mesh)
    uri = "data:application/octet-stream;base64," + base64.b64encode(buffer).decode("ascii")
    doc["buffers"][0]["uri"] = uri
    return _json(doc)
