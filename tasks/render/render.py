"""render: Workbench frames of the rigged character playing a retargeted motion (paper §3.4, §4.1).

Per frame (layout of tasks.common.frames): colour F, mask G_mask, positional hint G_pos, depth and the
edge map G_edge. Two renderers give the same images (a test holds them together): `engine = "raster"`
poses the mesh by linear blend skinning (tasks.motion.skinning) and z-buffers it on the CPU
(tasks.common.zbuffer), with no Blender in the loop; `"blender"` plays the action in Blender and
renders Workbench passes (tasks.blender.bpy_render), ~10x slower per frame (docs/speed.md). Edges are either Canny on the 8-bit depth (the paper; the authors' thresholds
50/150) or a thresholded Sobel gradient of the position map (what the authors switched to later):
`edges` selects. The camera is the front one, any fixed azimuth/elevation, or an orbit over the
clip; tasks.render.keyframe renders the rest pose with the same code.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.frames import canvas_side

if TYPE_CHECKING:
    import numpy as np

EDGE_METHODS = ("depth_canny", "pos_sobel")


class ImageParams(Params):
    """How a frame's images are made: the renderer and G_edge."""

    engine: str = Field("raster", pattern="^(raster|blender)$",
                        description="renderer: CPU skinning and z-buffer, or Blender's armature and Workbench "
                        "(the reference; same images to half-float precision)")
    edges: str = Field("pos_sobel", pattern="^(depth_canny|pos_sobel)$",
                       description="edge map: Canny on depth (paper) or Sobel on the position map")
    canny_low: float = Field(50.0, ge=0, le=255, description="Canny lower threshold, 8-bit depth levels")
    canny_high: float = Field(150.0, ge=0, le=255, description="Canny upper threshold, 8-bit depth levels")
    sobel_threshold: float = Field(0.02, gt=0, le=1, description="pos-map gradient above which a pixel is an edge, "
                                   "fraction of the image side per pixel")


class RenderParams(ImageParams):
    """Camera of a rendered clip."""

    azimuth: float = Field(0.0, ge=-360, le=360, description="camera rotation about the up axis from the front, degrees")
    elevation: float = Field(0.0, ge=-89, le=89, description="camera angle above the horizon, degrees")
    orbit: bool = Field(False, description="turn the camera a full circle of azimuth over the clip (the spin)")
    max_frames: int | None = Field(None, ge=1, description="render at most this many frames of the clip, frames")
    margin: float = Field(1.25, ge=1, le=3, description="canvas side over the drawing's side at the same pixel scale, "
                          "ratio (room for raised arms and jumps)")
    framing: str = Field("fit", pattern="^(fit|fixed)$",
                         description="fit: where the clip leaves the margin's canvas, grow it (same pixel scale) and "
                         "re-centre the camera, or follow the character past max_margin (tasks.render.framing); "
                         "fixed: always the drawing's centre and the margin's canvas")
    max_margin: float = Field(2.0, ge=1, le=8, description="largest canvas side the fit may grow to, ratio of the "
                              "drawing's side; a wider clip is followed instead")
    fit_pad: float = Field(0.03, ge=0, le=0.5, description="room kept around the character by the fit, fraction of "
                           "the drawing's side")
    preview_size: int = Field(256, ge=32, le=1024, description="side of the preview GIF, pixels")


def depth_edges(depth: np.ndarray, mask: np.ndarray, low: float, high: float) -> np.ndarray:
    """Canny edges of (S, S) depth (larger = nearer) normalised to 8 bits over the mask; (S, S) bool."""
    import cv2
    import numpy as np

    d = np.zeros(depth.shape, np.uint8)
    if mask.any():
        lo, hi = float(depth[mask].min()), float(depth[mask].max())
        d[mask] = np.clip(64 + 191 * (depth[mask] - lo) / max(hi - lo, 1e-6), 0, 255).astype(np.uint8)
    return cv2.Canny(d, low, high) > 0


def pos_edges(pos: np.ndarray, mask: np.ndarray, threshold: float) -> np.ndarray:
    """Thresholded Sobel gradient of the (S, S, 2) position map and the mask; (S, S) bool."""
    import cv2
    import numpy as np

    layers = np.dstack([pos, mask.astype(np.float32)]).astype(np.float32)
    g = np.zeros(mask.shape, np.float32)
    for c in range(3):
        gx = cv2.Sobel(layers[..., c], cv2.CV_32F, 1, 0, ksize=3) / 8
        gy = cv2.Sobel(layers[..., c], cv2.CV_32F, 0, 1, ksize=3) / 8
        g = np.maximum(g, np.hypot(gx, gy))
    edge = g > threshold
    return edge & cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def edge_map(raw: Any, params: ImageParams, depth: np.ndarray) -> np.ndarray:
    """G_edge of one render by the selected method; (S, S) bool."""
    if params.edges == "depth_canny":
        return depth_edges(depth, raw.mask, params.canny_low, params.canny_high)
    return pos_edges(raw.pos, raw.mask, params.sobel_threshold)


def load_character(rig: Path, mesh: Path) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray, Any]:
    """Read the rig and the coloured mesh: rig doc, (V, 3) verts, (M, 3) faces, (V, 3) uint8 colours, skin weights."""
    from tasks.common.mesh_io import read_ply
    from tasks.motion.rig_format import load_rig

    doc, idx, wt = load_rig(rig)
    verts, faces, colors = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    if len(idx) != len(verts):
        raise InputError(f"render: the rig weights {len(idx)} vertices but the mesh has {len(verts)}; "
                         "expected the rig built from this mesh")
    return doc, verts, faces, colors, (idx, wt)


def rest_attribute(verts: np.ndarray, side: int) -> np.ndarray:
    """The (V, 3) positional hint of each vertex: rest x / R, y / R, and z / R + 1/2 (so a surface point's front
    and back can be told apart)."""
    import numpy as np

    return np.column_stack([verts[:, :2] / side, verts[:, 2] / side + 0.5])


def build_scene(rig: Path, mesh: Path, animation: Path | None, margin: float = 1.0) -> tuple[Any, Any, Any, dict]:
    """Set up the rigged, coloured character (and its action) in Blender; return scene, armature, camera, rig doc."""
    import numpy as np

    from tasks.blender import bpy_render, bpy_scene

    doc, verts, faces, colors, (idx, wt) = load_character(rig, mesh)
    side = doc["side"]
    scene = bpy_scene.reset()
    ob = bpy_scene.add_mesh("character", verts, faces, {"color": colors / 255.0}, "color")
    arm = bpy_scene.add_armature("rig", doc["bones"])
    names = [b["name"] for b in doc["bones"]]
    bpy_scene.bind(ob, arm, names, idx, wt)
    if animation is not None:
        z = np.load(Path(animation) / "animation.npz")
        bpy_scene.set_action(arm, names, z["basis"], z["root_location"], float(z["fps"]))
    cam = bpy_render.setup(scene, ob, rest_attribute(verts, side), canvas_side(side, margin))
    return scene, arm, cam, doc


def to_frame(raw: Any, params: ImageParams, cam_dist: float, side: int) -> Any:
    """Turn a raw render into a tasks.common.frames.Frame (sRGB uint8 colour, depth larger = nearer)."""
    import numpy as np

    from tasks.common.frames import Frame

    depth = np.where(raw.mask, cam_dist + side - raw.distance, 0.0).astype(np.float32)
    color = np.rint(raw.color * 255).astype(np.uint8) * raw.mask[..., None]
    return Frame(color, raw.mask, raw.pos, edge_map(raw, params, depth), depth, raw.rest_z)


def depth_scale(side: int) -> float:
    """uint16 steps per pixel of depth: depth spans at most 3 sides (camera at 2 sides)."""
    return 65535.0 / (3.0 * side)


def clip_framing(posed: Callable[[int], np.ndarray], params: RenderParams, azimuths: np.ndarray, side: int,
                 fps: float) -> Any:
    """Frame the clip (tasks.render.framing) from `posed(i)`, the (V, 3) deformed vertices of frame i."""
    import numpy as np

    from tasks.render.framing import extents, fit_framing, fixed_framing, view_axes

    size0 = canvas_side(side, params.margin)
    if params.framing == "fixed":
        return fixed_framing(len(azimuths), side, size0)
    axes = np.stack([view_axes(float(a), params.elevation) for a in azimuths])
    ext = np.stack([extents(posed(i), ax) for i, ax in enumerate(axes)])
    return fit_framing(ext, axes, side, size0, params.max_margin, params.fit_pad * side, max(1, round(fps)))


def clip_views(fr: Any, azimuths: np.ndarray, params: RenderParams) -> list[tuple[float, float, tuple]]:
    """The (azimuth, elevation, look-at point) of each frame of a framed clip."""
    return [(float(a), params.elevation, tuple(c)) for a, c in zip(azimuths, fr.centres)]


def raster_frames(posed: Callable[[int], np.ndarray], faces: np.ndarray, colors: np.ndarray, rest: np.ndarray,
                  views: list[tuple[float, float, tuple]], size: int) -> Iterator[tuple[Any, float]]:
    """Z-buffer frame i of `posed` (V, 3) with (V, 3) uint8 colours and (V, 3) rest attributes from
    views[i] = (azimuth, elevation, centre), `size` pixels; yield (RawFrame, camera distance) in order."""
    import numpy as np

    from tasks.common.zbuffer import render_mesh
    from tasks.render.framing import view_axes

    rgb = np.asarray(colors, np.float64) / 255.0
    for i, (azimuth, elevation, centre) in enumerate(views):
        yield render_mesh(posed(i), faces, rgb, rest, view_axes(azimuth, elevation), np.asarray(centre), size)


def _raster_clip(params: RenderParams, rig: Path, mesh: Path, z: Any, azimuths: np.ndarray) -> tuple:
    """Frame and render the clip with CPU skinning and the z-buffer: (rig doc, framing, frames iterator)."""
    from tasks.motion.skinning import Skin, bone_transforms

    missing = [k for k in ("world", "hips") if k not in z.files]
    if missing:
        raise InputError(f"render: animation.npz has no {' or '.join(missing)}; expected retarget's output "
                         "(world rotations and hips per frame), or engine = \"blender\" for basis-only files")
    doc, verts, faces, colors, (idx, wt) = load_character(rig, mesh)
    skin, bones, world, hips = Skin(verts, idx, wt), doc["bones"], z["world"], z["hips"]

    def posed(i: int) -> np.ndarray:
        return skin.pose(bone_transforms(bones, world[i], hips[i]))

    side = doc["side"]
    fr = clip_framing(posed, params, azimuths, side, float(z["fps"]))
    return doc, fr, raster_frames(posed, faces, colors, rest_attribute(verts, side), clip_views(fr, azimuths, params),
                                  fr.size)


def _blender_clip(params: RenderParams, rig: Path, mesh: Path, animation: Path, fps: float, azimuths: np.ndarray
                  ) -> tuple:
    """Frame and render the clip in Blender (armature, Workbench): (rig doc, framing, frames iterator)."""
    from tasks.blender import bpy_render

    scene, _, cam, doc = build_scene(rig, mesh, animation, params.margin)
    ob, start = scene.objects["character"], scene.frame_start

    def posed(i: int) -> np.ndarray:
        scene.frame_set(start + i)
        return bpy_render.evaluated_vertices(ob)

    fr = clip_framing(posed, params, azimuths, doc["side"], fps)
    bpy_render.resize(scene, fr.size)
    frames = [start + i for i in range(len(azimuths))]
    return doc, fr, bpy_render.render_frames(scene, cam, frames, clip_views(fr, azimuths, params), fr.size)


@task(params=RenderParams, inputs=("mesh", "rig", "animation"), outputs=("frames.json", "preview.gif"),
      libraries=("numpy", "opencv-contrib-python-headless", "bpy", "openexr", "pillow", "numba"))
def render(ctx: TaskContext, params: RenderParams, mesh: Path, rig: Path, animation: Path) -> None:
    """Render every frame of the retargeted clip through the camera; write frames and a preview GIF."""
    import numpy as np

    from tasks.common.frames import on_white, write_frame, write_gif, write_index

    z = np.load(Path(animation) / "animation.npz")
    fps = float(z["fps"])
    count = len(z["basis"]) if not params.max_frames else min(len(z["basis"]), params.max_frames)
    azimuths = np.array([params.azimuth + (360.0 * i / count if params.orbit else 0.0) for i in range(count)])
    if params.engine == "raster":
        doc, fr, raws = _raster_clip(params, rig, mesh, z, azimuths)
    else:
        doc, fr, raws = _blender_clip(params, rig, mesh, animation, fps, azimuths)
    side = doc["side"]
    if fr.cut:
        ctx.warn(f"render: {fr.cut} frame(s) still reach the canvas border at max_margin {params.max_margin}")
    previews = []
    for i, (raw, dist) in enumerate(ctx.progress(raws, total=count, label="frames")):
        frame = to_frame(raw, params, dist, side)
        write_frame(ctx.out, i, frame, depth_scale(side))
        previews.append(on_white(frame))
    camera = {"azimuth": params.azimuth, "elevation": params.elevation, "orbit": params.orbit, "framing": fr.mode}
    if fr.mode != "fixed":
        camera["centres"] = np.round(fr.centres, 3).tolist()
    write_index(ctx.out, count, fr.size, fps, depth_scale=depth_scale(side), edges=params.edges, drawing_side=side,
                camera=camera)
    write_gif(ctx.out / "preview.gif", previews, fps, params.preview_size)
