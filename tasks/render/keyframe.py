"""keyframe: the rest-pose front render, pixel-aligned with the prepared drawing (paper §3.4).

The training pair of the stylisation networks: frame 0 (tasks.common.frames layout) rendered exactly like
the clips' frames (the same `engine`), and the IoU of its mask with the drawing's mask (keyframe.json).
"""

from __future__ import annotations

import json
from pathlib import Path

from spinup.task import TaskContext, task
from tasks.common.frames import on_white
from tasks.render.render import (
    ImageParams,
    build_scene,
    depth_scale,
    load_character,
    raster_frames,
    rest_attribute,
    to_frame,
)


def rest_render(params: ImageParams, mesh: Path, rig: Path) -> tuple:
    """Render the rest pose from the front at the drawing's size: (RawFrame, camera distance, side)."""
    if params.engine == "raster":
        doc, verts, faces, colors, _ = load_character(rig, mesh)
        side = doc["side"]
        view = (0.0, 0.0, (side / 2, side / 2, 0.0))
        raw, dist = next(raster_frames(lambda i: verts, faces, colors, rest_attribute(verts, side), [view], side))
        return raw, dist, side
    from tasks.blender import bpy_render

    scene, _, cam, doc = build_scene(rig, mesh, None)
    side = doc["side"]
    dist = bpy_render.place_camera(cam, side, 0.0, 0.0, (side / 2, side / 2, 0.0))
    return bpy_render.render(scene), dist, side


@task(params=ImageParams, inputs=("prepared", "mesh", "rig"), outputs=("frames.json", "keyframe.json"),
      libraries=("numpy", "opencv-contrib-python-headless", "bpy", "openexr", "numba"))
def keyframe(ctx: TaskContext, params: ImageParams, prepared: Path, mesh: Path, rig: Path) -> None:
    """Render the rest pose from the front, aligned with the drawing; write frame 0 and its mask IoU."""
    import numpy as np

    from tasks.common.frames import write_frame, write_index
    from tasks.common.raster import read_prepared, write_png

    raw, dist, side = rest_render(params, mesh, rig)
    frame = to_frame(raw, params, dist, side)
    write_frame(ctx.out, 0, frame, depth_scale(side))
    write_index(ctx.out, 1, side, 1.0, depth_scale=depth_scale(side), camera={"azimuth": 0, "elevation": 0},
                edges=params.edges)
    _, mask = read_prepared(prepared)
    iou = float((mask & frame.mask).sum() / max((mask | frame.mask).sum(), 1))
    (ctx.out / "keyframe.json").write_text(json.dumps({"mask_iou": round(iou, 5)}, indent=2) + "\n")
    write_png(ctx.out / "keyframe.png", np.concatenate([on_white(frame), np.repeat(frame.edge[..., None], 3, 2)
                                                          .astype(np.uint8) * 255], 1))
