"""tasks.motion.skeleton_map: built-in tables, name similarity, bone ends, user mappings, errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from spinup.errors import InputError
from tasks.motion.bvh import parse_bvh
from tasks.motion.kinematics import rest_pose
from tasks.motion.skeleton_map import REQUIRED, TARGET_BONES, load_mapping, map_skeleton, source_ends

MOTIONS = Path(__file__).resolve().parents[2] / "examples" / "motions"
LR = (("Left", "L", "l"), ("Right", "R", "r"))


def sided(*patterns: str) -> list[str]:
    """Expand {S} (Left/Right), {C} (L/R) and {s} (l/r) over both sides."""
    return [p.format(S=S, C=C, s=s) for S, C, s in LR for p in patterns]


MIXAMO = ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head", "HeadTop_End"] + sided(
    "{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand", "{S}HandMiddle1", "{S}UpLeg", "{S}Leg", "{S}Foot",
    "{S}ToeBase", "{S}Toe_End")
CGSPEED = ["Hips", "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head"] + sided(
    "{C}HipJoint", "{S}UpLeg", "{S}Leg", "{S}Foot", "{S}ToeBase", "{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand",
    "{S}FingerBase", "{S}HandIndex1", "{C}Thumb")
ASF = ["root", "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head"] + sided(
    "{s}hipjoint", "{s}femur", "{s}tibia", "{s}foot", "{s}toes", "{s}clavicle", "{s}humerus", "{s}radius", "{s}wrist",
    "{s}hand", "{s}fingers", "{s}thumb")
ROKOKO = ["Hips", "Spine1", "Spine2", "Spine3", "Spine4", "Neck", "Head"] + sided(
    "{S}Thigh", "{S}Shin", "{S}Foot", "{S}Toe", "{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand")
UNREAL = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head"] + [
    p.format(s=s) for s in "lr" for p in ("clavicle_{s}", "upperarm_{s}", "upperarm_twist_01_{s}", "lowerarm_{s}",
                                          "hand_{s}", "thumb_01_{s}", "middle_01_{s}", "thigh_{s}", "calf_{s}",
                                          "foot_{s}", "ball_{s}")]
BIPED = ["Bip01", "Bip01 Pelvis", "Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2", "Bip01 Neck", "Bip01 Head",
         "Bip01 HeadNub"] + sided("Bip01 {C} Clavicle", "Bip01 {C} UpperArm", "Bip01 {C} Forearm", "Bip01 {C} Hand",
                                  "Bip01 {C} Finger0", "Bip01 {C} Thigh", "Bip01 {C} Calf", "Bip01 {C} Foot",
                                  "Bip01 {C} Toe0")


def bvh(stem: str):
    return parse_bvh((MOTIONS / f"{stem}.bvh").read_bytes())


@pytest.mark.parametrize("names, table, expect", [
    (MIXAMO, "mixamo", {"Spine2": "Spine2", "LeftShoulder": "LeftShoulder", "RightToeBase": "RightToeBase"}),
    (CGSPEED, "cmu", {"Spine": "LowerBack", "Spine2": "Spine1", "Neck": "Neck1", "LeftUpLeg": "LeftUpLeg",
                      "LeftShoulder": "LeftShoulder", "LeftArm": "LeftArm"}),
    (ASF, "cmu_asf", {"Hips": "root", "Spine2": "thorax", "Neck": "lowerneck", "LeftUpLeg": "lfemur",
                      "RightLeg": "rtibia", "LeftShoulder": "lclavicle", "RightHand": "rwrist", "LeftToeBase": "ltoes"}),
    (ROKOKO, "rokoko", {"Spine": "Spine1", "Spine2": "Spine4", "LeftUpLeg": "LeftThigh", "RightLeg": "RightShin",
                        "LeftToeBase": "LeftToe"}),
    (UNREAL, "similarity", {"Hips": "pelvis", "Spine": "spine_01", "Spine1": "spine_02", "Spine2": "spine_03",
                            "Neck": "neck_01", "LeftShoulder": "clavicle_l", "LeftArm": "upperarm_l",
                            "RightForeArm": "lowerarm_r", "RightHand": "hand_r", "LeftUpLeg": "thigh_l",
                            "LeftLeg": "calf_l", "RightToeBase": "ball_r"}),
    (BIPED, "similarity", {"Hips": "Bip01 Pelvis", "Spine2": "Bip01 Spine2", "Head": "Bip01 Head",
                           "LeftShoulder": "Bip01 L Clavicle", "RightArm": "Bip01 R UpperArm",
                           "LeftForeArm": "Bip01 L Forearm", "RightUpLeg": "Bip01 R Thigh",
                           "LeftLeg": "Bip01 L Calf", "LeftToeBase": "Bip01 L Toe0"}),
], ids=["mixamo", "cmu-cgspeed", "cmu-asf", "rokoko", "unreal", "biped"])
def test_known_skeletons_map_fully(names, table, expect):
    m = map_skeleton(names)
    assert m.table == table
    assert set(m.joints) == set(TARGET_BONES), set(TARGET_BONES) - set(m.joints)
    assert {k: m.joints[k] for k in expect} == expect
    assert len(set(m.joints.values())) == 22 and all(names[m.index[b]] == j for b, j in m.joints.items())


@pytest.mark.parametrize("prefix", ["mixamorig:", "mixamorig1:", "mixamorig_", "Armature|mixamorig:"])
def test_mixamo_prefixes(prefix):
    names = [prefix + n for n in MIXAMO]
    m = map_skeleton(names)
    assert m.table == "mixamo" and len(m.joints) == 22
    assert m.joints["LeftForeArm"] == prefix + "LeftForeArm"


def test_bundled_files_pick_their_tables_and_span_the_right_joints():
    fair = bvh("dab")
    m = map_skeleton(fair.names)
    assert m.table == "fair" and len(m.joints) == 22 and "Spine3" not in m.joints.values()
    ends = source_ends(fair.names, fair.parents, fair.end_parents, *rest_pose(fair.parents, fair.offsets,
                       fair.end_parents, fair.end_offsets), m.index)
    J = len(fair.names)
    assert fair.names[ends["Spine2"]] == "Neck"  # spans Spine3
    assert fair.names[ends["LeftHand"]] == "LeftHandEnd" and fair.names[ends["LeftArm"]] == "LeftForeArm"
    assert ends["Head"] >= J and ends["LeftToeBase"] >= J  # End Sites

    cmu = bvh("jumping_jacks")
    m = map_skeleton(cmu.names)
    assert m.table == "cmu_animated_drawings" and len(m.joints) == 22
    assert m.joints["LeftArm"] == "LeftShoulder" and m.joints["LeftShoulder"] == "LeftCollar"
    assert m.joints["LeftUpLeg"] == "LeftHip" and m.joints["Spine2"] == "Chest2"
    ends = source_ends(cmu.names, cmu.parents, cmu.end_parents, *rest_pose(cmu.parents, cmu.offsets,
                       cmu.end_parents, cmu.end_offsets), m.index)
    assert ends["Hips"] == -1  # Hips -> lowerback has zero length: the bone follows the joint's rotation
    assert cmu.names[ends["LeftHand"]] == "LFingers"  # walks through the zero-length lhand, not the thumb
    assert cmu.names[ends["Spine2"]] == "Neck"  # spans the zero-length lowerneck


def test_unmapped_successor_points_at_the_child_along_the_chain():
    names = ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"]
    parents = [-1, 0, 1, 2, 3, 4]
    rest = [[0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0], [0, 4, 0], [0, 5, 0]]
    ends = source_ends(names, parents, [5], rest, [[0, 6, 0]], {"Hips": 0, "Spine": 1, "Spine2": 3, "Head": 5})
    assert ends == {"Hips": 1, "Spine": 2, "Spine2": 4, "Head": 6}


def test_unknown_names_give_a_one_line_error_listing_the_joints():
    names = [f"j{i}" for i in range(30)]
    with pytest.raises(InputError) as e:
        map_skeleton(names)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("retarget: cannot map bones ")
    assert all(b in msg for b in REQUIRED if b != "Hips") and "j1, j2" in msg and "mapping file" in msg
    assert "(29 in all)" in msg  # Hips fell back to the root joint j0


@pytest.mark.parametrize("suffix, text", [
    (".toml", 'LeftHand = "lhand"\nSpine1 = ""\n'),
    (".json", json.dumps({"mapping": {"LeftHand": "lhand", "Spine1": None}})),
    (".yaml", "LeftHand: lhand\nSpine1: null\n"),
])
def test_user_mapping_file_overrides(tmp_path, suffix, text):
    f = tmp_path / f"map{suffix}"
    f.write_text(text)
    user = load_mapping(f)
    assert user == {"LeftHand": "lhand", "Spine1": None}
    m = map_skeleton(bvh("jumping_jacks").names, user)
    assert m.table == "cmu_animated_drawings+user"
    assert m.joints["LeftHand"] == "lhand" and "Spine1" not in m.joints and m.joints["RightHand"] == "RightWrist"


def test_user_mapping_maps_an_unknown_skeleton(tmp_path):
    names = [f"j{i}" for i in range(22)]
    f = tmp_path / "map.toml"
    f.write_text("[mapping]\n" + "".join(f'{b} = "J{i}"\n' for i, b in enumerate(TARGET_BONES)))  # case-insensitive
    m = map_skeleton(names, load_mapping(f))
    assert m.joints == {b: f"j{i}" for i, b in enumerate(TARGET_BONES)} and m.index["Head"] == 5


def test_bad_user_mappings(tmp_path):
    names = bvh("jumping_jacks").names
    with pytest.raises(InputError, match="unknown target bones Tail"):
        map_skeleton(names, {"Tail": "Hips"})
    with pytest.raises(InputError, match="joints nose that this BVH"):
        map_skeleton(names, {"Head": "nose"})
    with pytest.raises(InputError, match="cannot map bones LeftArm of the target"):
        map_skeleton(names, {"LeftArm": None})
    bad = tmp_path / "bad.toml"
    bad.write_text("LeftHand = \n")
    with pytest.raises(InputError, match="does not parse"):
        load_mapping(bad)
    with pytest.raises(InputError, match="cannot read"):
        load_mapping(tmp_path / "missing.json")
