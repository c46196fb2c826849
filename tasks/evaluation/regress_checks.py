"""Check tasks of the regression workflow (workflows/regress.py): read upstream artifacts, write metrics.json.

Each check is a cached task of its own, keyed like any stage: when nothing upstream changed its
metrics come from the store; when one stage changes only the checks downstream of it run again.
The metrics themselves are the project's (tasks/common/scores.py, tasks/evaluation/*).
"""

from __future__ import annotations

import json
from pathlib import Path

from spinup.task import Params, TaskContext, task


class CheckParams(Params):
    """Checks take no settings."""


def _write(ctx: TaskContext, doc: dict) -> None:
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def _transform(prepared: Path) -> tuple[float, tuple[float, float]]:
    doc = json.loads((Path(prepared) / "joints.json").read_text())
    t = doc["transform"]
    return float(t["scale"]), (float(t["offset"][0]), float(t["offset"][1]))


@task(params=CheckParams, inputs=("given", "estimated"), outputs=("metrics.json",),
      libraries=("numpy", "opencv-contrib-python-headless"))
def check_prepare(ctx: TaskContext, params: CheckParams, given: Path, estimated: Path) -> None:
    """Compare the mask and joints prepare estimates (no mask, no joints given) with the given ones,
    in the given-mask prepared frame: mask IoU (against the given mask, and against it snapped to the
    ink's edge), mean joint error (pixels and % of the image side)."""
    import cv2
    import numpy as np

    from tasks.common.joints import joints_array
    from tasks.common.raster import read_prepared
    from tasks.common.scores import mask_scores
    from tasks.image.ink import snap_edge

    drawing_g, mask_g = read_prepared(given)
    _, mask_e = read_prepared(estimated)
    (sg, og), (se, oe) = _transform(given), _transform(estimated)
    # prepared = source * scale + offset, so estimated -> source -> given frame
    a = sg / se
    m = np.array([[a, 0, og[0] - a * oe[0]], [0, a, og[1] - a * oe[1]]], np.float64)
    side = mask_g.shape[0]
    warped = cv2.warpAffine(mask_e.astype(np.uint8) * 255, m, (side, side), flags=cv2.INTER_LINEAR) > 127
    jg = joints_array(json.loads((Path(given) / "joints.json").read_text())["joints"])
    je = joints_array(json.loads((Path(estimated) / "joints.json").read_text())["joints"])
    je = je * a + np.array([m[0, 2], m[1, 2]])
    err = np.linalg.norm(jg - je, axis=1)
    est_doc = json.loads((Path(estimated) / "joints.json").read_text())
    # The given masks run onto the paper; the automatic one ends at the ink (issue 11): score it also
    # against the given mask snapped to the ink's edge.
    tight = snap_edge(drawing_g.min(axis=2), mask_g, reach=3)
    _write(ctx, {"mask_iou": round(mask_scores(warped, mask_g)["iou"], 5),
                 "mask_iou_tight": round(mask_scores(warped, tight)["iou"], 5),
                 "joint_error_px": round(float(err.mean()), 3),
                 "joint_error_pct": round(float(100 * err.mean() / side), 4),
                 "joint_error_max_px": round(float(err.max()), 3),
                 "mask_source": est_doc.get("mask_source"), "side": side})


@task(params=CheckParams, inputs=("prepared", "mesh"), outputs=("metrics.json",),
      libraries=("numpy", "opencv-contrib-python-headless", "libigl", "scikit-image"))
def check_mesh(ctx: TaskContext, params: CheckParams, prepared: Path, mesh: Path) -> None:
    """Topology of the coloured mesh and its front silhouette against the drawing's mask."""
    from tasks.common.mesh_io import read_ply
    from tasks.common.raster import read_prepared
    from tasks.common.scores import iou
    from tasks.evaluation.geometry_metrics import front_silhouette, topology

    _, mask = read_prepared(prepared)
    v, f, _ = read_ply(Path(mesh) / "mesh.ply")
    topo = topology(v, f)
    _write(ctx, {"watertight": int(bool(topo.ok)), "components": int(topo.components), "silhouette_iou": round(iou(front_silhouette(v, f, mask.shape[0]), mask), 5),
                 "vertices": int(len(v)), "faces": int(len(f))})


@task(params=CheckParams, inputs=("prepared", "inpainted", "keyframe", "stylized"), outputs=("metrics.json",),
      libraries=("numpy", "opencv-contrib-python-headless", "scikit-image"))
def check_style(ctx: TaskContext, params: CheckParams, prepared: Path, inpainted: Path, keyframe: Path,
                stylized: Path) -> None:
    """Masked PSNR/SSIM of the rest-pose frame against the drawing (tasks/evaluation/style_scores.py)."""
    from tasks.evaluation.style_scores import rest_scores

    _write(ctx, rest_scores(prepared, inpainted, keyframe, stylized))


@task(params=CheckParams, inputs=("frames", "stylized", "clip"), outputs=("metrics.json",),
      libraries=("numpy", "opencv-contrib-python-headless", "scipy", "pillow"))
def check_clip(ctx: TaskContext, params: CheckParams, frames: Path, stylized: Path, clip: Path) -> None:
    """Flicker of the stylised clip, and frame count / duration of the encoded GIF and MP4."""
    import cv2
    from PIL import Image

    from tasks.evaluation.style_scores import flicker

    enc = json.loads((Path(clip) / "encode.json").read_text())
    doc: dict = {"frames": int(enc["frames"]), "fps": float(enc["fps"])}
    doc["duration_s"] = round(doc["frames"] / doc["fps"], 4)
    gif = Path(clip) / "animation.gif"
    if gif.exists():
        with Image.open(gif) as im:
            n, ms = 0, 0
            for i in range(getattr(im, "n_frames", 1)):
                im.seek(i)
                n, ms = n + 1, ms + int(im.info.get("duration", 0))
        doc["gif_frames"], doc["gif_duration_s"] = n, round(ms / 1000, 3)
    mp4 = Path(clip) / "animation.mp4"
    if mp4.exists():
        cap = cv2.VideoCapture(str(mp4))
        n = 0
        while cap.read()[0]:
            n += 1
        fps = cap.get(cv2.CAP_PROP_FPS) or doc["fps"]
        cap.release()
        doc["mp4_frames"], doc["mp4_duration_s"] = n, round(n / fps, 4)
    fl = flicker(frames, stylized)
    doc["flicker"] = round(fl["stylized"], 4)
    doc["flicker_unstylized"] = round(fl["plain"], 4)
    _write(ctx, doc)


def side(name: str) -> str | None:
    """"L", "R" or None: the body side a joint or bone name says (LeftArm, l_shoulder, lShldr, Arm.R, ...)."""
    import re

    low = name.lower()
    for s, word in (("L", "left"), ("R", "right")):
        c = s.lower()
        if (word in low or re.match(rf"^{c}[_.\- ]", low) or re.search(rf"[_.\- ]{c}$", low)
                or re.match(rf"^{c}(?=[A-Z])", name)):
            return s
    return None


@task(params=CheckParams, inputs=("retarget",), outputs=("metrics.json",))
def check_motion(ctx: TaskContext, params: CheckParams, retarget: Path) -> None:
    """Retargeting facts beyond consistency: bones mapped onto a source joint of the other body side
    (a left/right swap keeps consistency perfect but mirrors the motion), and mapped bones."""
    doc = json.loads((Path(retarget) / "consistency.json").read_text())
    mapping = doc.get("mapping") or {}
    swapped = sorted(b for b, j in mapping.items() if side(b) and side(j) and side(b) != side(j))
    _write(ctx, {"side_mismatches": len(swapped), "swapped": swapped, "mapped_bones": len(mapping),
                 "table": doc.get("table")})


@task(params=CheckParams, inputs=("prepared", "mesh", "rig"), outputs=("metrics.json",),
      libraries=("numpy", "scipy", "scikit-image"))
def check_rig(ctx: TaskContext, params: CheckParams, prepared: Path, mesh: Path, rig: Path) -> None:
    """Part-aware skinning (issue 28): core limb weight and own-chain share (tasks.evaluation.rig_metrics)."""
    import numpy as np

    from tasks.common.mesh_io import read_ply
    from tasks.common.raster import read_prepared
    from tasks.evaluation.rig_metrics import rig_scores

    verts, _, _ = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    _, mask = read_prepared(prepared)
    doc = json.loads((Path(rig) / "rig.json").read_text())
    with np.load(Path(rig) / "weights.npz") as z:
        s = rig_scores(verts, doc["bones"], z["index"], z["weight"], mask > 0)
    _write(ctx, s)


@task(params=CheckParams, inputs=("mesh", "rig", "retarget"), outputs=("metrics.json",),
      libraries=("numpy",))
def check_pose(ctx: TaskContext, params: CheckParams, mesh: Path, rig: Path, retarget: Path) -> None:
    """The posed clip: largest edge stretch, most flipped faces in a frame, head roll vs the neck (first frame and worst)."""
    import numpy as np

    from tasks.common.mesh_io import read_ply
    from tasks.evaluation.rig_metrics import head_roll_deg, pose_scores
    from tasks.motion.skinning import Skin, bone_transforms

    verts, faces, _ = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    doc = json.loads((Path(rig) / "rig.json").read_text())
    with np.load(Path(rig) / "weights.npz") as z, np.load(Path(retarget) / "animation.npz") as a:
        sk = Skin(verts, z["index"], z["weight"])
        world, hips = a["world"], a["hips"]
    posed, rots = [], []
    for f in range(world.shape[0]):
        tr = bone_transforms(doc["bones"], world[f], hips[f])
        posed.append(sk.pose(tr))
        rots.append(np.einsum("vk,vkij->vij", sk.weight, tr[sk.index][:, :, :, :3]))
    s = pose_scores(sk.verts, np.stack(posed), faces, np.stack(rots))
    roll = head_roll_deg(world, [b["name"] for b in doc["bones"]]) if "Head" in [b["name"] for b in doc["bones"]] \
        else np.zeros(1)
    s.update(head_roll_first_deg=float(abs(roll[0])), head_roll_max_deg=float(np.abs(roll).max()))
    _write(ctx, s)
