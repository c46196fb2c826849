"""The Blender boundary, scene half: meshes, armatures, skin weights, actions, GLB/FBX in and out.

Every use of bpy in the project goes through this module and tasks.blender.bpy_render. bpy is imported
inside the functions; each task starts from `reset()` (one Blender session per task, never per
frame). Scenes use the world frame of tasks.common.mesh_io (x right, y up, z to the front camera, pixels);
objects sit at the identity transform so armature space is world space.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.errors import TaskError

if TYPE_CHECKING:
    import numpy as np


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence Blender's C-level prints (operators write to fd 1) for the block."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def reset() -> Any:
    """Start an empty Blender scene; return it."""
    import bpy

    with quiet():
        bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def add_mesh(name: str, verts: np.ndarray, faces: np.ndarray, attributes: dict[str, np.ndarray],
             active: str) -> Any:
    """Link a mesh object of (N, 3) verts and (M, 3) faces with (N, 3) float point colour attributes."""
    import bpy
    import numpy as np

    me = bpy.data.meshes.new(name)
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", np.asarray(verts, np.float32).ravel())
    f = np.asarray(faces, np.int32)
    me.loops.add(f.size)
    me.loops.foreach_set("vertex_index", f.ravel())
    me.polygons.add(len(f))
    me.polygons.foreach_set("loop_start", np.arange(0, f.size, 3, dtype=np.int32))
    me.update()
    for key, values in attributes.items():
        attr = me.color_attributes.new(key, "FLOAT_COLOR", "POINT")
        rgba = np.concatenate([np.asarray(values, np.float32), np.ones((len(verts), 1), np.float32)], 1)
        attr.data.foreach_set("color", rgba.ravel())
    me.color_attributes.active_color = me.color_attributes[active]
    me.color_attributes.render_color_index = me.color_attributes.active_color_index
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def add_armature(name: str, bones: list[dict]) -> Any:
    """Link an armature of bones {name, parent, head, tail} (parents first; roll 0, none connected)."""
    import bpy

    arm = bpy.data.armatures.new(name)
    ob = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    bpy.ops.object.mode_set(mode="EDIT")
    for b in bones:
        eb = arm.edit_bones.new(b["name"])
        eb.head, eb.tail, eb.roll = b["head"], b["tail"], 0.0
        if b["parent"]:
            eb.parent = arm.edit_bones[b["parent"]]
        eb.use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")
    return ob


def rest_rotations(arm_ob: Any, names: list[str]) -> np.ndarray:
    """(B, 3, 3) armature-space rest rotations of the named bones."""
    import numpy as np

    return np.array([[list(r) for r in arm_ob.data.bones[n].matrix_local.to_3x3()] for n in names])


def read_weights(mesh_ob: Any, names: list[str]) -> np.ndarray:
    """(N, B) weights of the vertex groups named like the bones (0 where a vertex is not in a group)."""
    import numpy as np

    index = {g.index: names.index(g.name) for g in mesh_ob.vertex_groups if g.name in names}
    w = np.zeros((len(mesh_ob.data.vertices), len(names)))
    for v in mesh_ob.data.vertices:
        for g in v.groups:
            if g.group in index:
                w[v.index, index[g.group]] = g.weight
    return w


def auto_weights(mesh_ob: Any, arm_ob: Any, names: list[str]) -> tuple[np.ndarray, str]:
    """Bone-heat weights of the mesh for the armature: (N, B) and Blender's report ('' when silent)."""
    import bpy

    for ob in bpy.context.scene.objects:
        ob.select_set(ob in (mesh_ob, arm_ob))
    bpy.context.view_layer.objects.active = arm_ob
    buf = io.StringIO()
    with contextlib.redirect_stderr(buf), quiet():
        bpy.ops.object.parent_set(type="ARMATURE_AUTO")
    report = " ".join(line for line in buf.getvalue().splitlines() if "solution" in line.lower())
    return read_weights(mesh_ob, names), report


def bind(mesh_ob: Any, arm_ob: Any, names: list[str], idx: np.ndarray, weights: np.ndarray) -> None:
    """Skin the mesh to the armature with (N, K) bone indices and weights (replacing any groups)."""
    import numpy as np

    mesh_ob.vertex_groups.clear()
    groups = [mesh_ob.vertex_groups.new(name=n) for n in names]
    # One add() per distinct weight: per-vertex calls cost seconds on 100k-vertex meshes.
    q = np.rint(np.asarray(weights) * 4096) / 4096
    for b, g in enumerate(groups):
        vi, k = np.nonzero((idx == b) & (q > 0))
        wb = q[vi, k]
        for w in np.unique(wb):
            g.add(vi[wb == w].tolist(), float(w), "REPLACE")
    mesh_ob.modifiers.clear()
    mod = mesh_ob.modifiers.new("Armature", "ARMATURE")
    mod.object = arm_ob
    mesh_ob.parent = arm_ob


def set_action(arm_ob: Any, names: list[str], basis: np.ndarray, root_loc: np.ndarray, fps: float) -> None:
    """Keyframe (F, B, 4) pose-bone quaternions (w, x, y, z) and the root's (F, 3) local location."""
    import bpy
    import numpy as np

    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = _fps(fps)
    n = basis.shape[0]
    scene.frame_start, scene.frame_end = 0, n - 1
    arm_ob.animation_data_create()
    action = bpy.data.actions.new("retarget")
    arm_ob.animation_data.action = action
    frames = np.arange(n, dtype=np.float32)
    for b, name in enumerate(names):
        pb = arm_ob.pose.bones[name]
        pb.rotation_mode = "QUATERNION"
        pb.keyframe_insert("rotation_quaternion", frame=0)
        if b == 0:
            pb.keyframe_insert("location", frame=0)
    for fc in _fcurves(arm_ob, action):
        name = fc.data_path.split('"')[1]
        b = names.index(name)
        values = basis[:, b, fc.array_index] if fc.data_path.endswith("rotation_quaternion") \
            else root_loc[:, fc.array_index]
        fc.keyframe_points.clear()
        fc.keyframe_points.add(n)
        fc.keyframe_points.foreach_set("co", np.stack([frames, values.astype(np.float32)], 1).ravel())
        fc.keyframe_points.foreach_set("interpolation", [1] * n)  # LINEAR: samples are already at the frame rate
        fc.update()


def _fcurves(arm_ob: Any, action: Any) -> list:
    """The F-curves of an action (Blender 4.4+ layered actions or the legacy list)."""
    if hasattr(action, "fcurves") and len(getattr(action, "fcurves", ())):
        return list(action.fcurves)
    slot = arm_ob.animation_data.action_slot
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot)
            if bag is not None:
                return list(bag.fcurves)
    raise TaskError("blender: the retarget action has no F-curves")


def _fps(fps: float) -> tuple[int, float]:
    """Blender's (fps, fps_base) for a frame rate."""
    whole = max(1, round(fps))
    return whole, whole / fps


def posed_bones(arm_ob: Any, names: list[str], frame: int) -> tuple[np.ndarray, np.ndarray]:
    """World heads and tails (B, 3) of the named bones at a frame, as Blender evaluates them."""
    import bpy
    import numpy as np

    bpy.context.scene.frame_set(frame)
    pbs = [arm_ob.pose.bones[n] for n in names]
    return np.array([list(p.head) for p in pbs]), np.array([list(p.tail) for p in pbs])


def export(path: Path, fmt: str, animated: bool) -> None:
    """Write the whole scene as GLB or FBX (with the action when `animated`)."""
    import bpy

    with quiet():
        if fmt == "glb":
            bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", export_animations=animated,
                                      export_vertex_color="ACTIVE", export_skins=True, export_yup=True)
        else:
            with _reproducible_fbx():
                bpy.ops.export_scene.fbx(filepath=str(path), bake_anim=animated, add_leaf_bones=False,
                                         use_armature_deform_only=True)


@contextlib.contextmanager
def _reproducible_fbx() -> Iterator[None]:
    """Make Blender's FBX writer give the same bytes for the same scene in every process, for the block.

    The exporter has no option for it: it stamps datetime.now() into the header, derives object ids
    from hash(str) and orders some animation curves by iterating sets of objects hashed by name, and
    PYTHONHASHSEED salts hash(str) per process. Identical bytes let early cut-off fire.
    """
    import datetime
    import hashlib
    import importlib

    utils = importlib.import_module("io_scene_fbx.fbx_utils")
    writer = importlib.import_module("io_scene_fbx.export_fbx_bin")
    key_to_uuid, header = utils._key_to_uuid, writer.fbx_header_elements
    # the root's CreationTime is already this fixed value (encode_bin._TIME_ID)
    stamp = datetime.datetime(1970, 1, 1, 10, 0, 0)

    wrapper = utils.ObjectWrapper
    wrapper_hash = wrapper.__hash__

    def digest(key) -> int:
        return int.from_bytes(hashlib.blake2b(repr(key).encode(), digest_size=8).digest(), "little") >> 1

    def stable_uuid(uuids, key):
        if not (isinstance(key, int) and 0 <= key < 2 ** 63):  # keys are strings or tuples of strings
            key = digest(key)
        return key_to_uuid(uuids, key)

    # ids dodge ones handed out earlier in the process: start empty so earlier exports change nothing
    utils._keys_to_uuids.clear()
    utils._uuids_to_keys.clear()
    utils._key_to_uuid = stable_uuid
    wrapper.__hash__ = lambda self: digest(self.key)
    writer.fbx_header_elements = lambda root, scene_data, time=None: header(root, scene_data, stamp)
    try:
        yield
    finally:
        utils._key_to_uuid, wrapper.__hash__, writer.fbx_header_elements = key_to_uuid, wrapper_hash, header


def import_rig(path: Path) -> dict:
    """Load a GLB or FBX into an empty scene; return its bone names, (N, B) weights and clip length (s)."""
    import bpy

    reset()
    with quiet():
        if path.suffix.lower() == ".fbx":
            bpy.ops.import_scene.fbx(filepath=str(path))
        else:
            bpy.ops.import_scene.gltf(filepath=str(path))
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    # The glTF importer adds a bone-display shape; the character is the mesh with vertex groups.
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH" and len(o.vertex_groups)]
    if len(arms) != 1 or len(meshes) != 1:
        raise TaskError(f"blender: {path.name} holds {len(arms)} armatures and {len(meshes)} meshes, expected 1 and 1")
    names = [b.name for b in arms[0].data.bones]
    action = arms[0].animation_data.action if arms[0].animation_data else None
    span = float(action.frame_range[1] - action.frame_range[0]) if action else 0.0
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    return {"bones": names, "weights": read_weights(meshes[0], names), "seconds": span / fps,
            "vertices": len(meshes[0].data.vertices)}
