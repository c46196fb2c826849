"""Non-biped joint trees (issue 17): any char_cfg tree, AnimatedDrawings retarget configs, the tree solve,
the quadruped default mapping, and retargeting that does not depend on the BVH's joint frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_retarget_solve import make_rig

from spinup.errors import InputError
from tasks.common.joint_tree import load_yaml, read_retarget_config, read_tree
from tasks.motion.bvh import parse_bvh
from tasks.motion.quaternions import quat_between, quat_conj, quat_mul, quat_rotate, unit
from tasks.motion.read_motion import motion_arrays
from tasks.motion.retarget_solve import retarget
from tasks.motion.tree_retarget import default_mapping, retarget_tree
from tasks.motion.tree_rig import tree_layout
from tasks.synth.critters import write_character

ROOT = Path(__file__).resolve().parents[2]
MOTIONS = ROOT / "examples" / "motions"
CHARS = ROOT / "examples" / "characters"
SIZES = {"pig": (480, 360), "bug": (400, 480)}
CONFIGS = {"pig": "four_legs.yaml", "bug": "six_arms.yaml"}


def motion(stem: str) -> dict:
    bvh = parse_bvh((MOTIONS / f"{stem}.bvh").read_bytes())
    return motion_arrays(bvh, 0, bvh.num_frames)


def flat_rig(kind: str) -> dict:
    """A tree rig.json dict straight from the shipped char_cfg.yaml (joints at depth 0, y up)."""
    t = read_tree(CHARS / kind / "char_cfg.yaml", SIZES[kind])
    h = SIZES[kind][1]
    j3 = {n: np.array([x + 0.5, h - y - 0.5, 0.0]) for n, (x, y) in t.locs.items()}
    return {"format": "spinup.rig/1", "side": 512, "tree": True, "bones": tree_layout(t.names, t.parents, j3, None)}


def test_shipped_fixtures_are_what_the_generator_writes(tmp_path):
    for kind in ("pig", "bug"):
        write_character(tmp_path / kind, kind)
        for f in ("char_cfg.yaml", CONFIGS[kind], "texture.png", "mask.png"):
            assert (tmp_path / kind / f).read_bytes() == (CHARS / kind / f).read_bytes(), (kind, f)


def test_any_joint_tree_is_read_with_names_and_parents():
    pig = read_tree(CHARS / "pig" / "char_cfg.yaml", SIZES["pig"])
    assert not pig.is_biped and len(pig.names) == 19 and pig.parents["left_knee_b"] == "left_hip_b"
    assert pig.names[0] == "root" and all(pig.names.index(pig.parents[n]) < pig.names.index(n) for n in pig.names[1:])
    bug = read_tree(CHARS / "bug" / "char_cfg.yaml", SIZES["bug"])
    assert {"left_elbow2", "right_hand3"} <= set(bug.names)


def test_a_cycle_or_two_roots_is_an_input_error():
    from tasks.common.joint_tree import tree_from_doc

    doc = {"skeleton": [{"name": "root", "loc": [1, 1], "parent": None}, {"name": "a", "loc": [2, 2], "parent": "b"},
                        {"name": "b", "loc": [3, 3], "parent": "a"}]}
    with pytest.raises(InputError, match="cycle"):
        tree_from_doc(doc, (10, 10), "joints")
    doc["skeleton"][1]["parent"] = None
    with pytest.raises(InputError, match="2 root"):
        tree_from_doc(doc, (10, 10), "joints")


def test_retarget_configs_load_tuples_safely():
    cfg = read_retarget_config(CHARS / "pig" / "four_legs.yaml")
    assert cfg.mapping["left_knee_f"] == ("LeftUpLeg", "LeftLeg") and cfg.profile
    assert cfg.root_offset["bvh_projection_bodypart_group_for_offset"] == "Lower Limbs"
    assert len(read_retarget_config(CHARS / "bug" / "six_arms.yaml").mapping) == 18
    assert load_yaml("a: !!python/tuple [x, y]\n", "t", "x") == {"a": ("x", "y")}
    with pytest.raises(InputError, match="malformed YAML"):  # no unsafe tags: objects are never built
        load_yaml("a: !!python/object/apply:os.system ['true']\n", "t", "x")


def test_joints_on_their_parent_get_no_bone_and_children_hang_off_the_parent():
    rig = flat_rig("pig")
    names = [b["name"] for b in rig["bones"]]
    assert "hip" not in names and names[0] == "root"  # hip sits on root, as AnimatedDrawings puts it
    parent = {b["name"]: b["parent"] for b in rig["bones"]}
    assert parent["torso"] == "root" and parent["left_knee_b"] == "left_hip_b" and parent["tail"] == "root"


@pytest.mark.parametrize("kind", ["pig", "bug"])
@pytest.mark.parametrize("stem", ["dab", "jumping_jacks", "zombie"])
@pytest.mark.parametrize("with_config", [True, False], ids=["config", "default"])
def test_every_driven_bone_points_where_its_source_bone_points(kind, stem, with_config):
    cfg = read_retarget_config(CHARS / kind / CONFIGS[kind]) if with_config else None
    r = retarget_tree(motion(stem), flat_rig(kind), cfg, fps=30)
    c = r.consistency
    assert r.mapped.sum() >= 8 and c["overall"]["mean"] < 1e-3 and c["overall"]["max"] < 1e-2
    assert all(v["mean"] < 3.0 for v in c["bones"].values())
    # the lowest point stays on the ground plane (jumps aside): never below it
    low = np.minimum(r.heads[..., 1], r.tails[..., 1]).min(1)
    assert low.min() > np.array([b["tail"][1] for b in flat_rig(kind)["bones"]]).min() - 1e-6


def test_six_arms_driven_by_one_arm_move_together():
    r = retarget_tree(motion("dab"), flat_rig("bug"), read_retarget_config(CHARS / "bug" / "six_arms.yaml"))
    d = {b: r.tails[:, i] - r.heads[:, i] for i, b in enumerate(r.bones)}
    for k in (2, 3):
        assert np.allclose(unit(d[f"left_elbow{k}"]), unit(d["left_elbow1"]), atol=1e-9)


def test_quadruped_default_mapping_trots_front_legs_from_the_opposite_leg():
    from tasks.motion.skeleton_map import map_skeleton

    mo = motion("zombie")
    smap = map_skeleton([str(n) for n in mo["names"]])
    m, kind = default_mapping(flat_rig("pig"), smap.joints)
    assert kind == "quadruped"
    assert m["left_knee_b"] == (smap.joints["LeftUpLeg"], smap.joints["LeftLeg"])
    assert m["left_knee_f"] == (smap.joints["RightUpLeg"], smap.joints["RightLeg"])
    assert not {"tail", "left_ear", "torso", "neck"} & set(m)  # they follow the spine


def test_root_travel_follows_the_configs_leg_chains():
    import dataclasses

    from tasks.motion.kinematics import rest_pose

    mo, rig = motion("zombie"), flat_rig("pig")
    cfg = read_retarget_config(CHARS / "pig" / "four_legs.yaml")
    r = retarget_tree(mo, rig, cfg, fps=30)
    tail = {b["name"]: np.array(b["tail"]) for b in rig["bones"]}
    char = np.mean([sum(np.linalg.norm(tail[c[k + 1]] - tail[c[k]]) for k in range(2))
                    for c in cfg.root_offset["char_joints"]])
    names = [str(n) for n in mo["names"]]
    pts = rest_pose(mo["parents"], mo["offsets"])[0]  # bone lengths: the same in every pose
    bvh = np.mean([sum(np.linalg.norm(pts[names.index(c[k + 1])] - pts[names.index(c[k])]) for k in range(2))
                   for c in cfg.root_offset["bvh_joints"]])
    assert r.scale == pytest.approx(char / bvh, rel=1e-6)
    # without the offset table the root height ratio is used, as before
    plain = retarget_tree(mo, rig, dataclasses.replace(cfg, root_offset=None), fps=30)
    assert plain.scale != pytest.approx(r.scale, rel=0.05)


def reexpress(mo: dict, C: np.ndarray) -> dict:
    """The same motion with joint j's frame turned by C_j (J, 4): offsets rotated, channels compensated,
    so that every posed world position is unchanged (W'_j = W_j C_j)."""
    par = np.asarray(mo["parents"])
    out = dict(mo)
    Cp = np.array([C[p] if p >= 0 else [1.0, 0, 0, 0] for p in par])
    out["rotations"] = quat_mul(quat_mul(quat_conj(Cp)[None], mo["rotations"]), C[None])
    tr = mo["translations"].copy()
    tr[:, par >= 0] = quat_rotate(quat_conj(Cp)[None, par >= 0], tr[:, par >= 0])
    out["translations"] = tr
    out["offsets"] = np.where((par >= 0)[:, None], quat_rotate(quat_conj(Cp), mo["offsets"]), mo["offsets"])
    out["end_offsets"] = quat_rotate(quat_conj(C[np.asarray(mo["end_parents"]).reshape(-1)]), mo["end_offsets"])
    return out


def rokoko_like(mo: dict) -> dict:
    """Frames whose zero rotation is no T-pose: each joint's local +Y along its first bone, the hips' +Y
    from the right to the left up-leg (the zero-rotation rest then has left and right on its up axis)."""
    par = list(np.asarray(mo["parents"]))
    names = [str(n) for n in mo["names"]]
    ep = list(np.asarray(mo["end_parents"]).reshape(-1))
    C = np.zeros((len(par), 4))
    for j in range(len(par)):
        kids = [c for c in range(len(par)) if par[c] == j]
        o = mo["offsets"][kids[0]] if kids else mo["end_offsets"][ep.index(j)]
        C[j] = quat_between(np.array([0, 1.0, 0]), unit(o))
    lr = mo["offsets"][names.index("LeftUpLeg")] - mo["offsets"][names.index("RightUpLeg")]
    C[0] = quat_between(np.array([0, 1.0, 0]), unit(lr))
    return reexpress(mo, C)


def test_rest_pose_that_is_no_t_pose_is_the_cause_and_posed_axes_fix_it():
    mo, rig = motion("dab"), make_rig(30)
    odd = rokoko_like(mo)
    with pytest.raises(InputError, match="coincide"):
        retarget(odd, rig, reference="rest")  # the old behaviour: up/facing from the zero rotation
    a, b = retarget(mo, rig, reference="first_frame"), retarget(odd, rig)  # auto falls back to the posed frame
    for k in ("heads", "tails", "rotations", "hips"):
        assert np.allclose(getattr(a, k), getattr(b, k), atol=1e-8), k
    assert b.consistency["overall"]["max"] < 1e-3


@pytest.mark.parametrize("seed", [0, 1])
def test_rotated_joint_frames_do_not_change_the_animation(seed):
    mo = motion("jumping_jacks")
    C = unit(np.random.default_rng(seed).normal(size=(len(mo["names"]), 4)))
    odd = reexpress(mo, C)
    a, b = retarget(mo, make_rig(30), reference="first_frame"), retarget(odd, make_rig(30), reference="first_frame")
    for k in ("heads", "tails", "rotations", "hips"):
        assert np.allclose(getattr(a, k), getattr(b, k), atol=1e-8), k
    for kind in ("pig", "bug"):  # the tree solve measures against the first frame by default
        cfg = read_retarget_config(CHARS / kind / CONFIGS[kind])
        a, b = retarget_tree(mo, flat_rig(kind), cfg), retarget_tree(odd, flat_rig(kind), cfg)
        for k in ("heads", "tails", "rotations", "hips"):
            assert np.allclose(getattr(a, k), getattr(b, k), atol=1e-8), (kind, k)
