"""read_motion / tasks.motion.bvh: parsing, channel order, forward kinematics, validation, the task itself."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.motion.bvh import guess_up_axis, parse_bvh
from tasks.motion.kinematics import forward_kinematics, rest_pose
from tasks.motion.quaternions import quat_to_matrix
from tasks.motion.read_motion import ReadMotionParams, load_motion, read_motion

ROOT = Path(__file__).resolve().parents[2]
MOTIONS = ROOT / "examples" / "motions"
BVHS = sorted(MOTIONS.glob("*.bvh"))
FAIR = ["dab", "jumping", "wave_hello", "zombie"]
CMU = ["jumping_jacks"]
PNG = ROOT / "examples" / "drawings" / "garlic.png"

_CACHE: dict[Path, object] = {}


def parsed(path: Path):
    if path not in _CACHE:
        _CACHE[path] = parse_bvh(path.read_bytes())
    return _CACHE[path]


def header_counts(text: str) -> tuple[int, int, int]:
    """(joints, channels, frames) read off the file with plain regexes, independently of the parser."""
    joints = len(re.findall(r"^\s*(?:ROOT|JOINT)\s", text, re.M))
    channels = sum(int(n) for n in re.findall(r"CHANNELS\s+(\d+)", text))
    frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
    return joints, channels, frames


# ----------------------------------------------------------------------------- explicit matrices


def rx(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


AXIS_MATRIX = {"X": rx, "Y": ry, "Z": rz}


# ----------------------------------------------------------------------------- bundled files


@pytest.mark.parametrize("path", BVHS, ids=[p.stem for p in BVHS])
def test_bundled_files_parse_and_match_header(path):
    b = parsed(path)
    joints, channels, frames = header_counts(path.read_text())
    assert b.num_joints == joints
    assert sum(len(c) for c in b.channels) == channels
    assert b.num_frames == frames
    assert b.values.shape == (frames, channels)
    assert b.frame_time > 0
    assert b.parents[0] == -1 and all(0 <= p < j for j, p in enumerate(b.parents) if j)
    assert len(b.end_parents) == b.end_offsets.shape[0] > 0
    # first and last frame rows are read exactly
    rows = [l.split() for l in path.read_text().splitlines() if l.strip()][-frames:]
    np.testing.assert_array_equal(b.values[0], np.array(rows[0], dtype=float))
    np.testing.assert_array_equal(b.values[-1], np.array(rows[-1], dtype=float))


@pytest.mark.parametrize("path", BVHS, ids=[p.stem for p in BVHS])
def test_rest_pose_fk_is_summed_offsets(path):
    b = parsed(path)
    F = 3
    ident = np.zeros((F, b.num_joints, 4))
    ident[..., 0] = 1
    pos, wrot = forward_kinematics(b.parents, ident, b.offsets)
    for j in range(b.num_joints):
        expect, k = np.zeros(3), j
        while k >= 0:
            expect += b.offsets[k]
            k = b.parents[k]
        np.testing.assert_allclose(pos[:, j], np.broadcast_to(expect, (F, 3)), atol=1e-12)
    np.testing.assert_allclose(wrot, ident)
    joints_rest, ends_rest = rest_pose(b.parents, b.offsets, b.end_parents, b.end_offsets)
    np.testing.assert_allclose(joints_rest, pos[0])
    np.testing.assert_allclose(ends_rest, pos[0][list(b.end_parents)] + b.end_offsets)


@pytest.mark.parametrize("stem,up", [(s, "+Z") for s in FAIR] + [(s, "+Y") for s in CMU])
def test_up_axis_guess(stem, up):
    info = guess_up_axis(parsed(MOTIONS / f"{stem}.bvh"))
    assert info["up_axis"] == up
    assert info["head"] == "Head" and info["hips"] == "Hips"
    assert info["height"] > 0


def test_cmu_mixed_rotation_orders_are_kept():
    b = parsed(MOTIONS / "jumping_jacks.bvh")
    orders = {b.names[j]: b.rotation_order(j) for j in range(b.num_joints)}
    assert orders["Hips"] == "ZYX" and orders["LeftShoulder"] == "ZXY"
    assert b.channels[0][:3] == ("Xposition", "Yposition", "Zposition")
    fair = parsed(MOTIONS / "dab.bvh")
    assert fair.rotation_order(0) == "XYZ"


def test_fk_of_bundled_file_matches_matrix_fk():
    b = parsed(MOTIONS / "jumping_jacks.bvh").sliced(0, 5)
    pos, wrot = forward_kinematics(b.parents, b.local_rotations(), b.local_translations())
    expect = matrix_fk_from_values(b)
    np.testing.assert_allclose(pos, expect, atol=1e-9)
    assert np.allclose(np.linalg.norm(wrot, axis=-1), 1)


# ----------------------------------------------------------------------------- synthetic files


def two_joint_bvh(order: str, angles: dict[str, float], child=(1.0, 2.0, 3.0), root_pos=(0.5, -1.0, 2.0)) -> str:
    chans = " ".join(f"{a}rotation" for a in order)
    vals = " ".join(str(v) for v in root_pos) + " " + " ".join(str(angles[a]) for a in order)
    return (
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
        f"  CHANNELS 6 Xposition Yposition Zposition {chans}\n"
        "  JOINT Child\n  {\n"
        f"    OFFSET {child[0]} {child[1]} {child[2]}\n"
        "    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n}\n"
        f"MOTION\nFrames: 1\nFrame Time: 0.04\n{vals} 0 0 0\n"
    )


def test_channel_order_matters():
    angles = {"X": 30.0, "Y": -50.0, "Z": 70.0}
    child = np.array([1.0, 2.0, 3.0])
    root = np.array([0.5, -1.0, 2.0])
    results = {}
    for order in ("ZYX", "XYZ"):
        b = parse_bvh(two_joint_bvh(order, angles))
        pos, _ = forward_kinematics(b.parents, b.local_rotations(), b.local_translations())
        results[order] = pos[0, 1]
    # hand-computed: channels c1 c2 c3 -> R = R_c1 R_c2 R_c3
    zyx = root + rz(70) @ ry(-50) @ rx(30) @ child
    xyz = root + rx(30) @ ry(-50) @ rz(70) @ child
    np.testing.assert_allclose(results["ZYX"], zyx, atol=1e-12)
    np.testing.assert_allclose(results["XYZ"], xyz, atol=1e-12)
    assert np.linalg.norm(zyx - xyz) > 0.5


def matrix_fk_from_values(b) -> np.ndarray:
    """Independent FK: build each local matrix by multiplying the listed channels' matrices in order."""
    F = b.values.shape[0]
    out = np.zeros((F, b.num_joints, 3))
    for f in range(F):
        c = 0
        world_r, world_p = [], []
        for j in range(b.num_joints):
            r, t = np.eye(3), b.offsets[j].copy()
            for name in b.channels[j]:
                v = b.values[f, c]
                c += 1
                if name.endswith("rotation"):
                    r = r @ AXIS_MATRIX[name[0]](v)
                else:
                    t["XYZ".index(name[0])] = v
            p = b.parents[j]
            if p < 0:
                world_r.append(r)
                world_p.append(t)
            else:
                world_r.append(world_r[p] @ r)
                world_p.append(world_p[p] + world_r[p] @ t)
        out[f] = world_p
    return out


def random_bvh(rng, n_joints=7, n_frames=6) -> tuple[str, list, list, list, np.ndarray]:
    """A random tree with random channel layouts; returns (text, parents, offsets, channels, values)."""
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, n_joints)]
    # make the tree depth-first ordered: children written right after their parent
    kids: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        kids.setdefault(p, []).append(j)
    order: list[int] = []

    def visit(j):
        order.append(j)
        for k in kids.get(j, []):
            visit(k)

    visit(0)
    new_index = {old: new for new, old in enumerate(order)}
    parents = [-1 if parents[o] < 0 else new_index[parents[o]] for o in order]
    offsets = rng.uniform(-3, 3, size=(n_joints, 3)).round(4)
    layouts = []
    for j in range(n_joints):
        rot = [f"{a}rotation" for a in rng.permutation(list("XYZ"))[: int(rng.integers(1, 4))]]
        if j == 0 or rng.random() < 0.3:
            pos = [f"{a}position" for a in rng.permutation(list("XYZ"))]
            chans = list(rng.permutation(pos + rot)) if j else pos + rot
        else:
            chans = rot
        layouts.append([str(c) for c in chans])
    n_ch = sum(len(c) for c in layouts)
    values = rng.uniform(-180, 180, size=(n_frames, n_ch)).round(5)
    lines = ["HIERARCHY"]

    def write(j, depth):
        ind = "\t" * depth
        lines.append(f"{ind}{'ROOT' if j == 0 else 'JOINT'} J{j}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET {offsets[j][0]} {offsets[j][1]} {offsets[j][2]}")
        lines.append(f"{ind}\tCHANNELS {len(layouts[j])} {' '.join(layouts[j])}")
        children = [k for k in range(n_joints) if parents[k] == j]
        for k in children:
            write(k, depth + 1)
        if not children:
            lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET 0 0 1", f"{ind}\t}}"])
        lines.append(f"{ind}}}")

    write(0, 0)
    lines += ["MOTION", f"Frames: {n_frames}", "Frame Time: 0.0333333"]
    lines += [" ".join(repr(float(v)) for v in row) for row in values]
    return "\n".join(lines) + "\n", parents, offsets, layouts, values


@pytest.mark.parametrize("seed", range(4))
def test_round_trip_random_skeleton(seed):
    rng = np.random.default_rng(seed)
    text, parents, offsets, layouts, values = random_bvh(rng)
    b = parse_bvh(text)
    assert list(b.parents) == parents
    assert [list(c) for c in b.channels] == layouts
    np.testing.assert_array_equal(b.offsets, offsets)
    np.testing.assert_array_equal(b.values, values)
    pos, wrot = forward_kinematics(b.parents, b.local_rotations(), b.local_translations())
    np.testing.assert_allclose(pos, matrix_fk_from_values(b), atol=1e-9)
    # world rotations agree with the matrix product too (checked on the last joint, first frame)
    j = b.num_joints - 1
    r = np.eye(3)
    chain = []
    k = j
    while k >= 0:
        chain.append(k)
        k = b.parents[k]
    cols = b.channel_columns
    for k in reversed(chain):
        for c, name in zip(cols[k], b.channels[k]):
            if name.endswith("rotation"):
                r = r @ AXIS_MATRIX[name[0]](values[0, c])
    np.testing.assert_allclose(quat_to_matrix(wrot[0, j]), r, atol=1e-9)


def test_whitespace_variants_parse_the_same():
    text = (MOTIONS / "jumping_jacks.bvh").read_text()
    ref = parse_bvh(text)
    messy = "\ufeff" + text.replace("\n", "\r\n").replace(" ", " \t  ").replace("MOTION", "\r\n\r\nMOTION") + "\r\n\r\n  \r\n"
    got = parse_bvh(messy.encode("utf-8"))
    assert got.names == ref.names and got.channels == ref.channels
    np.testing.assert_array_equal(got.values, ref.values)
    np.testing.assert_array_equal(got.offsets, ref.offsets)


def test_joint_with_no_channels_and_interleaved_channels():
    text = (
        "HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 3 Zposition Xposition Yposition\n"
        "JOINT A\n{\nOFFSET 1 0 0\nCHANNELS 0\nJOINT B\n{\nOFFSET 0 1 0\n"
        "CHANNELS 4 Yrotation Xposition Xrotation Zposition\nEnd Site\n{\nOFFSET 0 0 1\n}\n}\n}\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n3 1 2 90 7 0 8\n0 0 0 0 0 0 0\n"
    )
    b = parse_bvh(text)
    assert b.channels == (("Zposition", "Xposition", "Yposition"), (), ("Yrotation", "Xposition", "Xrotation", "Zposition"))
    t = b.local_translations()
    np.testing.assert_array_equal(t[0, 0], [1, 2, 3])
    np.testing.assert_array_equal(t[0, 2], [7, 1, 8])
    np.testing.assert_array_equal(t[1, 2], [0, 1, 0])
    q = b.local_rotations()
    np.testing.assert_allclose(quat_to_matrix(q[0, 2]), ry(90), atol=1e-12)
    np.testing.assert_allclose(q[:, 0], [[1, 0, 0, 0]] * 2)


# ----------------------------------------------------------------------------- malformed input


def assert_input_error(data, match: str | None = None) -> str:
    with pytest.raises(InputError) as ei:
        parse_bvh(data)
    msg = str(ei.value)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith("bvh: ")
    if match:
        assert re.search(match, msg), msg
    return msg


def test_truncated_files_raise_one_line_errors():
    data = (MOTIONS / "dab.bvh").read_bytes()
    motion_at = data.index(b"MOTION")
    cuts = [1, 5, 9, 17, 40, 200, 1000, 2500, motion_at - 3, motion_at, motion_at + 4, motion_at + 12,
            motion_at + 20, motion_at + 40, motion_at + 300]
    cuts += [int(f * len(data)) for f in (0.3, 0.5, 0.77, 0.9, 0.99)]
    messages = set()
    for cut in cuts:
        messages.add(assert_input_error(data[:cut]))
    # a cut inside the hierarchy names the joint left open
    assert any("unclosed '{' of joint" in m for m in messages), messages
    assert any("but only" in m for m in messages), messages
    # every single byte offset inside the hierarchy of the small CMU file
    small = (MOTIONS / "jumping_jacks.bvh").read_bytes().replace(b"\n", b"\r\n")
    for cut in range(0, small.index(b"MOTION") + 40, 7):
        assert_input_error(small[:cut])


def test_truncated_hierarchy_names_open_joint():
    text = (MOTIONS / "dab.bvh").read_text()
    cut = re.search(r"JOINT LeftArm\s*\{\s*OFFSET", text).end()
    assert_input_error(text[:cut], r"file ends inside the HIERARCHY \(unclosed '\{' of joint LeftArm\)")
    assert_input_error(text[: cut - 6], r"file ends inside the HIERARCHY \(unclosed '\{' of joint LeftArm\)")
    assert_input_error(text[: text.index("JOINT LeftArm") + 8], r"unclosed '\{' of joint LeftShoulder\)")


def _rows(text: str):
    lines = text.splitlines()
    first_row = next(i for i, l in enumerate(lines) if l.strip().lower().startswith("frame time")) + 1
    return lines, first_row


def test_wrong_value_count():
    lines, r = _rows((MOTIONS / "dab.bvh").read_text())
    lines[r + 120] = " ".join(lines[r + 120].split()[:-3])
    assert_input_error("\n".join(lines), r"frame 120 \(line \d+\) has 81 values, expected 84 \(the channels of 27 joints\)")
    lines, r = _rows((MOTIONS / "dab.bvh").read_text())
    lines[r + 5] += " 1.0"
    assert_input_error("\n".join(lines), r"frame 5 .* has 85 values, expected 84")


def test_frame_count_mismatch():
    text = (MOTIONS / "jumping_jacks.bvh").read_text()
    assert_input_error(text.replace("Frames: 125", "Frames: 300"), r"'Frames: 300' but only 125 frame rows")
    assert_input_error(text.replace("Frames: 125", "Frames: 100"), r"'Frames: 100' but 125 frame rows")
    assert_input_error(text.replace("Frames: 125", "Frames: lots"), r"frame count 'lots' is not an integer")


@pytest.mark.parametrize("bad", ["abc", "1,5", "nan", "inf", "--3"])
def test_non_numeric_value(bad):
    lines, r = _rows((MOTIONS / "jumping_jacks.bvh").read_text())
    toks = lines[r + 7].split()
    toks[10] = bad
    lines[r + 7] = " ".join(toks)
    assert_input_error("\n".join(lines), rf"frame 7 \(line {r + 8}\) value 11 is '{re.escape(bad)}', expected a finite number")


@pytest.mark.parametrize("frame_time", ["0", "-0.03", "abc"])
def test_bad_frame_time(frame_time):
    text = (MOTIONS / "jumping_jacks.bvh").read_text().replace("Frame Time: .03333", f"Frame Time: {frame_time}")
    assert_input_error(text, "frame time")


@pytest.mark.parametrize(
    "data,match",
    [
        (b"", "empty file"),
        (b"  \n\r\n\t\n", "empty file"),
        (PNG.read_bytes(), "not a BVH file: binary data"),
        (b"ply\nformat ascii 1.0\n", "not a BVH file: starts with 'ply', expected 'HIERARCHY'"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Wrotation\n}\nMOTION\n", "unknown channel 'Wrotation'"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0\nCHANNELS 0\n}\n", r"'CHANNELS' in OFFSET of joint A is not a number"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation Xrotation\n}\n", "listed twice"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\n", "expected a MOTION section"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nJOINT A\n{\nOFFSET 0 0 0\n}\n}\nMOTION\nFrames: 0\nFrame Time: 1\n", "duplicate joint name 'A'"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\nROOT B\n{\nOFFSET 0 0 0\n}\n", "second ROOT"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\nMOTION\nFrame Time: 1\n", "expected 'Frames: <count>'"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 1\n", "file ends in the MOTION header"),
        ("HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nfoo\n}\n", "unexpected 'foo' in joint A"),
        ("HIERARCHY\nROOT A\n{\nCHANNELS 0\n}\n", "joint A has no OFFSET"),
    ],
    ids=["empty", "blank", "png", "ply", "channel", "offset", "twice", "nomotion", "dup", "roots", "frames", "header", "junk", "nooffset"],
)
def test_malformed_inputs(data, match):
    assert_input_error(data, match)


# ----------------------------------------------------------------------------- the task


def run_task(tmp_path: Path, path: Path, **params) -> Path:
    out = tmp_path / ("out_" + "_".join(f"{k}{v}" for k, v in params.items()) if params else "out")
    out.mkdir()
    read_motion(TaskContext(out=out), ReadMotionParams(**params), bvh=path)
    return out


@pytest.mark.parametrize("stem,up,fps", [("jumping_jacks", "+Y", 1 / 0.03333), ("dab", "+Z", 1 / 0.0333333)])
def test_task_writes_outputs(tmp_path, stem, up, fps):
    src = tmp_path / "object-without-suffix"
    src.write_bytes((MOTIONS / f"{stem}.bvh").read_bytes())
    out = run_task(tmp_path, src)
    b = parsed(MOTIONS / f"{stem}.bvh")
    F, J = b.num_frames, b.num_joints
    with np.load(out / "motion.npz", allow_pickle=False) as m:
        assert list(m["names"]) == list(b.names)
        assert m["parents"].tolist() == list(b.parents)
        assert m["offsets"].shape == (J, 3)
        assert m["rotations"].shape == (F, J, 4)
        np.testing.assert_allclose(np.linalg.norm(m["rotations"], axis=-1), 1)
        assert m["translations"].shape == (F, J, 3)
        np.testing.assert_array_equal(m["root_translation"], b.values[:, :3])
        assert m["has_translation"].tolist() == [True] + [False] * (J - 1)
        assert m["end_offsets"].shape == (len(b.end_parents), 3)
        assert m["frame_time"].shape == () and float(m["frame_time"]) == b.frame_time
        assert m["frame_range"].tolist() == [0, F]
        pos, _ = forward_kinematics(m["parents"], m["rotations"][:4], m["translations"][:4])
        np.testing.assert_allclose(pos, matrix_fk_from_values(b.sliced(0, 4)), atol=1e-9)
    loaded = load_motion(out)
    assert loaded["rotations"].shape == (F, J, 4) and loaded["names"].dtype.kind == "U"
    sk = json.loads((out / "skeleton.json").read_text())
    assert sk["names"] == list(b.names) and sk["parents"] == list(b.parents)
    assert sk["frame_count"] == F and sk["frame_range"] == [0, F]
    assert sk["frame_time"] == b.frame_time
    assert sk["fps"] == pytest.approx(fps)
    assert sk["duration"] == pytest.approx(F * b.frame_time)
    assert sk["up_axis"] == up
    assert sk["height"] > 0 and sk["units_guess"] in ("m", "cm", "mm", "inches")
    assert sk["joints"][0]["parent"] is None and len(sk["joints"]) == J


def test_task_output_is_deterministic(tmp_path):
    src = MOTIONS / "jumping_jacks.bvh"
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir()
    b.mkdir()
    read_motion(TaskContext(out=a), ReadMotionParams(), bvh=src)
    read_motion(TaskContext(out=b), ReadMotionParams(), bvh=src)
    for name in ("motion.npz", "skeleton.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    with zipfile.ZipFile(a / "motion.npz") as zf:
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in zf.infolist())


def test_task_frame_range(tmp_path):
    src = MOTIONS / "jumping_jacks.bvh"
    full = run_task(tmp_path, src)
    part = run_task(tmp_path, src, start=10, end=30)
    tail = run_task(tmp_path, src, start=120)
    with np.load(full / "motion.npz") as f, np.load(part / "motion.npz") as p, np.load(tail / "motion.npz") as t:
        np.testing.assert_array_equal(p["rotations"], f["rotations"][10:30])
        np.testing.assert_array_equal(p["root_translation"], f["root_translation"][10:30])
        assert p["frame_range"].tolist() == [10, 30]
        assert t["rotations"].shape[0] == 5
    sk = json.loads((part / "skeleton.json").read_text())
    assert sk["frame_count"] == 20 and sk["frame_range"] == [10, 30] and sk["source_frame_count"] == 125
    assert sk["duration"] == pytest.approx(20 * 0.03333)
    for params in ({"start": 125}, {"start": 10, "end": 10}, {"start": 20, "end": 5}, {"end": 126}):
        out = tmp_path / f"bad{len(list(tmp_path.iterdir()))}"
        out.mkdir()
        with pytest.raises(InputError) as ei:
            read_motion(TaskContext(out=out), ReadMotionParams(**params), bvh=src)
        assert "125 frames" in str(ei.value) and "\n" not in str(ei.value)


def test_task_rejects_bad_file(tmp_path):
    src = tmp_path / "bad"
    src.write_bytes(PNG.read_bytes())
    with pytest.raises(InputError):
        read_motion(TaskContext(out=tmp_path), ReadMotionParams(), bvh=src)


def test_params_are_documented_with_units():
    for name, f in ReadMotionParams.model_fields.items():
        assert f.description and "frames" in f.description, name
    with pytest.raises(ValidationError):
        ReadMotionParams(start=-1)
    with pytest.raises(ValidationError):
        ReadMotionParams(stride=2)
