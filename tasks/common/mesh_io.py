"""Read and write triangle meshes (PLY, GLB) and convert between pixels and the world frame.

The one world frame of every geometry stage (coarse_shape, cut, thin, colorize, and the rig and
render stages after them):

    x to the right, y up, z towards the front camera; one unit = one pixel of the prepared
    square image of side R (512 by default). The image covers [0, R] x [0, R]: pixel (column X,
    row Y) has its centre at x = X + 0.5, y = R - Y - 0.5. Joints in joints.json (pixel centres at
    integers) map the same way. z = 0 is the character's mid-plane.

The front camera is orthographic, looks down -z, spans [0, R] x [0, R] (ortho width R, centred at
(R/2, R/2)). Screen coordinates used by `rasterize` are (u, v, depth): u = column, v = row, both
with pixel centres at integers, depth larger = nearer the camera.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError

if TYPE_CHECKING:
    import numpy as np

_PLY_TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2", "ushort": "u2",
              "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def world_to_pixel(xy: np.ndarray, side: int) -> np.ndarray:
    """Map (N, 2+) world x, y to continuous (N, 2) pixel (column, row), pixel centres at integers."""
    import numpy as np

    xy = np.asarray(xy, np.float64)
    return np.stack([xy[:, 0] - 0.5, side - xy[:, 1] - 0.5], axis=1)


def pixel_to_world(cr: np.ndarray, side: int) -> np.ndarray:
    """Map (N, 2) pixel (column, row), centres at integers, to (N, 2) world x, y."""
    import numpy as np

    cr = np.asarray(cr, np.float64)
    return np.stack([cr[:, 0] + 0.5, side - cr[:, 1] - 0.5], axis=1)


def write_ply(path: Path, verts: np.ndarray, faces: np.ndarray, colors: np.ndarray | None = None,
              comment: str | None = None) -> None:
    """Write (N, 3) float vertices, (M, 3) int faces and optional (N, 3) uint8 sRGB colours as binary PLY,
    with an optional one-line header `comment`."""
    import numpy as np

    verts, faces = np.asarray(verts), np.asarray(faces)
    if len(verts) == 0 or len(faces) == 0:
        raise ValueError(f"refusing to write an empty mesh to {path}")  # an empty file would poison the cache
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    props = ["property float x", "property float y", "property float z"]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        props += ["property uchar red", "property uchar green", "property uchar blue"]
    vrec = np.empty(len(verts), dtype=fields)
    for i, a in enumerate("xyz"):
        vrec[a] = verts[:, i]
    if colors is not None:
        for i, a in enumerate(("red", "green", "blue")):
            vrec[a] = colors[:, i]
    frec = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    frec["n"] = 3
    frec["i"] = faces
    header = "\n".join(["ply", "format binary_little_endian 1.0", *([f"comment {comment}"] if comment else []),
                        f"element vertex {len(verts)}", *props,
                        f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"])
    Path(path).write_bytes(header.encode("ascii") + b"\n" + vrec.tobytes() + frec.tobytes())


def read_ply(path: Path, role: str = "mesh") -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a triangle PLY (binary LE or ASCII); returns (N, 3) float64, (M, 3) int64, (N, 3) uint8 or None."""
    import numpy as np

    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise InputError(f"{role}: cannot read {path} ({e.strerror or e}); expected a PLY mesh") from None
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise InputError(f"{role}: {path} is not a PLY file; expected a triangle mesh")
    head = data[:end].decode("ascii", "replace").splitlines()
    body = data[data.index(b"\n", end) + 1:]
    fmt = next((ln.split()[1] for ln in head if ln.startswith("format")), "")
    elems: list[tuple[str, int, list[tuple[str, ...]]]] = []
    for ln in head:
        w = ln.split()
        if w[:1] == ["element"]:
            if len(w) < 3 or not w[2].isdigit() or int(w[2]) > len(data):  # each element takes at least a byte
                raise InputError(f"{role}: {path} has a malformed PLY header line {ln[:40]!r}; expected a triangle mesh")
            elems.append((w[1], int(w[2]), []))
        elif w[:1] == ["property"] and elems:
            elems[-1][2].append(tuple(w[1:]))
    try:
        out = _ply_body(body, fmt, elems)
    except (ValueError, KeyError, IndexError) as e:
        raise InputError(f"{role}: {path} has a malformed PLY body ({e}); expected a triangle mesh") from None
    v, f = out.get("vertex"), out.get("face")
    if v is None or f is None or len(v) == 0 or len(f) == 0:
        raise InputError(f"{role}: {path} has no vertices or no faces; expected a triangle mesh")
    verts = np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64)
    colors = np.stack([v[c] for c in ("red", "green", "blue")], 1).astype(np.uint8) if "red" in v else None
    faces = np.asarray(f, np.int64)
    if faces.min() < 0 or faces.max() >= len(verts):
        raise InputError(f"{role}: {path} has face indices outside its {len(verts)} vertices")
    return verts, faces, colors


def _ply_body(body: bytes, fmt: str, elems: list) -> dict:
    """Parse PLY elements; vertices as {prop: (N,) array}, faces as (M, 3) triangles."""
    import numpy as np

    out: dict = {}
    if fmt == "ascii":
        rows = iter(body.decode("ascii").split("\n"))
    elif fmt != "binary_little_endian":
        raise ValueError(f"unsupported PLY format {fmt!r}")
    pos = 0
    for name, count, props in elems:
        if fmt == "ascii":
            lines = [next(rows, "").split() for _ in range(count)]
            if props and props[0][0] == "list":  # triangles only, as in the binary path: never dropped
                if any(not ln or int(ln[0]) != 3 or len(ln) != 4 for ln in lines):
                    raise ValueError("only triangle faces are supported")
                out[name] = np.array([[int(x) for x in ln[1:4]] for ln in lines], np.int64).reshape(-1, 3)
            else:
                arr = np.array(lines, np.float64).reshape(count, len(props))
                out[name] = {p[-1]: arr[:, i] for i, p in enumerate(props)}
            continue
        if props and props[0][0] == "list":  # assume triangles: count byte, three indices
            ct, it = _PLY_TYPES[props[0][1]], _PLY_TYPES[props[0][2]]
            dt = np.dtype([("n", "<" + ct), ("i", "<" + it, (3,))])
            rec = np.frombuffer(body, dt, count, pos)
            if (rec["n"] != 3).any():
                raise ValueError("only triangle faces are supported")
            out[name] = rec["i"].astype(np.int64)
            pos += dt.itemsize * count
        else:
            dt = np.dtype([(p[-1], "<" + _PLY_TYPES[p[0]]) for p in props])
            rec = np.frombuffer(body, dt, count, pos)
            out[name] = {p[-1]: rec[p[-1]] for p in props}
            pos += dt.itemsize * count
    return out


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """Convert (..., 3) uint8 sRGB to float32 linear in [0, 1] (glTF vertex colours are linear)."""
    import numpy as np

    c = np.asarray(c, np.float32) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def write_glb(path: Path, verts: np.ndarray, faces: np.ndarray, colors: np.ndarray, normals: np.ndarray) -> None:
    """Write a binary glTF 2.0 mesh: (N, 3) positions (pixels, our frame = glTF's y-up, +z front),
    (N, 3) unit normals, (N, 3) uint8 sRGB colours (stored linear as COLOR_0) and (M, 3) faces."""
    import numpy as np

    pos = np.ascontiguousarray(verts, np.float32)
    nrm = np.ascontiguousarray(normals, np.float32)
    col = np.ascontiguousarray(np.concatenate([srgb_to_linear(colors), np.ones((len(pos), 1), np.float32)], 1))
    idx = np.ascontiguousarray(faces, np.uint32).ravel()
    blobs = [pos.tobytes(), nrm.tobytes(), col.tobytes(), idx.tobytes()]  # every blob is a multiple of 4 bytes
    offsets = np.cumsum([0] + [len(b) for b in blobs])
    views = [{"buffer": 0, "byteOffset": int(offsets[i]), "byteLength": len(b),
              "target": 34963 if i == 3 else 34962} for i, b in enumerate(blobs)]
    acc = [
        {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3",
         "min": pos.min(0).tolist(), "max": pos.max(0).tolist()},
        {"bufferView": 1, "componentType": 5126, "count": len(pos), "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": len(pos), "type": "VEC4"},
        {"bufferView": 3, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
    ]
    doc = {
        "asset": {"version": "2.0", "generator": "spinup"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "name": "character"}],
        "materials": [{"name": "vertex_colour", "pbrMetallicRoughness": {
            "baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0, "roughnessFactor": 1.0}}],
        "meshes": [{"name": "character", "primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1, "COLOR_0": 2}, "indices": 3, "material": 0, "mode": 4}]}],
        "accessors": acc, "bufferViews": views, "buffers": [{"byteLength": int(offsets[-1])}],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    bin_ = b"".join(blobs)
    total = 12 + 8 + len(js) + 8 + len(bin_)
    out = struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js
    Path(path).write_bytes(out + struct.pack("<II", len(bin_), 0x004E4942) + bin_)


def read_glb(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a GLB written by `write_glb`; returns its JSON and {attribute: array} (incl. "indices")."""
    import numpy as np

    data = Path(path).read_bytes()
    magic, _, _ = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67:
        raise InputError(f"mesh: {path} is not a GLB file")
    jlen, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + jlen])
    blen, _ = struct.unpack_from("<II", data, 20 + jlen)
    bin_ = data[28 + jlen:28 + jlen + blen]
    prim = doc["meshes"][0]["primitives"][0]
    dtypes = {5126: np.float32, 5125: np.uint32}
    ncomp = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
    out = {}
    for name, ai in [*prim["attributes"].items(), ("indices", prim["indices"])]:
        a = doc["accessors"][ai]
        v = doc["bufferViews"][a["bufferView"]]
        arr = np.frombuffer(bin_, dtypes[a["componentType"]], a["count"] * ncomp[a["type"]], v["byteOffset"])
        out[name] = arr.reshape(a["count"], ncomp[a["type"]]) if ncomp[a["type"]] > 1 else arr
    return doc, out
