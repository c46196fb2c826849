"""read_motion: parse a BVH motion into arrays (motion.npz) and a skeleton summary (skeleton.json).

motion.npz (all float64 unless noted; J joints, F kept frames, E End Sites; lengths in file units):

    names             (J,) str      joint names, file order (parents precede children)
    parents           (J,) int64    parent index, -1 for the root
    offsets           (J, 3)        OFFSET of each joint from its parent, rest pose
    rotations         (F, J, 4)     local rotations, quaternions (w, x, y, z); channels c1 c2 c3 give
                                    R = R_c1 R_c2 R_c3 (intrinsic, in the file's order per joint)
    translations      (F, J, 3)     local translations: OFFSET with any position channels substituted
    root_translation  (F, 3)        the root's position channels (= translations[:, 0])
    has_translation   (J,) bool     joints that carry position channels
    end_parents       (E,) int64    joint each End Site hangs from
    end_offsets       (E, 3)        End Site OFFSETs
    frame_time        ()            seconds per frame
    frame_range       (2,) int64    [start, end) of the source frames kept

World poses: ``tasks.motion.kinematics.forward_kinematics(parents, rotations, translations)``.
"""

from __future__ import annotations

import json
from pathlib import Path

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.npz import write_npz
from tasks.motion.bvh import Bvh, check_size, guess_up_axis, parse_bvh

SKELETON_FORMAT = "spinup.skeleton/1"


class ReadMotionParams(Params):
    """Which frames of the BVH to keep."""

    start: int = Field(0, ge=0, description="first frame kept, frames of the source (0-based)")
    end: int | None = Field(None, ge=1, description="one past the last frame kept (None = to the end), frames of the source")


def _bvh_file(path: Path) -> Path:
    """The BVH file itself: `path`, or the single file inside it if it is a directory."""
    if path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file())
        bvhs = [p for p in files if p.suffix.lower() == ".bvh"] or files
        if len(bvhs) != 1:
            raise InputError(f"bvh: input directory holds {len(bvhs)} candidate files, expected exactly one BVH file")
        return bvhs[0]
    if not path.is_file():
        raise InputError(f"bvh: input {path.name!r} is not a file")
    return path


def frame_range(n_frames: int, start: int, end: int | None) -> tuple[int, int]:
    """Validate [start, end) against a motion of n_frames frames; return it with end resolved."""
    stop = n_frames if end is None else end
    if n_frames == 0:
        raise InputError("read_motion: the BVH has 0 frames, expected at least one")
    if not (0 <= start < stop <= n_frames):
        raise InputError(
            f"read_motion: frame range start={start} end={end} does not fit the {n_frames} frames of the BVH "
            f"(need 0 <= start < end <= {n_frames})"
        )
    return start, stop


def motion_arrays(bvh: Bvh, start: int, stop: int) -> dict:
    """The arrays written to motion.npz, for frames [start, stop)."""
    import numpy as np

    clip = bvh.sliced(start, stop)
    trans = clip.local_translations()
    return {
        "names": np.array(bvh.names, dtype=str),
        "parents": np.array(bvh.parents, dtype=np.int64),
        "offsets": np.ascontiguousarray(bvh.offsets, dtype=np.float64),
        "rotations": np.ascontiguousarray(clip.local_rotations(), dtype=np.float64),
        "translations": np.ascontiguousarray(trans),
        "root_translation": np.ascontiguousarray(trans[:, 0]),
        "has_translation": np.array([any(c.endswith("position") for c in ch) for ch in bvh.channels], dtype=bool),
        "end_parents": np.array(bvh.end_parents, dtype=np.int64),
        "end_offsets": np.ascontiguousarray(bvh.end_offsets, dtype=np.float64).reshape(-1, 3),
        "frame_time": np.array(bvh.frame_time, dtype=np.float64),
        "frame_range": np.array([start, stop], dtype=np.int64),
    }


def skeleton_summary(bvh: Bvh, start: int, stop: int) -> dict:
    """The content of skeleton.json."""
    up = guess_up_axis(bvh)
    n = stop - start
    return {
        "format": SKELETON_FORMAT,
        "names": list(bvh.names),
        "parents": list(bvh.parents),
        "joints": [
            {
                "name": name,
                "parent": bvh.names[p] if p >= 0 else None,
                "offset": [float(v) for v in bvh.offsets[j]],
                "channels": list(bvh.channels[j]),
                "rotation_order": bvh.rotation_order(j),
            }
            for j, (name, p) in enumerate(zip(bvh.names, bvh.parents))
        ],
        "end_sites": [
            {"parent": bvh.names[p], "offset": [float(v) for v in bvh.end_offsets[e]]}
            for e, p in enumerate(bvh.end_parents)
        ],
        "frame_count": n,
        "source_frame_count": bvh.num_frames,
        "frame_range": [start, stop],
        "frame_time": bvh.frame_time,
        "fps": 1.0 / bvh.frame_time,
        "duration": n * bvh.frame_time,
        "up_axis": up["up_axis"],
        "up_vector": up["up_vector"],
        "up_axis_from": {"hips": up["hips"], "head": up["head"]},
        "height": up["height"],
        "units_guess": up["units_guess"],
        "meters_per_unit_guess": up["meters_per_unit"],
        "units": {
            "lengths": "file units (see units_guess)",
            "frame_time": "s",
            "fps": "frames/s",
            "duration": "s (frame_count * frame_time)",
            "frame_range": "source frames, [start, end)",
        },
    }


def load_motion(path: Path) -> dict:
    """Read a read_motion output (its directory or its motion.npz) into {name: array}, keys as above."""
    import numpy as np

    path = Path(path)
    if path.is_dir():
        path = path / "motion.npz"
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@task(
    params=ReadMotionParams,
    inputs=("bvh",),
    outputs=("motion.npz", "skeleton.json"),
    libraries=("numpy", "scipy"),
)
def read_motion(ctx: TaskContext, params: ReadMotionParams, bvh: Path) -> None:
    """Parse the BVH, keep frames [start, end), write motion.npz and skeleton.json."""
    src = _bvh_file(Path(bvh))
    try:
        check_size(src.stat().st_size)  # before reading: a huge file is refused, not loaded
        data = src.read_bytes()
    except OSError as e:
        raise InputError(f"bvh: cannot read the input file ({e.strerror or e})") from None
    ctx.report(0, 3, "parse")
    parsed = parse_bvh(data)
    start, stop = frame_range(parsed.num_frames, params.start, params.end)
    ctx.report(1, 3, "decode")
    arrays = motion_arrays(parsed, start, stop)
    out = Path(ctx.out)
    out.mkdir(parents=True, exist_ok=True)
    write_npz(out / "motion.npz", **arrays)
    ctx.report(2, 3, "write")
    text = json.dumps(skeleton_summary(parsed, start, stop), indent=2, sort_keys=True, allow_nan=False)
    (out / "skeleton.json").write_text(text + "\n", encoding="utf-8")
    ctx.report(3, 3, "done")
