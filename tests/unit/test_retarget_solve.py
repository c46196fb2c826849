"""tasks.motion.retarget_solve: direction-matching retargeting onto a synthetic 22-bone pixel rig."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spinup.errors import InputError
from tasks.motion.bvh import parse_bvh
from tasks.motion.consistency import consistency
from tasks.motion.kinematics import forward_kinematics
from tasks.motion.quaternions import matrix_to_quat, quat_between, quat_mul
from tasks.motion.read_motion import motion_arrays
from tasks.motion.retarget_solve import pose_target, resample, retarget

MOTIONS = Path(__file__).resolve().parents[2] / "examples" / "motions"
SIDES = (("Left", 1.0), ("Right", -1.0))
ORDER = ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"] + [
    f"{s}{b}" for s, _ in SIDES for b in ("Shoulder", "Arm", "ForeArm", "Hand")] + [
    f"{s}{b}" for s, _ in SIDES for b in ("UpLeg", "Leg", "Foot", "ToeBase")]
FEET = [ORDER.index(f"{s}{b}") for s, _ in SIDES for b in ("Foot", "ToeBase")]


# ----------------------------------------------------------------------------- synthetic rigs and sources


def make_rig(arm_deg: float = 30.0, cx: float = 256.0, foot_z: float = 20.0) -> dict:
    """A rig.json dict: 22 bones, pixel frame (y up, facing +z), ~400 px tall, arms arm_deg below horizontal."""
    bones = {}

    def add(name, parent, head, tail):
        bones[name] = {"name": name, "parent": parent, "head": [float(v) for v in head], "tail": [float(v) for v in tail]}

    add("Hips", None, (cx, 236, 0), (cx, 266, 0))
    y = 266.0
    for name, parent, length in (("Spine", "Hips", 30), ("Spine1", "Spine", 30), ("Spine2", "Spine1", 30),
                                 ("Neck", "Spine2", 30), ("Head", "Neck", 70)):
        add(name, parent, (cx, y, 0), (cx, y + length, 0))
        y += length if name != "Head" else 0
    a = np.radians(arm_deg)
    for s, sx in SIDES:
        sh = np.array([cx + 10 * sx, 346.0, 0])
        arm = sh + [30 * sx, 0, 0]
        d = np.array([np.cos(a) * sx, -np.sin(a), 0])
        add(f"{s}Shoulder", "Spine2", sh, arm)
        add(f"{s}Arm", f"{s}Shoulder", arm, arm + 60 * d)
        add(f"{s}ForeArm", f"{s}Arm", arm + 60 * d, arm + 115 * d)
        add(f"{s}Hand", f"{s}ForeArm", arm + 115 * d, arm + 135 * d)
        x = cx + 25 * sx
        add(f"{s}UpLeg", "Hips", (x, 226, 0), (x, 146, 0))
        add(f"{s}Leg", f"{s}UpLeg", (x, 146, 0), (x, 66, 0))
        add(f"{s}Foot", f"{s}Leg", (x, 66, 0), (x, 56, foot_z))
        add(f"{s}ToeBase", f"{s}Foot", (x, 56, foot_z), (x, 56, 2 * foot_z))
    return {"format": "spinup.rig/1", "side": 512, "bones": [bones[n] for n in ORDER]}


def rest_of(rig: dict) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([b["head"] for b in rig["bones"]]), np.array([b["tail"] for b in rig["bones"]]))


def source_from_rig(rig: dict, frames: int = 1, unit: float = 0.1, fps: float = 30.0, prefix: str = "",
                    names: list[str] | None = None) -> dict:
    """motion.npz-like arrays: one joint at each rig bone head (scaled by unit), End Sites at leaf tails, Y-up."""
    heads, tails = rest_of(rig)
    heads, tails = heads * unit, tails * unit
    bnames = [b["name"] for b in rig["bones"]]
    parents = [bnames.index(b["parent"]) if b["parent"] else -1 for b in rig["bones"]]
    offsets = np.array([heads[j] - (heads[p] if p >= 0 else 0) for j, p in enumerate(parents)])
    leaves = [j for j in range(len(bnames)) if j not in parents]
    rot = np.zeros((frames, len(bnames), 4))
    rot[..., 0] = 1
    return {"names": np.array(names or [prefix + n for n in bnames]), "parents": np.array(parents),
            "offsets": offsets, "rotations": rot, "translations": np.repeat(offsets[None], frames, 0),
            "end_parents": np.array(leaves), "end_offsets": tails[leaves] - heads[leaves],
            "frame_time": np.array(1.0 / fps)}


def axis_quat(axis, deg) -> np.ndarray:
    """(..., 4) rotation about a unit axis by deg degrees (broadcasting over deg)."""
    h = np.radians(np.asarray(deg, float))[..., None] / 2
    return np.concatenate([np.cos(h), np.sin(h) * np.asarray(axis, float)], axis=-1)


def set_rot(src: dict, joint: str, q) -> None:
    src["rotations"][:, list(src["names"]).index(joint)] = q


def angle(a, b) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1, 1)))


def bone_dir(r, name: str) -> np.ndarray:
    i = r.bones.index(name)
    return r.tails[:, i] - r.heads[:, i]


def transformed(src: dict, P: np.ndarray) -> dict:
    """The same motion expressed in axes rotated by P (3, 3): offsets, translations, rotations conjugated."""
    q = matrix_to_quat(P)
    qc = q * [1, -1, -1, -1]
    out = dict(src)
    out["offsets"] = src["offsets"] @ P.T
    out["end_offsets"] = src["end_offsets"] @ P.T
    out["translations"] = src["translations"] @ P.T
    out["rotations"] = quat_mul(quat_mul(q, src["rotations"]), qc)
    return out


# ----------------------------------------------------------------------------- (a) identity


def test_same_rest_and_identity_motion_reproduce_the_rest_pose():
    rig = make_rig(30)
    r = retarget(source_from_rig(rig, frames=4), rig, fps=30)
    heads, tails = rest_of(rig)
    # the root carries orientation, not a direction; the chain ends (head, hands, toes) follow their
    # joint's rotation: every other bone is compared
    ends = [ORDER.index(b) for b in ("Head", "LeftHand", "RightHand", "LeftToeBase", "RightToeBase")]
    assert r.table == "mixamo" and not r.mapped[0] and r.bones == tuple(ORDER)
    assert not r.mapped[ends].any() and np.delete(r.mapped, [0] + ends).all()
    assert np.allclose(r.rotations, [1, 0, 0, 0], atol=1e-12)
    assert np.allclose(r.heads, heads, atol=1e-9) and np.allclose(r.tails, tails, atol=1e-9)
    assert np.allclose(r.hips, heads[0], atol=1e-9) and r.scale == pytest.approx(10.0)
    assert r.consistency["overall"]["max"] < 1e-6


# ----------------------------------------------------------------------------- (b) rest-angle independence


@pytest.mark.parametrize("rest_deg", [0.0, 30.0, 60.0])
def test_arm_lowered_90_degrees_points_down_whatever_the_target_rest(rest_deg):
    src = source_from_rig(make_rig(0), frames=2)  # a T-pose source
    set_rot(src, "LeftArm", np.stack([[1, 0, 0, 0], axis_quat([0, 0, 1], -90)]))
    set_rot(src, "RightArm", np.stack([[1, 0, 0, 0], axis_quat([0, 0, 1], 90)]))
    r = retarget(src, make_rig(rest_deg), fps=30)
    for s, sx in SIDES:
        for b in ("Arm", "ForeArm", "Hand"):
            d = bone_dir(r, s + b)
            assert angle(d[0], [sx, 0, 0]) < 1e-6  # the T-pose start: horizontal whatever the drawing
            assert angle(d[1], [0, -1, 0]) < 1e-6  # 90° from the T direction, straight down
            assert angle(d[1], [sx, 0, 0]) == pytest.approx(90.0, abs=1e-6)
    assert r.consistency["groups"]["arms"]["max"] < 1e-6


def test_twist_comes_from_the_source():
    src = source_from_rig(make_rig(0), frames=2)
    set_rot(src, "LeftArm", np.stack([[1, 0, 0, 0], axis_quat([1, 0, 0], 90)]))  # roll about the arm
    r = retarget(src, make_rig(30), fps=30)
    i = r.bones.index("LeftArm")
    A = quat_between([np.cos(np.radians(30)), -0.5, 0], [1, 0, 0])  # target rest -> source rest
    twist = quat_mul(r.rotations[1, i], A * [1, -1, -1, -1])  # D A^-1 = Q: the source's roll
    assert np.allclose(np.abs(np.sum(twist * axis_quat([1, 0, 0], 90))), 1.0, atol=1e-9)


# ----------------------------------------------------------------------------- (c) source axes


def wavy(src: dict, seed: int = 0) -> dict:
    """Give every joint a smooth random rotation and the root a drifting translation."""
    rng = np.random.default_rng(seed)
    F, J = src["rotations"].shape[:2]
    t = np.linspace(0, 1, F)[:, None]
    axes = rng.normal(size=(J, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    deg = 25 * np.sin(2 * np.pi * (t * rng.uniform(0.5, 2, J) + rng.uniform(0, 1, J)))
    src["rotations"] = axis_quat(axes[None], deg)
    src["translations"] = src["translations"].copy()
    src["translations"][:, 0] += np.concatenate([t * 3, 0.3 * np.sin(6 * t), t * -2], axis=1)
    return src


@pytest.mark.parametrize("P", [
    np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]),    # Z-up, facing -y (the FAIR files)
    np.array([[-1, 0, 0], [0, 1, 0], [0, 0, -1]]),   # Y-up, facing -z
    np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]]),     # Z-up, facing +x
], ids=["zup", "yup-back", "zup-x"])
def test_source_axes_do_not_change_the_result(P):
    rig = make_rig(30)
    src = wavy(source_from_rig(make_rig(0), frames=40))
    a = retarget(src, rig, fps=30)
    b = retarget(transformed(src, P.astype(float)), rig, fps=30)
    assert not np.allclose(b.axes, np.eye(3))
    for k in ("heads", "tails", "rotations", "hips"):
        assert np.allclose(getattr(a, k), getattr(b, k), atol=1e-8), k


# ----------------------------------------------------------------------------- (d) resampling


def test_resampling_keeps_the_pose_at_shared_times():
    rig = make_rig(30)
    src = wavy(source_from_rig(make_rig(0), frames=121, fps=120), seed=1)
    r120 = retarget(src, rig, fps=120, facing="rest")
    r30 = retarget(src, rig, fps=30, facing="rest")
    assert len(r120.times) == 121 and len(r30.times) == 31
    assert np.allclose(r30.times, r120.times[::4])
    for k in ("heads", "tails", "rotations", "hips", "src_dirs"):
        assert np.allclose(getattr(r30, k), getattr(r120, k)[::4], atol=1e-9, equal_nan=True), k
    part = retarget(src, rig, fps=30, start_s=0.25, end_s=0.75, facing="rest")
    assert np.allclose(part.times, np.arange(0.25, 0.751, 1 / 30))
    assert np.allclose(part.rotations, r120.rotations[30:91:4], atol=1e-9)


def test_resample_interpolates_between_frames():
    src = source_from_rig(make_rig(0), frames=2, fps=1)
    set_rot(src, "LeftArm", np.stack([axis_quat([0, 0, 1], 0), axis_quat([0, 0, 1], 40)]))
    src["translations"][1, 0] += [2.0, 0, 0]
    times, rot, trans = resample(src, fps=4)
    assert np.allclose(times, [0, 0.25, 0.5, 0.75, 1.0])
    assert np.allclose(rot[2, list(src["names"]).index("LeftArm")], axis_quat([0, 0, 1], 20))
    assert np.allclose(trans[1, 0] - trans[0, 0], [0.5, 0, 0])
    for bad in (dict(fps=0), dict(fps=30, start_s=-1), dict(fps=30, start_s=0.5, end_s=0.2), dict(fps=30, end_s=5)):
        with pytest.raises(InputError):
            resample(src, **bad)


# ----------------------------------------------------------------------------- (e) feet and root motion


def lowest_foot(r) -> np.ndarray:
    return np.minimum(r.heads[:, FEET, 1].min(1), r.tails[:, FEET, 1].min(1))


def test_feet_stay_on_the_ground_walking_in_place_and_leave_it_jumping():
    rig = make_rig(30)
    F = 60
    src = source_from_rig(make_rig(0), frames=F)
    phase = np.sin(np.linspace(0, 4 * np.pi, F))
    lift = np.clip(phase, 0, None) * 40
    for side, a in (("Left", lift), ("Right", np.clip(-phase, 0, None) * 40)):  # knee up, foot kept flat
        set_rot(src, f"{side}UpLeg", axis_quat([1, 0, 0], -a))
        set_rot(src, f"{side}Leg", axis_quat([1, 0, 0], 2 * a))
        set_rot(src, f"{side}Foot", axis_quat([1, 0, 0], -a))
    walk = retarget(src, rig, fps=30)
    assert np.allclose(lowest_foot(walk), 56.0, atol=1e-9)
    assert np.ptp(walk.hips[:, 1]) < 1e-9  # one foot always planted, the other lifts: no bobbing

    jump = source_from_rig(make_rig(0), frames=F)
    bump = np.clip(np.sin(np.linspace(-np.pi / 2, 2.5 * np.pi, F)), 0, None) * 2.0  # source units
    jump["translations"][:, 0, 1] += bump
    jump["translations"][:, 0, 0] += np.linspace(0, 3, F)  # and travel to the left
    r = retarget(jump, rig, fps=30)
    assert np.allclose(lowest_foot(r), 56.0 + r.scale * bump, atol=1e-9)
    assert lowest_foot(r).min() >= 56.0 - 1e-9 and lowest_foot(r).max() > 56 + 15
    assert np.allclose(r.hips[:, 0] - r.hips[0, 0], r.scale * np.linspace(0, 3, F))


def test_pose_target_applies_world_deltas_about_bone_heads():
    rig = make_rig(30)
    heads0, tails0 = rest_of(rig)
    D = np.zeros((1, 22, 4))
    D[..., 0] = 1
    i = ORDER.index("LeftArm")
    D[0, i] = D[0, i + 1] = D[0, i + 2] = axis_quat([0, 0, 1], 30)  # raise the whole arm to horizontal
    heads, tails = pose_target(rig, D, heads0[:1])
    assert np.allclose(tails[0, i + 2], heads0[i] + [135, 0, 0])
    assert np.allclose(heads[0, :i], heads0[:i]) and np.allclose(tails[0, i + 3:], tails0[i + 3:])


def test_consistency_reports_groups():
    F, B = 3, len(ORDER)
    heads = np.zeros((F, B, 3))
    tails = np.tile([0.0, 1.0, 0.0], (F, B, 1))
    dirs = tails.copy()
    dirs[:, ORDER.index("LeftArm")] = [1.0, 1.0, 0.0]  # 45° off
    mapped = np.ones(B, bool)
    mapped[ORDER.index("Spine1")] = False
    c = consistency(dirs, heads, tails, mapped, tuple(ORDER))
    assert c["groups"]["arms"]["max"] == pytest.approx(45.0) and c["groups"]["arms"]["mean"] == pytest.approx(45 / 8)
    assert c["groups"]["legs"]["max"] == 0 and c["groups"]["spine"]["bones"] == 4 and "Spine1" not in c["bones"]
    assert c["overall"]["mean"] == pytest.approx(45 / 21)


# ----------------------------------------------------------------------------- (f) bundled motions

# Independent check: source segments by name and the expected axis change, measured against the output.
FAIR_SEGMENTS = {f"{s}{a}": (f"{s}{a}", f"{s}{b}") for s, _ in SIDES for a, b in (
    ("Arm", "ForeArm"), ("ForeArm", "Hand"), ("UpLeg", "Leg"), ("Leg", "Foot"), ("Shoulder", "Arm"), ("Foot", "ToeBase"))}
FAIR_SEGMENTS.update({"Spine": ("Spine", "Spine1"), "Spine2": ("Spine2", "Neck"), "Neck": ("Neck", "Head")})
CMU_SEGMENTS = {f"{s}{a}": (f"{s}{x}", f"{s}{y}") for s, _ in SIDES for a, x, y in (
    ("Arm", "Shoulder", "Elbow"), ("ForeArm", "Elbow", "Wrist"), ("UpLeg", "Hip", "Knee"), ("Leg", "Knee", "Ankle"),
    ("Shoulder", "Collar", "Shoulder"), ("Foot", "Ankle", "Toe"))}
CMU_SEGMENTS.update({"Spine": ("lowerback", "Chest"), "Spine1": ("Chest", "Chest2"), "Neck": ("Neck", "Head")})
BUNDLED = {"dab": ("fair", FAIR_SEGMENTS, [[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
           "jumping": ("fair", FAIR_SEGMENTS, [[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
           "wave_hello": ("fair", FAIR_SEGMENTS, [[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
           "zombie": ("fair", FAIR_SEGMENTS, [[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
           "jumping_jacks": ("cmu_animated_drawings", CMU_SEGMENTS, np.eye(3)),
           # the head-down ab3 clip: jumping_jacks rolled 360° about the viewing axis (tasks/motion/cartwheel.py)
           "cartwheel": ("cmu_animated_drawings", CMU_SEGMENTS, np.eye(3))}
GROUP = {"Shoulder": "arms", "Arm": "arms", "Hand": "arms", "Leg": "legs", "Foot": "legs", "Spine": "spine", "Neck": "spine"}
# docs/rig-retarget-render.md: the independent check gives <= 2e-6 degrees on every bundled motion (the float64
# arccos floor; any real error is orders above it). Every bone on every frame is held to 5x that, not only the mean.
WORST_DEG = 1e-5


def independent_consistency(bvh, r, segments, M) -> dict:
    pos, _ = forward_kinematics(bvh.parents, bvh.local_rotations(), bvh.local_translations())
    names = list(bvh.names)
    out: dict[str, list[float]] = {}
    for bone, (a, b) in segments.items():
        src = (pos[:, names.index(b)] - pos[:, names.index(a)]) @ np.asarray(M, float).T
        ang = angle(src, bone_dir(r, bone))
        group = next(g for w, g in GROUP.items() if w in bone)
        out.setdefault(group, []).extend(ang.tolist())
    return {g: (float(np.mean(v)), float(np.max(v))) for g, v in out.items()}


def test_bundled_motions_map_fully_and_retarget_consistently():
    assert sorted(p.stem for p in MOTIONS.glob("*.bvh")) == sorted(BUNDLED)
    rig = make_rig(30)
    report = {}
    for stem, (table, segments, M) in BUNDLED.items():
        bvh = parse_bvh((MOTIONS / f"{stem}.bvh").read_bytes())
        motion = motion_arrays(bvh, 0, bvh.num_frames)
        r = retarget(motion, rig, fps=1.0 / bvh.frame_time, facing="rest")  # native rate: frame k = source k
        assert r.table == table and r.mapped.sum() == 16 and len(r.mapping) == 22, stem  # less root, 5 chain ends
        faced = retarget(motion, rig, fps=1.0 / bvh.frame_time)  # default: face the camera at the start
        left = faced.heads[0, ORDER.index("LeftUpLeg")] - faced.heads[0, ORDER.index("RightUpLeg")]
        assert np.degrees(np.arctan2(abs(left[2]), left[0])) < 25, stem
        assert len(r.times) == bvh.num_frames and r.consistency["frames"] == bvh.num_frames, stem  # speed: make bench
        assert np.allclose(r.axes, M)
        c = r.consistency
        assert c["overall"]["mean"] <= 3.0 and all(g["mean"] <= 3.0 for g in c["groups"].values() if g["bones"]), (stem, c)  # goal
        assert c["overall"]["max"] <= WORST_DEG and all(b["max"] <= WORST_DEG for b in c["bones"].values()), (stem, c)
        ind = independent_consistency(bvh, r, segments, M)
        assert all(mean <= 3.0 and worst <= WORST_DEG for mean, worst in ind.values()), (stem, ind)
        report[stem] = ind
        assert lowest_foot(r).min() >= 56.0 - 1e-9 and 0.5 < r.scale / 7.5 < 1.5 or stem in ("jumping_jacks", "cartwheel")
    print(report)


def test_unknown_rig_or_bad_time_range_is_an_input_error():
    rig = make_rig(30)
    src = source_from_rig(rig, frames=2)
    with pytest.raises(InputError, match="rig lacks bones Head"):
        retarget(src, {"bones": [b for b in rig["bones"] if b["name"] != "Head"]}, fps=30)
    with pytest.raises(InputError, match="time range"):
        retarget(src, rig, fps=30, start_s=2.0)


def test_unmapped_optional_bone_follows_its_parent_and_user_mapping_applies():
    src = wavy(source_from_rig(make_rig(0), frames=10, prefix="mixamorig:"), seed=2)
    r = retarget(src, make_rig(30), mapping={"LeftHand": None, "Spine1": None}, fps=30)
    assert r.table == "mixamo+user" and r.mapping["LeftArm"] == "mixamorig:LeftArm" and "LeftHand" not in r.mapping
    for bone, parent in (("LeftHand", "LeftForeArm"), ("Spine1", "Spine")):
        i, p = r.bones.index(bone), r.bones.index(parent)
        assert not r.mapped[i] and np.isnan(r.src_dirs[:, i]).all()
        assert np.allclose(r.rotations[:, i], r.rotations[:, p])
    # 22 less the root, the two unmapped bones and the four chain ends that follow rotations
    assert "LeftHand" not in r.consistency["bones"] and r.consistency["overall"]["bones"] == 15


@pytest.mark.parametrize("name, group", [("LeftUpLeg", "legs"), ("RightForeArm", "arms"), ("Hips", "spine"),
                                         ("Head", "head"), ("right_hip_b", "legs"), ("left_elbow2", "arms"),
                                         ("hip", "spine"), ("torso", "spine"), ("left_ear", "head"),
                                         ("tail", "spine"), ("right_foot_f", "legs"), ("left_hand3", "arms")])
def test_bones_of_bipeds_and_joint_trees_fall_in_their_groups(name, group):
    from tasks.motion.consistency import bone_group

    assert bone_group(name) == group
