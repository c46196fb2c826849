"""The DrawingSpinUp workflow: wire the pipeline's tasks for every character, motion and camera.

Per character:  prepare -> contour_mask (learned FFC-ResNet) or contour_mask_baseline -> inpaint
                -> coarse_shape -> cut -> thin -> colorize -> rig -> keyframe
                -> train_texture -> train_outline (the two stylisation U-Nets) -> stylize (the keyframe)
Per motion:     read_motion
Per character and motion: retarget;  and per camera: render -> stylize -> encode
Targets:        CHAR (everything of one character), CHAR/MOTION, CHAR/MOTION/CAMERA

[options]
contour = "ffc"                      # or "baseline": the classical detector; "none": keep the outlines
                                     # (the paper's ab1: the drawing goes to 3D with its lines baked in)
contour_weights = "path/to/x.pt"     # default: the weights shipped in tasks/weights/
perceptual_weights = "vgg19.pth"     # optional local VGG19 weights for the perceptual loss
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from spinup.errors import JobError
from spinup.graph import Graph, Node, Source
from spinup.job import Character, Job, Motion
from spinup.task import get_task
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.presets import PRESETS

# `spinup export` also copies these to paths of the target as written (spinup.runs.readable_path):
# DIR/animations/char1/jumping_jacks/front.gif, .../front.mp4, .../strips/front.gif
EXPORTS = {"encode": {"animation.gif": "animations/{target}.gif", "animation.mp4": "animations/{target}.mp4",
                      "strip.gif": "animations/{parent}/strips/{leaf}.gif"}}
# `spinup report` shows per character the drawing | each motion's animated mesh in a 3D viewer | its clips.
# The GLBs as exported: the scene is Y-up in Blender's own axes, which the glTF exporter (export_yup) turns
# into -z up; their vertex colours are the drawing's sRGB values in glTF's linear slot (spinup/report_viewer.py).
VIEWER = {"drawing": ("prepare", "drawing.png"), "model": ("retarget", "animated.glb"),
          "clip": ("encode", "animation.mp4"), "up": "-z", "colours": "srgb"}
SHIPPED_WEIGHTS = Path(__file__).resolve().parents[1] / "tasks" / "weights" / "contour_ffc.pt"
# The style prior (`make weights-style`): per-character training starts from these, preset "preview" keeps them.
STYLE_PRIOR = {role: SHIPPED_WEIGHTS.with_name(f"style_{role}.pt") for role in ("texture", "outline")}


class Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    contour: Literal["ffc", "baseline", "none"] = Field("ffc", description="contour-line detector, or none")
    contour_weights: Path | None = Field(None, description="FFC weights file (default: the shipped one)")
    perceptual_weights: Path | None = Field(None, description="local VGG19 weights for the stylisation's perceptual "
                                            "loss (default: none; see train_texture's `perceptual`)")
    style_prior: str = Field("shipped", description='U-Net weights per-character training starts from: "shipped" '
                             '(tasks/weights/style_*.pt), "none" (from zero), or a folder holding texture.pt and '
                             'outline.pt')


def style_priors(job: Job, opts: Options) -> dict[str, Source | None]:
    """The prior weights of each style net as task inputs, {"texture": Source | None, "outline": ...}."""
    if opts.style_prior == "none":
        return {"texture": None, "outline": None}
    if opts.style_prior == "shipped":  # absent only while `make weights-style` builds them
        return {r: Source(p, "options.style_prior") if p.is_file() else None for r, p in STYLE_PRIOR.items()}
    out = {}
    for role in STYLE_PRIOR:
        path = job.resolve(opts.style_prior) / f"{role}.pt"
        if not path.is_file():
            raise JobError(f"{job.path}: key 'options.style_prior': {path} not found; expected a folder holding "
                           "texture.pt and outline.pt (train_style_prior weights), \"shipped\" or \"none\"")
        out[role] = Source(path, "options.style_prior")
    return out


def contour_node(g: Graph, job: Job, opts: Options, ch: Character, prep: Node) -> Node | None:
    """Add the contour detector the job asks for (None: no contour removal)."""
    if opts.contour == "none":
        return None
    if opts.contour == "baseline":
        return g.add("contour_mask_baseline", ch.name, job.params_for("contour_mask_baseline", ch.params),
                     prepared=prep)
    weights = job.resolve(opts.contour_weights) if opts.contour_weights else SHIPPED_WEIGHTS
    if not weights.is_file():
        raise JobError(f"{job.path}: key 'options.contour_weights': weights file not found: {weights}; "
                       "expected a weights.pt written by train_contour (or contour = \"baseline\")")
    return g.add("contour_mask", ch.name, job.params_for("contour_mask", ch.params), prepared=prep,
                 weights=Source(weights, "options.contour_weights"))


def image_chain(g: Graph, job: Job, opts: Options, i: int, ch: Character) -> tuple[Node, Node]:
    """Add prepare, contour detection and inpainting; return (prepared, inpainted)."""
    where = f"characters[{i}]"
    prep = g.add(
        "prepare", ch.name, job.params_for("prepare", ch.params),
        drawing=Source(ch.drawing, f"{where}.drawing"),
        mask=Source(ch.mask, f"{where}.mask") if ch.mask else None,
        joints=Source(ch.joints, f"{where}.joints") if ch.joints else None,
    )
    contour = contour_node(g, job, opts, ch, prep)
    return prep, g.add("inpaint", ch.name, job.params_for("inpaint", ch.params), prepared=prep, contour=contour)


def geometry(g: Graph, job: Job, ch: Character, prep: Node, inp: Node, target: str, *, cut: bool = True,
             thin: bool = True, shape: Node | None = None) -> Node:
    """Add coarse shape (unless `shape` is given), front-view cutting, thinning and colouring; return the
    coloured mesh's node. The cut mesh is shared by every variant of one coarse shape."""
    def params(task: str, **fixed) -> object:
        return job.params_for(task, ch.params, {task: fixed} if fixed else {})

    # a character's own shape file is an input only when given, so other characters' keys stay as they were
    given = {"external": Source(ch.shape, f"characters[{ch.name}].shape")} if ch.shape else {}
    shape = shape or g.nodes.get(f"{ch.name}:coarse_shape") or g.add(
        "coarse_shape", ch.name, params("coarse_shape"), prepared=prep, inpainted=inp, **given)
    cut_target = shape.target if cut else target
    mesh = g.nodes.get(f"{cut_target}:cut") or g.add("cut", cut_target, params("cut", enabled=cut),
                                                    prepared=prep, shape=shape)
    if thin:
        mesh = g.add("thin", target, params("thin"), prepared=prep, mesh=mesh)
    return g.add("colorize", target, params("colorize"), prepared=prep, inpainted=inp, shape=shape, mesh=mesh)


@dataclass
class CharacterNodes:
    """The per-character nodes later stages read."""

    prepared: Node
    inpainted: Node
    mesh: Node
    rig: Node
    keyframe: Node
    texture: Node
    outline: Node
    rest: Node  # the stylised rest-pose keyframe: style preservation is judged on it
    strokes: Node | None = None  # the drawing's outline stroke (outline_stroke), which stylize lays along G_edge
    index: int = 0  # the character's position in the job file


def character_chain(g: Graph, job: Job, opts: Options, i: int, ch: Character) -> CharacterNodes:
    """Add the per-character stages: images, geometry, rig and the rest-pose keyframe."""
    prep, inp = image_chain(g, job, opts, i, ch)
    mesh = geometry(g, job, ch, prep, inp, ch.name)
    rig = g.add("rig", ch.name, job.params_for("rig", ch.params), prepared=prep, mesh=mesh)
    edges = {k: v for k, v in job.params_for("render", ch.params).model_dump().items()
             if k in get_task("keyframe").params.model_fields}
    key = g.add("keyframe", ch.name, job.params_for("keyframe", {"keyframe": edges}, ch.params), prepared=prep,
                mesh=mesh, rig=rig)
    vgg = None
    if opts.perceptual_weights:
        vgg = Source(job.resolve(opts.perceptual_weights), "options.perceptual_weights")
        if not vgg.path.is_file():
            raise JobError(f"{job.path}: key 'options.perceptual_weights': file not found: {vgg.path}")
    prior = style_priors(job, opts)
    tp, op = job.params_for("train_texture", ch.params), job.params_for("train_outline", ch.params)
    tex = g.add("train_texture", ch.name, tp, keyframe=key, inpainted=inp, vgg=vgg,
                prior=prior["texture"] if tp.from_prior else None)
    outl = g.add("train_outline", ch.name, op, keyframe=key, prepared=prep, texture=tex, vgg=vgg,
                 prior=prior["outline"] if op.from_prior else None)
    strokes = g.add("outline_stroke", ch.name, job.params_for("outline_stroke", ch.params), keyframe=key,
                    prepared=prep)
    rest = g.add("stylize", ch.name, job.params_for("stylize", ch.params), frames=key, texture=tex, outline=outl,
                 strokes=strokes)
    return CharacterNodes(prep, inp, mesh, rig, key, tex, outl, rest, strokes=strokes, index=i)


def motion_chain(g: Graph, job: Job, c: CharacterNodes, ch: Character, m: Motion, i: int, motion: Node
                 ) -> dict[str, list[Node]]:
    """Add retargeting of one motion and its render per camera; return the nodes of each target."""
    target = f"{ch.name}/{m.name}"
    anim = g.add("retarget", target, job.params_for("retarget", ch.params, m.params), rig=c.rig, motion=motion,
                 mesh=c.mesh, mapping=Source(m.mapping, f"motions[{i}].mapping") if m.mapping else None,
                 config=(Source(m.retarget, f"motions[{i}].retarget") if m.retarget
                         else Source(ch.retarget, f"characters[{c.index}].retarget") if ch.retarget else None))
    out = {target: [anim]}
    for cam in job.cameras:
        camera = {"render": {"azimuth": cam.azimuth, "elevation": cam.elevation, "orbit": cam.orbit}}
        where = f"{target}/{cam.name}"
        frames = g.add("render", where, job.params_for("render", ch.params, m.params, camera),
                       mesh=c.mesh, rig=c.rig, animation=anim)
        styl = g.add("stylize", where, job.params_for("stylize", ch.params, m.params), frames=frames,
                     texture=c.texture, outline=c.outline, strokes=c.strokes)
        clip = g.add("encode", where, job.params_for("encode", ch.params, m.params), stylized=styl, frames=frames,
                     prepared=c.prepared)
        out[target].append(clip)
        out[where] = [clip]
    return out


def motion_nodes(g: Graph, job: Job) -> dict[str, Node]:
    """Add read_motion for every motion of the job; return {motion name: node}."""
    return {m.name: g.add("read_motion", f"motions/{m.name}", job.params_for("read_motion", m.params),
                          bvh=Source(m.bvh, f"motions[{i}].bvh")) for i, m in enumerate(job.motions)}


def build(job: Job) -> Graph:
    """Return the job's task graph with its targets."""
    opts = job.options_as(Options)
    if not job.characters:
        raise JobError(f"{job.path}: key 'characters': none given; expected at least one [[characters]] table")
    g = Graph()
    motions = motion_nodes(g, job)
    for i, ch in enumerate(job.characters):
        c = character_chain(g, job, opts, i, ch)
        g.target(ch.name, [c.rest])
        for k, m in enumerate(job.motions):
            for name, nodes in motion_chain(g, job, c, ch, m, k, motions[m.name]).items():
                g.target(name, nodes)
                if name.count("/") == 1:
                    g.target(ch.name, nodes)
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS, exports=EXPORTS, viewer=VIEWER)
