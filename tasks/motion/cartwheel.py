"""Make a head-down test motion: a BVH clip rolled a full turn about its own facing axis (a cartwheel).

No bundled motion turns the character upside down, which is what the paper's ab3 (RIC vs plain
convolutions) needs. `cartwheel_bvh` keeps a source BVH's HIERARCHY verbatim and its limbs' rotations
(the bundled jumping jacks by default), and rolls the root by 360° · t / `seconds` about the
horizontal axis the pelvis faces at frame 0 (the axis the camera looks along after retarget's
`facing = "first_frame"`), pivoting about the skeleton's mid-height, and raises it by `lift` × its
height at the head-down moment ((1 - cos θ) / 2 of that at roll θ). Why the lift: retarget puts the
character's lowest foot where the source's is (scaled by the leg lengths), and a drawn character's
head and body are long for its legs, so upside down it would hang below the frame; 0.6 keeps the
bundled characters in the render's canvas. Deterministic: the same source gives the same text.

    .venv/bin/python -m tasks.motion.cartwheel                      # writes examples/motions/cartwheel.bvh
    .venv/bin/python -m tasks.motion.cartwheel SRC.bvh OUT.bvh --seconds 2
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.motion.bvh import Bvh, guess_up_axis, parse_bvh
from tasks.motion.kinematics import forward_kinematics

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "motions"


def _side_axis(bvh: Bvh, pos0: np.ndarray) -> np.ndarray:
    """The left-right axis at frame 0: hip to hip (or the first two children of the root); (3,)."""
    import numpy as np

    lower = [n.lower() for n in bvh.names]
    left = next((j for j, n in enumerate(lower) if "left" in n and ("hip" in n or "upleg" in n)), None)
    right = next((j for j, n in enumerate(lower) if "right" in n and ("hip" in n or "upleg" in n)), None)
    if left is None or right is None:
        kids = [j for j, p in enumerate(bvh.parents) if p == 0]
        if len(kids) < 2:
            raise InputError("cartwheel: the source skeleton has no left/right hips to find its facing from")
        left, right = kids[:2]
    return np.asarray(pos0[left] - pos0[right], np.float64)


def roll_axis(bvh: Bvh) -> tuple[np.ndarray, np.ndarray]:
    """Return (facing, up): the horizontal axis the pelvis faces at frame 0 and the up axis, unit (3,) each."""
    import numpy as np

    up = np.asarray(guess_up_axis(bvh)["up_vector"], np.float64)
    pos, _ = forward_kinematics(bvh.parents, bvh.local_rotations()[:1], bvh.local_translations()[:1])
    side = _side_axis(bvh, pos[0])
    side -= up * side.dot(up)
    facing = np.cross(side, up)
    n = np.linalg.norm(facing)
    if n < 1e-9:
        raise InputError("cartwheel: the hips are vertical at frame 0; cannot find the facing axis")
    return facing / n, up


def rolled_values(bvh: Bvh, seconds: float, lift: float = 0.6) -> np.ndarray:
    """Return the (F', C) frame rows of `bvh` cut to just over `seconds` with the root rolled one turn."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    n = min(bvh.num_frames, int(np.ceil(seconds / bvh.frame_time - 1e-6)) + 1)  # the whole turn fits
    if n < 2:
        raise InputError(f"cartwheel: the source has {bvh.num_frames} frames, expected at least 2")
    cut = bvh.sliced(0, n)
    facing, up = roll_axis(cut)
    rot, trans = cut.local_rotations(), cut.local_translations()
    pos, _ = forward_kinematics(cut.parents, rot[:1], trans[:1])
    heights = pos[0] @ up
    pivot = up * ((heights.max() + heights.min()) / 2 - heights[0])  # root -> the mid-height pivot
    angle = 2 * np.pi * np.arange(n) * cut.frame_time / seconds
    roll = Rotation.from_rotvec(np.outer(angle, facing))
    root = Rotation.from_quat(rot[:, 0][:, [1, 2, 3, 0]])  # scipy wants scalar-last
    order = cut.rotation_order(0)
    if not order:
        raise InputError("cartwheel: the source's root has no rotation channels")
    angles = (roll * root).as_euler(order.upper(), degrees=True)
    raise_ = np.outer(lift * (heights.max() - heights.min()) * (1 - np.cos(angle)) / 2, up)
    root_pos = trans[:, 0] + pivot - roll.apply(pivot) + raise_
    values = cut.values.copy()
    cols = cut.channel_columns[0]
    rc = [c for c, name in zip(cols, cut.channels[0]) if name.endswith("rotation")]
    values[:, rc] = angles
    for c, name in zip(cols, cut.channels[0]):
        if name.endswith("position"):
            values[:, c] = root_pos[:, "XYZ".index(name[0])]
    return values


def cartwheel_bvh(text: str, seconds: float = 2.0, lift: float = 0.6) -> str:
    """Return BVH text: `text`'s HIERARCHY and limbs, the root rolled 360° about its facing over `seconds`."""
    bvh = parse_bvh(text)
    values = rolled_values(bvh, seconds, lift)
    head = text[: text.upper().index("\nMOTION") + 1]
    rows = "\n".join(" ".join(f"{v:.4f}" for v in r) for r in values)
    return f"{head}MOTION\nFrames: {len(values)}\nFrame Time: {bvh.frame_time:.6f}\n{rows}\n"


def main(argv: list[str] | None = None) -> None:
    """Write the cartwheel BVH (default: jumping_jacks.bvh -> examples/motions/cartwheel.bvh)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", nargs="?", type=Path, default=EXAMPLES / "jumping_jacks.bvh")
    ap.add_argument("out", nargs="?", type=Path, default=EXAMPLES / "cartwheel.bvh")
    ap.add_argument("--seconds", type=float, default=2.0, help="one full turn takes this long, seconds")
    ap.add_argument("--lift", type=float, default=0.6, help="raise when head-down, fraction of the height")
    a = ap.parse_args(argv)
    a.out.write_text(cartwheel_bvh(a.src.read_text(encoding="utf-8"), a.seconds, a.lift), encoding="utf-8")
    print(a.out)


if __name__ == "__main__":
    main()
