"""The Blender boundary, render half: Workbench (flat, unlit vertex colours) with an orthographic camera.

One render call per frame writes a multilayer EXR with two view layers: "F" sees the character
with its colour attribute (plus the Z pass), "P" sees a twin carrying the positional hint (the
rest-pose x / R, y / R of each vertex). EXR keeps the attribute values as they are (no view
transform, half-float), so colours come back as stored and the mask is the alpha.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from tasks.common.zbuffer import RawFrame


def setup(scene: Any, colour_ob: Any, pos_attribute: np.ndarray, size: int) -> Any:
    """Configure Workbench, the two view layers and the pos twin of `colour_ob`; return the camera.

    `pos_attribute` (V, 2) or (V, 3): the rest-pose values the twin shows (x / R, y / R[, z / R + 1/2])."""
    import bpy
    import numpy as np

    twin = colour_ob.copy()
    twin.data = colour_ob.data.copy()
    twin.name = "pos_twin"
    me = twin.data
    attr = me.color_attributes.new("pos", "FLOAT_COLOR", "POINT")
    rgb = np.zeros((len(me.vertices), 3), np.float32)
    rgb[:, :np.shape(pos_attribute)[1]] = pos_attribute
    rgba = np.concatenate([rgb, np.ones((len(me.vertices), 1), np.float32)], 1)
    attr.data.foreach_set("color", rgba.ravel())
    me.color_attributes.active_color = attr
    me.color_attributes.render_color_index = me.color_attributes.active_color_index
    for name, ob in (("CF", colour_ob), ("CP", twin)):
        coll = bpy.data.collections.new(name)
        scene.collection.children.link(coll)
        for c in ob.users_collection:
            c.objects.unlink(ob)
        coll.objects.link(ob)
    scene.render.engine = "BLENDER_WORKBENCH"
    sh = scene.display.shading
    sh.light, sh.color_type = "FLAT", "VERTEX"
    sh.show_specular_highlight = sh.show_object_outline = sh.show_cavity = sh.show_shadows = False
    scene.display.render_aa = "OFF"  # data passes: no blending of pos values with the background
    scene.view_settings.view_transform = "Raw"
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    f = scene.view_layers[0]
    f.name, f.use_pass_z = "F", True
    p = scene.view_layers.new("P")
    f.layer_collection.children["CP"].exclude = True
    p.layer_collection.children["CF"].exclude = True
    im = scene.render.image_settings
    im.media_type, im.file_format = "MULTI_LAYER_IMAGE", "OPEN_EXR_MULTILAYER"
    im.color_depth, im.exr_codec = "16", "NONE"
    cam = bpy.data.cameras.new("camera")
    cam.type = "ORTHO"
    cam_ob = bpy.data.objects.new("camera", cam)
    scene.collection.objects.link(cam_ob)
    scene.camera = cam_ob
    return cam_ob


def place_camera(cam_ob: Any, side: float, azimuth: float, elevation: float, centre: tuple[float, float, float]
                 ) -> float:
    """Aim the orthographic camera at `centre` from azimuth/elevation (degrees; 0, 0 = front, looking
    down -z), framing `side` pixels; return its distance to the centre."""
    from mathutils import Matrix, Vector

    a, e = math.radians(azimuth), math.radians(elevation)
    direction = Vector((math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)))
    dist = 2.0 * side
    cam_ob.location = Vector(centre) + dist * direction
    cam_ob.rotation_mode = "QUATERNION"
    right = Vector((0.0, 1.0, 0.0)).cross(direction).normalized()
    cam_ob.rotation_quaternion = Matrix((right, direction.cross(right), direction)).transposed().to_quaternion()
    cam_ob.data.ortho_scale = side
    cam_ob.data.clip_start, cam_ob.data.clip_end = 0.1 * side, 4.0 * side
    return dist


def resize(scene: Any, size: int) -> None:
    """Set the square canvas side, pixels."""
    scene.render.resolution_x = scene.render.resolution_y = int(size)


def evaluated_vertices(ob: Any) -> np.ndarray:
    """Return the (V, 3) world positions of `ob`'s vertices as deformed at the current frame."""
    import bpy
    import numpy as np

    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.data
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    m = np.array(ev.matrix_world, np.float64)
    return co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]


def render(scene: Any) -> RawFrame:
    """Render the current frame of the scene and read its layers back."""
    import bpy

    from tasks.blender.bpy_scene import quiet

    with tempfile.TemporaryDirectory(prefix="spinup-render-") as tmp:
        path = Path(tmp) / "frame.exr"
        scene.render.filepath = str(path)
        with quiet():
            bpy.ops.render.render(write_still=True)
        return read_exr(path)


def render_frames(scene: Any, cam_ob: Any, frames: list[int], views: list[tuple[float, float, tuple]], size: int,
                  chunk: int = 16) -> Iterator[tuple[RawFrame, float]]:
    """Render consecutive scene `frames` with the camera at views[i] = (azimuth, elevation, centre),
    framing `size` pixels; yield (frame, camera distance) in order.

    One animation render per `chunk` frames with the camera keyframed: Blender's fixed cost per
    render call is paid once per chunk instead of once per frame (docs/speed.md)."""
    import bpy

    from tasks.blender.bpy_scene import quiet

    dist = 0.0
    for f, view in zip(frames, views):
        dist = place_camera(cam_ob, size, *view)
        cam_ob.keyframe_insert("location", frame=f)
        cam_ob.keyframe_insert("rotation_quaternion", frame=f)
    span = scene.frame_start, scene.frame_end
    try:
        for k in range(0, len(frames), chunk):
            part = frames[k:k + chunk]
            with tempfile.TemporaryDirectory(prefix="spinup-render-") as tmp:
                scene.render.filepath = str(Path(tmp) / "f_####")
                scene.frame_start, scene.frame_end = part[0], part[-1]
                with quiet():
                    bpy.ops.render.render(animation=True)
                for f in part:
                    yield read_exr(Path(tmp) / f"f_{f:04d}.exr"), dist
    finally:
        scene.frame_start, scene.frame_end = span


def read_exr(path: Path) -> RawFrame:
    """Read the F/P multilayer EXR a render wrote (rows top to bottom)."""
    import numpy as np
    import OpenEXR

    from tasks.common.zbuffer import RawFrame

    with OpenEXR.File(str(path), separate_channels=True) as fh:
        ch = {k: v.pixels for part in fh.parts for k, v in part.channels.items()}
    rgb = np.dstack([ch[f"F.Combined.{c}"] for c in "RGB"]).astype(np.float32)
    alpha = ch["F.Combined.A"]
    pos = np.dstack([ch["P.Combined.R"], ch["P.Combined.G"]]).astype(np.float32)
    z = ch["F.Depth.Z"].astype(np.float32)
    mask = alpha > 0.5
    rest_z = np.where(mask, ch["P.Combined.B"], 0).astype(np.float32)
    return RawFrame(np.clip(rgb, 0, 1), mask, np.where(mask[..., None], pos, 0), np.where(mask, z, np.inf), rest_z)
