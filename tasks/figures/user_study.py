"""Stand-ins for the paper's perceptual user study (§4.3): style preservation and motion consistency,
measured (tasks.figures.study_measures) for ours, the 2D ARAP baseline and the unstylised render F."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, stack, text_strip, write_figure

if TYPE_CHECKING:
    import numpy as np

METHODS = ("ours", "2D ARAP", "F (unstylised)")
PSNR_CAP = 60.0  # dB: an exact match is infinite (masked_scores returns ~148); means and the table cap it here
COLUMNS = (("psnr", "PSNR dB"), ("ssim", "SSIM"), ("stroke_f1", "stroke F1"), ("ink_ratio", "ink ratio"),
           ("pck", "PCK@0.1"), ("mean_err", "joint err"))


class UserStudyParams(Params):
    """Measure settings and labels; inputs are per character (rest) and per character and motion (clips)."""

    tol: float = Field(2.0, ge=0, le=16, description="stroke F1 matching distance, pixels")
    characters: tuple[str, ...] = Field((), description="row labels, names")
    motions: tuple[str, ...] = Field((), description="each character's motions in input order, names")


def _rgba(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 over white and (H, W) bool alpha of an RGBA PNG."""
    from tasks.common.raster import composite_over_white, read_rgba

    rgb, a = read_rgba(path, path.name)
    return composite_over_white(rgb, a), a > 127


def _clip(frames: list[tuple[np.ndarray, np.ndarray]], targets: np.ndarray, names: list[str], level: float,
          height: float, weights) -> dict:
    """Ink ratio numerator and pose scores of one method's front clip: [(rgb, alpha)] per frame."""
    import numpy as np

    from tasks.figures.study_measures import ink_share, pose_scores, read_pose

    shares = [ink_share(rgb, a, level) for rgb, a in frames]
    preds = [read_pose(rgb, a, weights) for rgb, a in frames]
    return {"ink_share": float(np.nanmean(shares)), **pose_scores(preds, list(targets), names, height)}


@task(params=UserStudyParams, inputs=("prepared", "keyframe", "rest", "arap", "render", "stylized"),
      outputs=("user_study.png", "user_study.md", "user_study.json"),
      libraries=("numpy", "opencv-contrib-python-headless", "scikit-image", "scipy", "torch"))
def fig_user_study(ctx: TaskContext, params: UserStudyParams, prepared: Path, keyframe: Path, rest: Path,
                   arap: Path, render: Path, stylized: Path) -> None:
    """Write user_study.json and a table PNG: per character, style and motion measures of the three methods."""
    import numpy as np

    from tasks.common.frames import read_color, read_index
    from tasks.common.raster import read_prepared
    from tasks.common.shipped import shipped
    from tasks.evaluation.joint_scores import character_height
    from tasks.figures.study_measures import ink_level, ink_share, rest_scores
    from tasks.render.framing import framing_shift

    weights = shipped("keypoints.pt")
    preps, keys, rests = members(prepared), members(keyframe), members(rest)
    clips = list(zip(members(arap), members(render), members(stylized)))
    per = max(1, len(clips) // max(1, len(preps)))
    doc: dict = {"characters": {}, "units": {"psnr": "dB", "ssim": "0..1", "stroke_f1": "0..1",
                                             "ink_ratio": "ink share / the drawing's", "pck": "0..1",
                                             "mean_err": "fraction of the drawing's height"}}
    for c, (p, kf, rs) in enumerate(zip(preps, keys, rests)):
        name = params.characters[c] if c < len(params.characters) else str(c)
        drawing, mask = read_prepared(p)
        level, height = ink_level(drawing, mask), character_height(mask)
        base = ink_share(drawing, mask, level)
        f_rest = np.where(read_color(kf, 0)[1][..., None], read_color(kf, 0)[0], 255).astype(np.uint8)
        rest_imgs = {"ours": _rgba(rs / "frames" / "0000_stylized.png")[0], "2D ARAP": _rgba(arap_rest(clips, c, per))[0],
                     "F (unstylised)": f_rest}
        style = {m: rest_scores(img, drawing, mask, level, params.tol) for m, img in rest_imgs.items()}
        motions: dict = {}
        for j, (a, r, s) in enumerate(clips[c * per:(c + 1) * per]):
            index = read_index(r)
            n = int(index["count"])
            with np.load(a / "arap.npz") as z:
                names, targets = [str(x) for x in z["handle_names"]], z["targets"][:n]
            # the 2D baseline keeps the fixed framing; a render that was fitted or followed is shifted
            moved = targets + framing_shift(index, int(index.get("drawing_side", len(drawing))),
                                            int(read_index(a)["size"]))[:, None]
            frames = {"ours": [_rgba(s / "frames" / f"{i:04d}_stylized.png") for i in range(n)],
                      "2D ARAP": [_rgba(a / f"{i:04d}_color.png") for i in range(n)],
                      "F (unstylised)": [_f_frame(r, i) for i in range(n)]}
            motions[params.motions[j] if j < len(params.motions) else str(j)] = {
                m: _clip(f, targets if m == "2D ARAP" else moved, names, level, height, weights)
                for m, f in frames.items()}
        for m in METHODS:
            shares = [v[m]["ink_share"] for v in motions.values()]
            style[m]["ink_ratio"] = round(float(np.mean(shares)) / base, 4) if base > 0 and shares else float("nan")
        doc["characters"][name] = {"ink_level": level, "drawing_ink_share": round(base, 4), "style": style,
                                   "motion": motions}
    doc["mean"] = _means(doc["characters"])
    (ctx.out / "user_study.json").write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n", encoding="utf-8")
    write_figure(ctx.out, "user_study", stack([_table(doc)], "User-study stand-ins (measured, not rated)"), _caption(params))


def arap_rest(clips: list, c: int, per: int) -> Path:
    """The 2D baseline's rest pose of character `c` (every clip of a character has the same one)."""
    return clips[c * per][0] / "rest.png"


def _f_frame(render: Path, i: int) -> tuple[np.ndarray, np.ndarray]:
    import numpy as np

    from tasks.common.frames import read_color

    rgb, m = read_color(render, i)
    return np.where(m[..., None], rgb, 255).astype(np.uint8), m


def _means(chars: dict) -> dict:
    """Per method, the mean over characters (and their motions) of every measure."""
    import numpy as np

    out = {}
    for m in METHODS:
        row = {}
        for key, _ in COLUMNS:
            if key in ("pck", "mean_err"):
                vals = [v[m][key] for ch in chars.values() for v in ch["motion"].values()]
            else:
                vals = [ch["style"][m][key] for ch in chars.values()]
            vals = [min(v, PSNR_CAP) if key == "psnr" else v for v in vals
                    if v is not None and not (isinstance(v, float) and math.isnan(v))]
            row[key] = round(float(np.mean(vals)), 4) if vals else None
        out[m] = row
    return out


def _table(doc: dict) -> np.ndarray:
    """Render the measures as a table image: per character and method one row; (H, W, 3) uint8."""
    import numpy as np

    widths = (110, 130) + (96,) * len(COLUMNS)
    head = ("character", "method") + tuple(label for _, label in COLUMNS)

    def line(cells, shade=False):
        strip = np.concatenate([text_strip(str(t), w, 24, 0.45) for t, w in zip(cells, widths)], 1)
        return np.where(strip == 255, 238, strip).astype(np.uint8) if shade else strip

    def fmt(v, key):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return "n/a"
        if key == "psnr":
            return f">={PSNR_CAP:g}" if v >= PSNR_CAP else f"{v:.2f}"
        return f"{v:.3f}"

    lines = [line(head, True)]
    rows = [(n, m, {**ch["style"][m], **_motion_mean(ch["motion"], m)}) for n, ch in doc["characters"].items()
            for m in METHODS]
    rows += [("mean", m, doc["mean"][m]) for m in METHODS]
    for n, m, vals in rows:
        lines.append(line((n if m == METHODS[0] else "", m) + tuple(fmt(vals.get(key), key) for key, _ in COLUMNS),
                          shade=n == "mean"))
    return np.concatenate(lines, 0)


def _motion_mean(motion: dict, m: str) -> dict:
    """Mean PCK and joint error of method `m` over a character's motions."""
    vals = [v[m] for v in motion.values()]
    if not vals:
        return {}
    return {k: round(sum(v[k] for v in vals) / len(vals), 4) for k in ("pck", "mean_err")}


def _caption(params: UserStudyParams) -> str:
    return caption(
        "the paper's §4.3 Perceptual User Study (motion consistency MC and style preservation SP, rated 1-5 by 53 "
        "viewers; the paper reports MC 3.85 for Smith et al. vs 4.55 for ours, SP 4.18 vs 4.53). These are "
        "**measured stand-ins, not a user study**: nobody rated anything.",
        "Style preservation, at the rest pose, where each method's frame is aligned with the drawing: masked PSNR "
        f"(capped at {PSNR_CAP:g} dB, also in the means) and SSIM against the drawing inside its mask; stroke F1, "
        "the drawing's ink (pixels darker than the Otsu "
        f"level of its grey values inside the mask) against the method's, matched within {params.tol:g} px; and, "
        "over the front clips, the ink ratio: the share of the character's pixels that are ink, over the "
        "drawing's share (1 = as much stroke as the drawing). Motion consistency: the shipped keypoint model reads "
        "the 16 joints off every front frame and is scored against the motion's 3D joints projected by the same "
        "camera: PCK@0.1 and mean joint error, as fractions of the drawing's height. At rest the 2D baseline *is* "
        "the drawing (its rest warp is the identity), so it wins the rest-pose style measures by construction; "
        "the keypoint model was trained on upright synthetic drawings, so it reads flat frontal poses best, which "
        "favours the 2D baseline too. Neither measure sees what the paper's viewers judged most: body turns, tilts "
        "and side views, which the 2D method cannot show (see comparison_2d).",
        f"characters {', '.join(params.characters)}; motions {', '.join(dict.fromkeys(params.motions))}, front "
        "camera; methods: ours (stylised O), 2D ARAP (arap_2d), F (the flat render before stylisation). Numbers in "
        "user_study.json.")
