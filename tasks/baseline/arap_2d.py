"""arap_2d: the 2D baseline of the paper's comparison (§4.2): AnimatedDrawings-style skeleton-driven
as-rigid-as-possible deformation of the drawing itself.

The character mask is triangulated (tasks.baseline.triangulate) with a vertex at each joint of the
drawing's skeleton (joints.json from prepare). Each frame, those handles move to the retargeted
3D joints (retarget's animation.npz, posed by the same forward kinematics as retarget_solve)
projected by the front camera of `render` (orthographic, canvas `margin` × the drawing's side,
centred on the drawing), and libigl's 2D ARAP solves for the other vertices, warm-started from
the previous frame. The drawing is then warped onto the deformed mesh triangle by triangle
(piecewise affine, bilinear) on white, so its frames line up pixel for pixel with our front frames.
A 2D method has no other view: its "orbit" is its front frame.

Outputs: frames.json (tasks.common.frames index; layers: color only), {i:04d}_color.png (RGBA,
alpha = the deformed character), png/{i:04d}.png (over white), rest.png (RGBA, the rest pose at the
drawing's size, aligned with it), mesh.png (the rest mesh and handles over the drawing), arap.npz
(rest (N, 2) drawing pixels, faces (M, 3), handles (K,), handle_names (K,), targets (T, K, 2) and
verts (T, N, 2) frame pixels, flipped (T,) inverted-triangle count) and arap.json (sizes, residuals).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.baseline.triangulate import MaskMesh, flipped, triangulate_mask

if TYPE_CHECKING:
    import numpy as np

# AnimatedDrawings joint -> (rig bone, end) it sits on (tasks.motion.rig.bone_layout). "hip" is not a
# handle: AnimatedDrawings puts it on root, and the rig does not use it.
_LIMBS = (("shoulder", "Arm"), ("elbow", "ForeArm"), ("hand", "Hand"), ("hip", "UpLeg"), ("knee", "Leg"), ("foot", "Foot"))
BIPED_POINTS: dict[str, tuple[str, str]] = {
    "root": ("Hips", "head"), "torso": ("Spine2", "head"), "neck": ("Head", "head"),
    **{f"{s}_{j}": (f"{s.title()}{b}", "head") for s in ("right", "left") for j, b in _LIMBS},
}


class Arap2dParams(Params):
    """Mesh density and solver of the 2D ARAP baseline; margin and max_frames follow the front render."""

    spacing: float = Field(10.0, gt=1, le=128, description="interior vertex spacing, pixels of a 512-pixel drawing "
                           "(scaled with its side)")
    step: float = Field(5.0, gt=0.5, le=64, description="longest outline edge, pixels of a 512-pixel drawing")
    simplify: float = Field(1.0, ge=0, le=8, description="outline simplification tolerance (Douglas-Peucker), pixels")
    iterations: int = Field(100, ge=1, le=1000, description="ARAP local-global iterations per frame (30 leave a "
                            "fast 40-degree turn 1.7 px off rigid, 100 leave 0.07 px), count")
    layering: bool = Field(True, description="paint nearer body parts over farther ones, by the depth of the "
                           "retargeted 3D bone nearest each vertex (False: in mesh order), flag")
    margin: float = Field(1.25, ge=1, le=3, description="canvas side over the drawing's side, ratio (the render's)")
    max_frames: int | None = Field(None, ge=1, description="at most this many frames (the render's), frames")


def handle_points(rig: dict, joints: dict) -> tuple[list[str], list[tuple[int, str]]]:
    """Names of the joints that become handles and, per handle, (bone index, "head" | "tail") in the rig."""
    index = {b["name"]: i for i, b in enumerate(rig["bones"])}
    if rig.get("tree"):  # AnimatedDrawings' tree convention: bone j ends at joint j, the root bone starts at the root
        root = next(b["name"] for b in rig["bones"] if b["parent"] is None)
        points = {n: (n, "tail") for n in joints if n in index and n != root} | {root: (root, "head")}
    else:
        points = BIPED_POINTS
    names = [n for n in joints if n in points and points[n][0] in index]
    if len(names) < 2:
        raise InputError(f"arap_2d: only {len(names)} joints of joints.json are on the rig; expected the "
                         "skeleton the rig was built from")
    return names, [(index[points[n][0]], points[n][1]) for n in names]


def deform(mesh: MaskMesh, targets: np.ndarray, iterations: int) -> np.ndarray:
    """ARAP-deform the mesh so handle k sits at (T, K, 2) targets[:, k]; returns (T, N, 2) vertices.

    Handles the mesh lost (index -1) are left out. Each frame starts from the previous solution plus
    the handles' moves spread by harmonic weights: libigl's solver otherwise starts from a kink at
    every handle and needs hundreds of iterations to undo it (a pure translation stays 0.1 px off
    after 50)."""
    import igl
    import numpy as np

    use = mesh.handles >= 0
    b = mesh.handles[use]
    verts = np.ascontiguousarray(mesh.verts, np.float64)
    faces = np.ascontiguousarray(mesh.faces, np.int64)
    data = igl.ARAPData()
    data.max_iter = iterations
    igl.arap_precomputation(verts, faces, 2, b.astype(np.int32), data)
    weights = igl.harmonic(verts, faces, b.astype(np.int64), np.eye(len(b)), 1) if len(b) > 1 else np.ones((len(verts), 1))
    out, u = [], verts
    for bc in np.asarray(targets, np.float64):
        bc = np.ascontiguousarray(bc[use])
        u = igl.arap_solve(bc, data, np.ascontiguousarray(u + weights @ (bc - u[b])))
        out.append(u)
    return np.stack(out) if out else np.zeros((0,) + verts.shape)


def paint(drawing: np.ndarray, mask: np.ndarray, mesh: MaskMesh, verts: np.ndarray, depth: np.ndarray,
          size: int, offset: float) -> np.ndarray:
    """Warp the (R, R, 3) drawing from the rest mesh onto (N, 2) deformed `verts` (+ `offset` px) in a
    (size, size) canvas, nearest (N,) `depth` on top; returns (size, size, 4) uint8 RGBA."""
    import cv2
    import numpy as np

    from tasks.common.mesh_raster import rasterize

    screen = np.column_stack([np.asarray(verts, np.float64) + offset, depth])
    fid, _, bary = rasterize(screen, mesh.faces, size, size)
    hit = fid >= 0
    src = np.zeros((size, size, 2), np.float32)
    src[hit] = np.einsum("pk,pkd->pd", bary[hit], mesh.verts[mesh.faces[fid[hit]]])
    rgb = cv2.remap(drawing, src[..., 0], src[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    inside = cv2.remap(mask.astype(np.float32), src[..., 0], src[..., 1], cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    alpha = (hit & (inside >= 0.5)).astype(np.uint8) * 255
    return np.dstack([rgb * (alpha[..., None] > 0), alpha])


def vertex_depth(mesh: MaskMesh, seg: np.ndarray, heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """Depth (T, N) of each vertex: that of the posed 3D bone whose rest (B, 2, 2) 2D segment `seg` is
    nearest it, at the same fraction along the bone; heads, tails (T, B, 3) world (z towards the camera)."""
    import numpy as np

    a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
    rel = mesh.verts[:, None] - a[None]
    t = np.clip((rel * d[None]).sum(2) / np.maximum((d * d).sum(1), 1e-9)[None], 0, 1)  # (N, B)
    dist = np.linalg.norm(rel - t[..., None] * d[None], axis=2)
    b = dist.argmin(1)
    tb = t[np.arange(len(b)), b]
    return heads[:, b, 2] + tb[None] * (tails[:, b, 2] - heads[:, b, 2])


def _write_rgba(path: Path, rgba: np.ndarray) -> None:
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA), [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise OSError(f"cannot encode {path.name}")
    path.write_bytes(buf.tobytes())


@task(params=Arap2dParams, inputs=("prepared", "rig", "animation"),
      outputs=("frames.json", "arap.npz", "arap.json", "rest.png", "mesh.png"),
      libraries=("numpy", "libigl", "opencv-contrib-python-headless", "scipy", "scikit-image"))
def arap_2d(ctx: TaskContext, params: Arap2dParams, prepared: Path, rig: Path, animation: Path) -> None:
    """Deform the drawing with ARAP to the front-projected retargeted joints of every frame; write the frames."""
    import numpy as np

    from tasks.common.frames import canvas_side, write_index
    from tasks.common.mesh_io import world_to_pixel
    from tasks.common.npz import write_npz
    from tasks.common.raster import composite_over_white, read_prepared, write_png
    from tasks.motion.retarget_solve import pose_target

    drawing, mask = read_prepared(prepared)
    side = drawing.shape[0]
    doc_j = json.loads((Path(prepared) / "joints.json").read_text(encoding="utf-8"))
    rig_doc = json.loads((Path(rig) / "rig.json").read_text(encoding="utf-8"))
    names, points = handle_points(rig_doc, doc_j.get("joints") or {})
    rest = np.array([doc_j["joints"][n] for n in names], np.float64)
    k = side / 512
    mesh = triangulate_mask(mask, rest, params.spacing * k, params.step * k, params.simplify)
    with np.load(Path(animation) / "animation.npz") as z:
        world, hips, fps = z["world"], z["hips"], float(z["fps"])
    if params.max_frames:
        world, hips = world[: params.max_frames], hips[: params.max_frames]
    heads, tails = pose_target(rig_doc, world, hips)  # (T, B, 3) world
    ends = np.stack([heads, tails], 2)  # (T, B, 2, 3)
    posed = np.stack([ends[:, b, 0 if end == "head" else 1] for b, end in points], 1)  # (T, K, 3)
    targets = world_to_pixel(posed.reshape(-1, 3), side).reshape(len(posed), len(names), 2)
    size = canvas_side(side, params.margin)
    offset = (size - side) / 2  # the render's camera is centred on the drawing's centre
    verts = deform(mesh, targets, params.iterations)
    r0 = np.array([b["head"] for b in rig_doc["bones"]]), np.array([b["tail"] for b in rig_doc["bones"]])
    seg = np.stack([world_to_pixel(r0[0], side), world_to_pixel(r0[1], side)], 1)
    depth = vertex_depth(mesh, seg, heads, tails) if params.layering else np.zeros((len(verts), len(mesh.verts)))
    (ctx.out / "png").mkdir()
    flips = []
    for i in ctx.progress(range(len(verts)), label="frames"):
        rgba = paint(drawing, mask, mesh, verts[i], depth[i], size, offset)
        _write_rgba(ctx.out / f"{i:04d}_color.png", rgba)
        write_png(ctx.out / "png" / f"{i:04d}.png", composite_over_white(rgba[..., :3], rgba[..., 3]))
        flips.append(int(flipped(verts[i], mesh.faces).sum()))
    rest_rgba = paint(drawing, mask, mesh, mesh.verts, np.zeros(len(mesh.verts)), side, 0.0)
    _write_rgba(ctx.out / "rest.png", rest_rgba)
    write_png(ctx.out / "mesh.png", _mesh_picture(drawing, mesh))
    use = mesh.handles >= 0
    resid = np.linalg.norm(verts[:, mesh.handles[use]] - targets[:, use], axis=2) if len(verts) else np.zeros((0, 1))
    write_npz(ctx.out / "arap.npz", rest=mesh.verts, faces=mesh.faces, handles=mesh.handles,
              handle_names=np.array(names), targets=targets + offset, verts=verts + offset, flipped=np.array(flips))
    write_index(ctx.out, len(verts), size, fps, drawing_side=side, layers=["color"], method="arap_2d",
                camera={"azimuth": 0.0, "elevation": 0.0, "orbit": False})
    stats = {"vertices": len(mesh.verts), "triangles": len(mesh.faces), "handles": names,
             "handles_lost": [n for n, h in zip(names, mesh.handles) if h < 0],
             "handle_residual_px_max": round(float(resid.max()), 4) if resid.size else 0.0,
             "flipped_triangles_max": max(flips, default=0), "frames": len(verts), "size": size}
    (ctx.out / "arap.json").write_text(json.dumps(stats, indent=2) + "\n", encoding="utf-8")


def _mesh_picture(drawing: np.ndarray, mesh: MaskMesh) -> np.ndarray:
    """(R, R, 3) uint8: the rest mesh's edges (grey) and handles (red) over the lightened drawing."""
    import cv2
    import numpy as np

    img = (255 - (255 - drawing.astype(np.int32)) // 2).astype(np.uint8)
    s = 4  # sub-pixel bits of cv2's drawing functions
    pts = np.rint(mesh.verts * (1 << s)).astype(np.int32)
    cv2.polylines(img, list(pts[mesh.faces]), True, (110, 110, 110), 1, cv2.LINE_AA, s)
    for h in mesh.handles[mesh.handles >= 0]:
        cv2.circle(img, tuple(int(v) for v in pts[h]), 4 << s, (220, 30, 30), -1, cv2.LINE_AA, s)
    return img
