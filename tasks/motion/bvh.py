"""BVH motion files: the `Bvh` record, the MOTION section, limits, and the up axis and unit of a file.

Conventions used throughout (and by every consumer of ``motion.npz``):

* Joints are listed in file order (depth first), so ``parents[j] < j``; the root has parent -1.
* Quaternions are ``(w, x, y, z)``, scalar first, unit length.
* A joint's local rotation is composed from its rotation channels in the order they are listed:
  channels ``c1 c2 c3`` give ``R = R_c1 @ R_c2 @ R_c3`` (intrinsic rotations, the BVH convention),
  angles in degrees in the file.
* A joint's local translation is its OFFSET, except that each position channel replaces the matching
  component (the Blender / common-importer convention; roots usually have OFFSET 0 anyway).
* World pose: ``pos[j] = pos[p] + Rw[p] @ t[j]`` and ``Rw[j] = Rw[p] @ R[j]`` for parent ``p``.

numpy and scipy are imported inside functions so that importing this module stays light.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.motion.bvh_hierarchy import Cursor, HierarchyParser, bvh_error, decode_text, quote
from tasks.motion.kinematics import rest_pose

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

_FRAMES_RE = re.compile(r"^\s*frames\s*:\s*(\S*)\s*$", re.I)
_FRAME_TIME_RE = re.compile(r"^\s*frame\s+time\s*:\s*(\S*)\s*$", re.I)
# Bounds on what a BVH may ask of memory and time (each overridable by an environment variable).
MAX_BYTES = 64 << 20  # SPINUP_MAX_BVH_BYTES: a 10 000-frame, 60-channel capture is about 6 MB
MAX_FRAMES = 500_000  # SPINUP_MAX_BVH_FRAMES: over an hour at 120 fps
# Frame times a capture can have: 10 kHz to 1 fps (1e308 or a denormal 1e-320 makes the rate inf,
# and a frame time of an hour turns 2 frames into 108,001 resampled ones).
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 1.0
MAX_DURATION_S = 3600.0  # SPINUP_MAX_BVH_SECONDS: frames x frame time


def limit(name: str, default: int) -> int:
    """Return the limit $`name` (a positive integer) or `default`."""
    import os

    try:
        return max(1, int(os.environ.get(name) or default))
    except ValueError:
        return default


def check_size(size: int) -> None:
    """Refuse a BVH of `size` bytes over the byte limit, before it is read."""
    cap = limit("SPINUP_MAX_BVH_BYTES", MAX_BYTES)
    if size > cap:
        raise bvh_error(f"the file is {size / 1e6:.1f} MB, over the limit of {cap / 1e6:.1f} MB; "
                        "set SPINUP_MAX_BVH_BYTES to raise it, or cut the motion shorter")


@dataclass(frozen=True)
class Bvh:
    """A parsed BVH file.

    names: joint names, file order; parents: parent index per joint (-1 for the root);
    offsets: (J, 3) OFFSET per joint, file units; channels: per joint, its channel names in file
    order (each one of CHANNEL_NAMES); end_parents / end_offsets: (E,) joint index and (E, 3) OFFSET
    of each End Site; frame_time: seconds per frame; values: (F, C) the frame rows, C = total channels.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_parents: tuple[int, ...]
    end_offsets: np.ndarray
    frame_time: float
    values: np.ndarray

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def channel_columns(self) -> list[list[int]]:
        """Column indices into ``values`` of each joint's channels."""
        cols, c = [], 0
        for ch in self.channels:
            cols.append(list(range(c, c + len(ch))))
            c += len(ch)
        return cols

    def rotation_order(self, j: int) -> str:
        """Axes of joint j's rotation channels in file order, e.g. 'ZYX' ('' when it has none)."""
        return "".join(c[0] for c in self.channels[j] if c.endswith("rotation"))

    def sliced(self, start: int, end: int) -> Bvh:
        """The same skeleton with frames [start, end) only."""
        return Bvh(self.names, self.parents, self.offsets, self.channels, self.end_parents,
                   self.end_offsets, self.frame_time, self.values[start:end])

    def local_rotations(self) -> np.ndarray:
        """(F, J, 4) local rotation quaternions (w, x, y, z) decoded from the rotation channels."""
        import numpy as np
        from scipy.spatial.transform import Rotation

        F, J = self.num_frames, self.num_joints
        quats = np.zeros((F, J, 4))
        quats[..., 0] = 1.0
        groups: dict[str, list[tuple[int, list[int]]]] = {}
        for j, cols in enumerate(self.channel_columns):
            rc = [c for c, name in zip(cols, self.channels[j]) if name.endswith("rotation")]
            if rc:
                groups.setdefault(self.rotation_order(j), []).append((j, rc))
        for order, members in groups.items():
            js = [j for j, _ in members]
            cols = [rc for _, rc in members]
            angles = self.values[:, cols]  # (F, n, k)
            if F == 0:
                continue
            q = Rotation.from_euler(order.upper(), angles.reshape(-1, len(order)), degrees=True).as_quat()
            q = q.reshape(F, len(js), 4)
            quats[:, js, 0] = q[..., 3]
            quats[:, js, 1:] = q[..., :3]
        return quats

    def local_translations(self) -> np.ndarray:
        """(F, J, 3) local translation per joint: OFFSET, with position channels substituted."""
        import numpy as np

        t = np.repeat(self.offsets[None], self.num_frames, axis=0)
        for j, cols in enumerate(self.channel_columns):
            for c, name in zip(cols, self.channels[j]):
                if name.endswith("position"):
                    t[:, j, "XYZ".index(name[0])] = self.values[:, c]
        return t


# ----------------------------------------------------------------------------- parser

def _motion_header(lines: list[str], start: int, cut_mid_token: bool) -> tuple[int, float, int]:
    """Read 'Frames: N' and 'Frame Time: T' from lines[start:]; return (N, T, index of the next line)."""
    i = start
    last = max((k for k in range(start, len(lines)) if lines[k].strip()), default=-1) + 1  # 1-based

    def bad(ln: int, msg: str) -> InputError:
        if ln == last and cut_mid_token:
            return bvh_error(f"file ends in the MOTION header (cut at '{quote(lines[ln - 1].strip())}')")
        return bvh_error(f"line {ln}: {msg}")

    def header_line(what: str) -> tuple[int, str]:
        nonlocal i
        while i < len(lines):
            s = lines[i]
            i += 1
            if s.strip():
                return i, s
        raise bvh_error(f"file ends in the MOTION header, expected '{what}'")

    def header_value(what: str, noun: str, regex, cast, kind: str, after: str):
        ln, s = header_line(what)
        m = regex.match(s)
        if not m:
            raise bad(ln, f"expected '{what}' after {after}, found '{quote(s.strip())}'")
        try:
            return ln, cast(m.group(1)), m.group(1)
        except ValueError:
            raise bad(ln, f"{noun} '{quote(m.group(1))}' is not {kind}") from None

    ln, n_frames, _ = header_value("Frames: <count>", "frame count", _FRAMES_RE, int, "an integer", "MOTION")
    if n_frames < 0:
        raise bad(ln, f"negative frame count {n_frames}")
    ln, frame_time, raw = header_value("Frame Time: <seconds>", "frame time", _FRAME_TIME_RE, float, "a number", "'Frames:'")
    if not (0 < frame_time < float("inf")):
        raise bad(ln, f"frame time {quote(raw)} s, expected a positive number of seconds")
    if not (MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME):
        raise bad(ln, f"frame time {quote(raw)} s, expected {MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s "
                      f"({1 / MAX_FRAME_TIME:g} to {1 / MIN_FRAME_TIME:g} frames per second)")
    return n_frames, frame_time, i


def parse_bvh(data: bytes | str) -> Bvh:
    """Parse the bytes (or text) of a BVH file; raise a one-line InputError if it is not a valid one."""
    import numpy as np

    check_size(len(data.encode("utf-8", "replace") if isinstance(data, str) else data))
    text = decode_text(data)
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise bvh_error("empty file, expected a BVH starting with 'HIERARCHY'")
    cur = Cursor(lines)
    cur.cut_mid_token = not text[-1:].isspace()
    first = cur.next() or ""
    if first.upper() != "HIERARCHY":
        raise bvh_error(f"not a BVH file: starts with '{quote(first)}', expected 'HIERARCHY'")
    hp = HierarchyParser(cur)

    def cut_short(tok: str, expected: str) -> bool:
        """The file ends in the middle of `tok`, a prefix of the keyword expected there."""
        return cur.at_end() and cur.cut_mid_token and expected.startswith(tok.upper())

    tok = cur.next()
    if tok is None:
        raise bvh_error("file ends after 'HIERARCHY', expected 'ROOT'")
    if tok.upper() != "ROOT":
        if cut_short(tok, "ROOT"):
            raise bvh_error(f"file ends after 'HIERARCHY' (cut at '{quote(tok)}'), expected 'ROOT'")
        raise bvh_error(f"line {cur.line}: expected 'ROOT' after 'HIERARCHY', found '{quote(tok)}'")
    hp.joint(-1, "ROOT")

    tok = cur.next()
    if tok is None:
        raise bvh_error("file ends after the HIERARCHY, expected a MOTION section")
    if tok.upper() == "ROOT":
        raise bvh_error(f"line {cur.line}: a second ROOT; only one skeleton per file is supported")
    if tok.upper() != "MOTION":
        if cut_short(tok, "MOTION"):
            raise bvh_error(f"file ends after the HIERARCHY (cut at '{quote(tok)}'), expected a MOTION section")
        raise bvh_error(f"line {cur.line}: unexpected '{quote(tok)}' after the HIERARCHY, expected 'MOTION'")
    if cur.rest_of_line():
        raise bvh_error(f"line {cur.line}: unexpected text after 'MOTION'")
    n_frames, frame_time, row_start = _motion_header(lines, cur.li + 1, cur.cut_mid_token)
    cap = limit("SPINUP_MAX_BVH_FRAMES", MAX_FRAMES)
    if n_frames > cap:
        raise bvh_error(f"'Frames: {n_frames}' is over the limit of {cap} frames; set SPINUP_MAX_BVH_FRAMES "
                        "to raise it, or cut the motion shorter")
    cap = limit("SPINUP_MAX_BVH_SECONDS", int(MAX_DURATION_S))
    if n_frames * frame_time > cap:
        raise bvh_error(f"{n_frames} frames of {frame_time:g} s last {n_frames * frame_time:.0f} s, over the limit of "
                        f"{cap} s; set SPINUP_MAX_BVH_SECONDS to raise it, or cut the motion shorter")

    names, channels = hp.names, hp.channels
    n_ch = sum(len(c) for c in channels)
    rows: list[list[str]] = []
    row_lines: list[int] = []
    for ln in range(row_start, len(lines)):
        toks = lines[ln].split()
        if toks:
            rows.append(toks)
            row_lines.append(ln + 1)
    if len(rows) < n_frames:
        msg = f"'Frames: {n_frames}' but only {len(rows)} frame rows"
        if rows and len(rows[-1]) != n_ch:
            msg += f", the last one with {len(rows[-1])} of {n_ch} values (file truncated?)"
        raise bvh_error(msg)
    for i in range(n_frames):
        if len(rows[i]) != n_ch:
            cut = " (file truncated?)" if i == len(rows) - 1 and cur.cut_mid_token else ""
            raise bvh_error(f"frame {i} (line {row_lines[i]}) has {len(rows[i])} values, "
                            f"expected {n_ch} (the channels of {len(names)} joints){cut}")
    if len(rows) > n_frames:
        raise bvh_error(f"'Frames: {n_frames}' but {len(rows)} frame rows (line {row_lines[n_frames]} onward is extra)")
    try:
        values = np.array(rows, dtype=np.float64).reshape(n_frames, n_ch)
    except ValueError:
        values = None
    if values is None or not np.isfinite(values).all():
        col_desc = [(names[j], c) for j in range(len(names)) for c in channels[j]]
        for i, r in enumerate(rows):
            for k, t in enumerate(r):
                try:
                    ok = bool(np.isfinite(float(t)))
                except ValueError:
                    ok = False
                if not ok:
                    jn, cn = col_desc[k]
                    raise bvh_error(f"frame {i} (line {row_lines[i]}) value {k + 1} is '{quote(t)}', "
                                    f"expected a finite number ({cn} of joint {quote(jn)})")
        raise bvh_error("frame values are not numbers")  # pragma: no cover  (the loop above finds it)

    return Bvh(
        names=tuple(names),
        parents=tuple(hp.parents),
        offsets=np.asarray(hp.offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(channels),
        end_parents=tuple(hp.end_parents),
        end_offsets=np.asarray(hp.end_offsets, dtype=np.float64).reshape(-1, 3),
        frame_time=frame_time,
        values=values,
    )


# ----------------------------------------------------------------------------- skeleton facts

# Nominal adult height in each unit; a file's unit is the one whose nominal height is nearest (log scale).
_UNIT_HEIGHTS = {"m": 1.7, "inches": 1.7 / 0.0254, "cm": 170.0, "mm": 1700.0}
_METERS_PER_UNIT = {"m": 1.0, "inches": 0.0254, "cm": 0.01, "mm": 0.001}


def guess_up_axis(bvh: Bvh) -> dict:
    """Up axis of the rest pose: the axis (with sign) along which the head is farthest from the hips.

    The head is the first joint named 'head' (case-insensitive), else the first whose name contains
    'head', else the End Site farthest from the root; the hips are the root joint.
    Returns {"up_axis": "+Z", "up_vector": [0, 0, 1], "head": name, "hips": name, "height": float,
    "units_guess": str, "meters_per_unit": float}; height is the rest pose's extent along the up axis,
    file units.
    """
    import numpy as np

    pos, ends = rest_pose(bvh.parents, bvh.offsets, bvh.end_parents, bvh.end_offsets)
    lower = [n.lower() for n in bvh.names]
    head_idx = next((j for j, n in enumerate(lower) if n == "head"), None)
    if head_idx is None:
        head_idx = next((j for j, n in enumerate(lower) if "head" in n), None)
    if head_idx is not None:
        head_name, head = bvh.names[head_idx], pos[head_idx]
    elif len(ends):
        e = int(np.argmax(np.linalg.norm(ends - pos[0], axis=1)))
        head_name, head = f"End Site of {bvh.names[bvh.end_parents[e]]}", ends[e]
    else:
        j = int(np.argmax(np.linalg.norm(pos - pos[0], axis=1)))
        head_name, head = bvh.names[j], pos[j]
    d = head - pos[0]
    axis = int(np.argmax(np.abs(d)))
    sign = 1 if d[axis] >= 0 else -1
    vec = [0, 0, 0]
    vec[axis] = sign
    allpts = np.concatenate([pos, ends], axis=0)
    height = float(allpts[:, axis].max() - allpts[:, axis].min())
    if height > 0:
        unit = min(_UNIT_HEIGHTS, key=lambda u: abs(np.log(height / _UNIT_HEIGHTS[u])))
    else:
        unit = "unknown"
    return {
        "up_axis": ("+" if sign > 0 else "-") + "XYZ"[axis],
        "up_vector": vec,
        "head": head_name,
        "hips": bvh.names[0],
        "height": height,
        "units_guess": unit,
        "meters_per_unit": _METERS_PER_UNIT.get(unit),
    }

