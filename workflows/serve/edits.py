"""What the browser edits, in the drawing's own pixels: the mask (a PNG) and the joints (a char_cfg.yaml).

The prepared crop (prepare's drawing.png, mask.png, joints.json) is mapped back to the uploaded
drawing with joints.json's transform (source p -> p * scale + offset), so the files saved are the
ones a job names, and they also work in AnimatedDrawings.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

from spinup.errors import InputError, UploadError, shown
from workflows.serve.project import EXAMPLES, MAX_JOINTS, TEMPLATES


def image_size(path: Path) -> tuple[int, int]:
    """Return the (W, H) a drawing has once its EXIF orientation is applied (as prepare and browsers do)."""
    from PIL import Image

    with Image.open(path) as im:
        w, h = im.size
        orientation = im.getexif().get(0x0112, 1) if im.format == "JPEG" else 1
    return (h, w) if orientation in (5, 6, 7, 8) else (w, h)


def png(array) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(array).save(buf, "PNG")
    return buf.getvalue()


def uncrop_mask(crop_mask: Path, joints_json: Path, size: tuple[int, int]) -> bytes:
    """Return prepare's square mask mapped back onto the (W, H) drawing, as a 0/255 PNG."""
    import numpy as np
    from PIL import Image

    doc = json.loads(joints_json.read_text())
    scale, (ox, oy) = doc["transform"]["scale"], doc["transform"]["offset"]
    crop = np.asarray(Image.open(crop_mask).convert("L")) > 127
    w, h = size
    xs = np.rint(np.arange(w) * scale + ox).astype(int)
    ys = np.rint(np.arange(h) * scale + oy).astype(int)
    okx, oky = (xs >= 0) & (xs < crop.shape[1]), (ys >= 0) & (ys < crop.shape[0])
    out = np.zeros((h, w), np.uint8)
    sub = crop[np.clip(ys, 0, crop.shape[0] - 1)][:, np.clip(xs, 0, crop.shape[1] - 1)]
    out[np.ix_(oky, okx)] = sub[np.ix_(oky, okx)] * 255
    return png(out)


def mask_png(data: bytes, size: tuple[int, int]) -> bytes:
    """Return the browser's brushed mask (RGBA, painted = opaque) as a 0/255 grey PNG; InputError if unusable."""
    import numpy as np
    from PIL import Image

    try:
        im = Image.open(io.BytesIO(data))
        im.load()
    except Exception as e:  # noqa: BLE001 - any decoder complaint means: not a mask we can use
        raise UploadError(f"mask upload does not decode ({type(e).__name__}); expected a PNG", 415) from None
    if im.size != tuple(size):
        raise UploadError(f"mask is {im.size[0]}x{im.size[1]}; expected the drawing's {size[0]}x{size[1]}")
    a = np.asarray(im.convert("RGBA"))
    fg = a[:, :, 3] > 127 if a[:, :, 3].min() < 255 else a[:, :, :3].max(axis=2) > 127
    if not fg.any():
        raise UploadError("mask is empty; expected the character painted in")
    return png(fg.astype(np.uint8) * 255)


def joints_from_prepare(joints_json: Path) -> dict[str, Any]:
    """Return prepare's joints (crop pixels) in the drawing's pixels: {skeleton: [{name, loc, parent}]}."""
    doc = json.loads(joints_json.read_text())
    scale, (ox, oy) = doc["transform"]["scale"], doc["transform"]["offset"]
    sk = [{"name": n, "loc": [round((x - ox) / scale, 1), round((y - oy) / scale, 1)], "parent": doc["parents"].get(n)}
          for n, (x, y) in doc["joints"].items()]
    return {"skeleton": sk}


def read_cfg(path: Path) -> dict[str, Any]:
    """Return a char_cfg.yaml's skeleton as {skeleton: [{name, loc, parent}]}."""
    import yaml

    doc = yaml.safe_load(path.read_text())
    return {"skeleton": [{"name": str(j["name"]), "loc": [float(j["loc"][0]), float(j["loc"][1])],
                          "parent": j.get("parent")} for j in doc["skeleton"]]}


def template(kind: str, mask: bytes | None, size: tuple[int, int]) -> dict[str, Any]:
    """Return joint-tree template `kind` fitted into the mask's bounding box (the whole drawing without one)."""
    import numpy as np
    from PIL import Image

    if kind not in TEMPLATES:
        raise UploadError(f"template {shown(kind, 40)!r} is unknown; expected one of {', '.join(TEMPLATES)}")
    sk = read_cfg(EXAMPLES / "characters" / TEMPLATES[kind][0])["skeleton"]
    pts = np.array([j["loc"] for j in sk], np.float64)
    lo, hi = pts.min(0), pts.max(0)
    w, h = size
    box = np.array([0.1 * w, 0.1 * h, 0.9 * w, 0.9 * h])
    if mask is not None:
        fg = np.asarray(Image.open(io.BytesIO(mask)).convert("L")) > 127
        ys, xs = np.nonzero(fg)
        if len(xs):
            box = np.array([xs.min(), ys.min(), xs.max(), ys.max()], np.float64)
    pad = 0.08 * (box[2:] - box[:2])
    box = np.concatenate([box[:2] + pad, box[2:] - pad])
    fit = box[:2] + (pts - lo) / np.maximum(hi - lo, 1e-9) * (box[2:] - box[:2])
    return {"skeleton": [{**j, "loc": [round(float(x), 1), round(float(y), 1)]} for j, (x, y) in zip(sk, fit)]}


def cfg_yaml(doc: Any, size: tuple[int, int]) -> str:
    """Return the browser's joints as a char_cfg.yaml (AnimatedDrawings' keys); InputError if not a joint tree."""
    import yaml

    from tasks.common.joint_tree import tree_from_doc

    if not isinstance(doc, dict) or not isinstance(doc.get("skeleton"), list):
        raise UploadError("joints: expected {\"skeleton\": [{name, loc, parent}, ...]}")
    if len(doc["skeleton"]) > MAX_JOINTS:
        raise UploadError(f"joints: {len(doc['skeleton'])} joints; expected at most {MAX_JOINTS}")
    rows = []
    for j in doc["skeleton"]:
        if not isinstance(j, dict) or not isinstance(j.get("name"), str) or len(j["name"]) > 64:
            raise UploadError(f"joints: entry {shown(str(j), 80)} is not {{name, loc, parent}}")
        loc = j.get("loc")
        if not (isinstance(loc, list) and len(loc) == 2 and all(isinstance(v, (int, float)) for v in loc)):
            raise UploadError(f"joints: joint {shown(j['name'], 40)} has loc {shown(str(loc), 40)}; expected [x, y]")
        rows.append({"loc": [round(loc[0]), round(loc[1])], "name": j["name"],
                     "parent": j.get("parent") if isinstance(j.get("parent"), str) else None})
    cfg = {"height": int(size[1]), "skeleton": rows, "width": int(size[0])}
    try:
        tree_from_doc(cfg, size, "joints")  # the checks prepare makes: one root, no cycles, inside the drawing
    except InputError as e:
        raise UploadError(str(e)) from None
    return yaml.safe_dump(cfg, sort_keys=True)
