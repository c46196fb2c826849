"""The paper's figures as one workflow: `make paper` builds them (all cached) into out/paper/.

Per character it builds the full DrawingSpinUp chain (the same keys as workflows/demo.toml, so a
built demo is reused), plus what the figures compare: the classical contour detector, the three
geometry variants on the default and on a deliberately wrong coarse shape, and (for
`ablation_characters`) the whole chain again without contour removal. Target "paper" holds the
figure tasks of tasks/figures/ and `paper_index` (index.html with every figure and caption).

[options]   (every option of workflows.drawing_spinup, plus)
ablation_characters = ["char1"]      # ab1 re-trains both U-Nets without contour removal for these; the
                                     # failure case re-renders their ab1 clip at a too-low edge threshold
ab1_clip = "dab/side"                # the motion/camera whose frames ab1 shows (default: first motion, last camera)
wrong_shape = {blur = 8.0, grow = 8.0, min_half_depth = 24.0}   # coarse_shape overrides of ab2's wrong shape
line_seeds = "100000:100002"         # synthetic bipeds (held-out seeds) shown with exact line labels
arap_characters = ["char1"]          # the 2D ARAP baseline and the user-study stand-ins for these (default: all)
arap_motion = "dab"                  # the motion comparison_2d shows (default: the first); the stand-ins use all
head_down_bvh = "x.bvh"              # ab3's head-down clip (default: examples/motions/cartwheel.bvh)
ab3_ric = "inner"                    # the RIC variant ab3 retrains U_texture with ("inner" or "all")

For `ablation_characters` also: ab3 (U_texture trained again with RIC convolutions, and U_outline after
it; both pairs stylise the head-down clip from the front camera) and the single-network variant
(train_outline with `source = "render"`, run alone on the rest keyframe and on the ab1 clip's frames
from the front and the first orbiting camera).

The 2D baseline and the stand-ins need a front camera (azimuth 0, elevation 0, no orbit); without one
they are left out. comparison_2d also shows the first orbiting camera's frames when there is one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field

from spinup.errors import JobError
from spinup.graph import Graph, Node, Source
from spinup.job import Job, Motion
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.contour_training import parse_seeds
from workflows.drawing_spinup import Options, character_chain, geometry, motion_chain, motion_nodes
from workflows.presets import PRESETS

HEAD_DOWN = Path(__file__).resolve().parents[1] / "examples" / "motions" / "cartwheel.bvh"  # tasks.motion.cartwheel
VARIANTS = {"no-cut-no-thin": (False, False), "only-cut": (True, False), "cut-and-thin": (True, True)}


class PaperOptions(Options):
    ablation_characters: list[str] = Field(default_factory=list, description="characters ab1 rebuilds without "
                                           "contour removal (each costs one more stylisation training), names")
    ab1_clip: str | None = Field(None, description="MOTION/CAMERA shown by ab1 (default: first motion, last camera)")
    wrong_shape: dict[str, Any] = Field(default_factory=lambda: {"blur": 8.0, "grow": 8.0, "min_half_depth": 24.0},
                                        description="coarse_shape parameters of ab2's wrong coarse shape")
    line_seeds: str = Field("100000:100002", description="synthetic held-out seeds A:B shown with their line labels")
    low_edge_threshold: float = Field(0.007, gt=0, description="the failure case's too-low render sobel_threshold, "
                                      "fraction of the side per pixel (default 0.02)")
    arap_characters: list[str] | None = Field(None, description="characters of the 2D ARAP baseline and the "
                                              "user-study stand-ins (default: all), names")
    arap_motion: str | None = Field(None, description="motion shown by comparison_2d (default: the first), name")
    head_down_bvh: Path | None = Field(None, description="ab3's head-down motion (default: the bundled "
                                       "examples/motions/cartwheel.bvh), BVH file")
    ab3_ric: Literal["inner", "all"] = Field("inner", description="RIC convolutions of ab3's second U_texture "
                                             "(\"all\" is ~14x slower per step on a CPU), name")


def _variants(g: Graph, job: Job, ch, prep: Node, inp: Node, shape: Node | None, prefix: str) -> list[Node]:
    return [geometry(g, job, ch, prep, inp, f"{prefix}/{v}", cut=c, thin=t, shape=shape) for v, (c, t) in VARIANTS.items()]


def build(job: Job) -> Graph:
    """Return the pipeline for every character and motion, the figures' comparisons, and target "paper"."""
    opts = job.options_as(PaperOptions)
    if not job.characters or not job.motions:
        raise JobError(f"{job.path}: the paper workflow needs at least one [[characters]] and one [[motions]] table")
    for key in ("ablation_characters", "arap_characters"):
        unknown = set(getattr(opts, key) or ()) - {c.name for c in job.characters}
        if unknown:
            raise JobError(f"{job.path}: key 'options.{key}': unknown character {sorted(unknown)[0]!r}")
    if opts.arap_motion is not None and opts.arap_motion not in {m.name for m in job.motions}:
        raise JobError(f"{job.path}: key 'options.arap_motion': unknown motion {opts.arap_motion!r}")
    ab1_motion, ab1_camera = (opts.ab1_clip or f"{job.motions[0].name}/{job.cameras[-1].name}").split("/")
    g = Graph()
    motions = motion_nodes(g, job)
    if opts.contour == "none":
        raise JobError(f"{job.path}: key 'options.contour': the paper's figures compare contour removal; expected ffc or baseline")
    col: dict[str, list[Node]] = {k: [] for k in ("prep", "clips", "contour", "inpaint", "classical", "classical_inp",
                                                  "thin", "coarse", "cut", "colorize", "ab2", "ab1_with", "ab1_prep",
                                                  "ab1_without", "fail_normal_render", "fail_normal",
                                                  "fail_low_render", "fail_low", "arap_prep", "arap_show",
                                                  "arap_front", "arap_orbit", "study_prep", "study_key",
                                                  "study_rest", "study_arap", "study_render", "study_styl",
                                                  "ab3_prep", "ab3_render", "ab3_plain", "ab3_ric", "ab3_plain_rest",
                                                  "ab3_ric_rest", "single_prep",
                                                  "two_stage", "single")}
    ab2_rows = []
    head_down = _head_down(g, job, opts) if opts.ablation_characters else None
    for i, ch in enumerate(job.characters):
        c = character_chain(g, job, opts, i, ch)
        col["prep"].append(c.prepared)
        clips = {}
        for k, m in enumerate(job.motions):
            made = motion_chain(g, job, c, ch, m, k, motions[m.name])
            for name, nodes in made.items():
                g.target(name, nodes)
                if name.count("/") == 2:
                    clips[name.split("/", 1)[1]] = nodes[0]
            if opts.arap_characters is None or ch.name in opts.arap_characters:
                _arap_baseline(g, job, opts, ch, c, m, made, col)
        col["clips"].extend(clips.values())
        col["contour"].append(c.inpainted.inputs["contour"])
        col["inpaint"].append(c.inpainted)
        cl = g.add("contour_mask_baseline", f"{ch.name}/classical", job.params_for("contour_mask_baseline", ch.params),
                   prepared=c.prepared)
        col["classical"].append(cl)
        col["classical_inp"].append(g.add("inpaint", f"{ch.name}/classical", job.params_for("inpaint", ch.params),
                                          prepared=c.prepared, contour=cl))
        default = _variants(g, job, ch, c.prepared, c.inpainted, None, ch.name)
        wrong_shape = g.add("coarse_shape", f"{ch.name}/wrong-shape",
                            job.params_for("coarse_shape", ch.params, {"coarse_shape": opts.wrong_shape}),
                            prepared=c.prepared, inpainted=c.inpainted)
        wrong = _variants(g, job, ch, c.prepared, c.inpainted, wrong_shape, f"{ch.name}/wrong-shape")
        col["ab2"].extend(default + wrong)
        ab2_rows += [f"{ch.name}", f"{ch.name} (wrong)"]
        thin = default[2].inputs["mesh"]
        col["thin"].append(thin)
        col["cut"].append(thin.inputs["mesh"])
        col["coarse"].append(default[0].inputs["mesh"])
        col["colorize"].append(default[2])
        if ch.name in opts.ablation_characters:
            _ablate_contours(g, job, opts, i, ch, motions, clips, ab1_motion, ab1_camera, col)
            _low_edges(g, job, opts, ch, c, clips, ab1_motion, ab1_camera, col)
            _ric_variant(g, job, opts, c, ch, head_down, col)
            _single_network(g, job, c, ch, clips, ab1_motion, col)
    _figures(g, job, opts, col, ab2_rows, list(clips))
    return g


def _cameras(job: Job) -> tuple[str | None, str | None]:
    """Names of the job's front camera (azimuth 0, elevation 0, fixed) and first orbiting camera, or None."""
    front = next((c.name for c in job.cameras if not c.orbit and c.azimuth == 0 and c.elevation == 0), None)
    return front, next((c.name for c in job.cameras if c.orbit), None)


def _arap_baseline(g: Graph, job: Job, opts: PaperOptions, ch, c, m, made: dict[str, list[Node]],
                   col: dict[str, list[Node]]) -> None:
    """Add the 2D ARAP baseline of one character and motion, with what comparison_2d and the stand-ins read."""
    front, orbit = _cameras(job)
    if front is None:
        return
    where = f"{ch.name}/{m.name}"
    enc = made[f"{where}/{front}"][0]
    frames = enc.inputs["frames"]
    fit = {"arap_2d": {"margin": frames.params.margin, "max_frames": frames.params.max_frames}}
    arap = g.add("arap_2d", f"{where}/arap-2d", job.params_for("arap_2d", ch.params, m.params, fit),
                 prepared=c.prepared, rig=c.rig, animation=made[where][0])
    if m.name == (opts.arap_motion or job.motions[0].name):
        col["arap_prep"].append(c.prepared)
        col["arap_show"].append(arap)
        col["arap_front"].append(enc)
        if orbit is not None:
            col["arap_orbit"].append(made[f"{where}/{orbit}"][0])
    if not col["study_prep"] or col["study_prep"][-1] is not c.prepared:
        col["study_prep"].append(c.prepared)
        col["study_key"].append(c.keyframe)
        col["study_rest"].append(c.rest)
    col["study_arap"].append(arap)
    col["study_render"].append(frames)
    col["study_styl"].append(enc.inputs["stylized"])


def _head_down(g: Graph, job: Job, opts: PaperOptions) -> tuple[Motion, Node]:
    """Add read_motion for ab3's head-down clip; return its Motion entry and node."""
    path = job.resolve(opts.head_down_bvh) if opts.head_down_bvh else HEAD_DOWN
    if not path.is_file():
        raise JobError(f"{job.path}: key 'options.head_down_bvh': file not found: {path}; expected a BVH "
                       "(python -m tasks.motion.cartwheel writes the default one)")
    m = Motion(name="head-down", bvh=path)
    return m, g.add("read_motion", "motions/head-down", job.params_for("read_motion"),
                    bvh=Source(path, "options.head_down_bvh"))


def _ric_variant(g: Graph, job: Job, opts: PaperOptions, c, ch, head_down: tuple[Motion, Node],
                 col: dict[str, list[Node]]) -> None:
    """Add ab3: both U-Nets trained again with RIC in U_texture; both pairs stylise the head-down front clip."""
    front, _ = _cameras(job)
    if front is None:
        return
    m, motion = head_down
    front_only = job.model_copy(update={"cameras": [next(k for k in job.cameras if k.name == front)]})
    enc = motion_chain(g, front_only, c, ch, m, 0, motion)[f"{ch.name}/{m.name}/{front}"][0]
    where = f"{ch.name}/ric-{opts.ab3_ric}"
    ric = {"train_texture": {"ric": opts.ab3_ric, "from_prior": False}}  # the prior is a plain-conv net
    tex = g.add("train_texture", where, job.params_for("train_texture", ch.params, ric),
                **{**c.texture.inputs, "prior": None})
    outl = g.add("train_outline", where, c.outline.params, **{**c.outline.inputs, "texture": tex})
    plain = enc.inputs["stylized"]
    col["ab3_prep"].append(c.prepared)
    col["ab3_plain_rest"].append(c.rest)
    col["ab3_ric_rest"].append(g.add("stylize", where, c.rest.params, frames=c.keyframe, texture=tex, outline=outl,
                                     strokes=c.strokes))
    col["ab3_render"].append(enc.inputs["frames"])
    col["ab3_plain"].append(plain)
    col["ab3_ric"].append(g.add("stylize", f"{plain.target}/ric-{opts.ab3_ric}", plain.params,
                                frames=plain.inputs["frames"], texture=tex, outline=outl, strokes=c.strokes))


def _single_network(g: Graph, job: Job, c, ch, clips: dict[str, Node], motion_name: str,
                    col: dict[str, list[Node]]) -> None:
    """Add one U-Net from the flat render F to the drawing (no U_texture), run alone on the rest keyframe and on
    the `motion_name` clip from the front and the first orbiting camera, beside the two-stage results."""
    where = f"{ch.name}/single-network"
    params = job.params_for("train_outline", ch.params, {"train_outline": {"source": "render"}})
    net = g.add("train_outline", where, params, **{**c.outline.inputs, "texture": None})
    two, one = [c.rest], [g.add("stylize", where, c.rest.params, frames=c.keyframe, texture=None, outline=net,
                                strokes=c.strokes)]
    for cam in (n for n in _cameras(job) if n is not None):
        styl = clips[f"{motion_name}/{cam}"].inputs["stylized"]
        two.append(styl)
        one.append(g.add("stylize", f"{styl.target}/single-network", styl.params, frames=styl.inputs["frames"],
                         texture=None, outline=net, strokes=c.strokes))
    col["single_prep"].append(c.prepared)
    col["two_stage"].extend(two)
    col["single"].extend(one)


def _low_edges(g, job, opts, ch, c, clips, motion_name, camera, col) -> None:
    """Add the ab1 clip rendered again at a too-low edge threshold (the failure-case figure)."""
    enc = clips[f"{motion_name}/{camera}"]
    frames = enc.inputs["frames"]
    params = frames.params.model_copy(update={"sobel_threshold": opts.low_edge_threshold})
    where = f"{frames.target}/low-edge-threshold"
    low = g.add("render", where, params, **frames.inputs)
    styl = g.add("stylize", where, enc.inputs["stylized"].params, frames=low, texture=c.texture, outline=c.outline,
                 strokes=c.strokes)
    col["fail_normal_render"].append(frames)
    col["fail_normal"].append(enc)
    col["fail_low_render"].append(low)
    col["fail_low"].append(g.add("encode", where, enc.params, stylized=styl, frames=low, prepared=c.prepared))


def _ablate_contours(g, job, opts, i, ch, motions, clips, motion_name, camera, col) -> None:
    """Add the chain without contour removal for `ch` and the one clip ab1 shows, both ways."""
    lines = ch.model_copy(update={"name": f"{ch.name}-lines"})
    c = character_chain(g, job, opts.model_copy(update={"contour": "none"}), i, lines)
    k, m = next((k, m) for k, m in enumerate(job.motions) if m.name == motion_name)
    made = motion_chain(g, job, c, lines, m, k, motions[m.name])
    col["ab1_prep"].append(c.prepared)
    col["ab1_without"].append(made[f"{lines.name}/{motion_name}/{camera}"][0])
    col["ab1_with"].append(clips[f"{motion_name}/{camera}"])


def _figures(g: Graph, job: Job, opts: PaperOptions, col: dict[str, list[Node]], ab2_rows: list[str],
             clip_names: list[str]) -> None:
    names = tuple(c.name for c in job.characters)
    seeds = parse_seeds(opts.line_seeds)
    synth = g.add("synth_bipeds", "paper/lines", job.params_for(
        "synth_bipeds", {"synth_bipeds": {"start": seeds.start, "count": len(seeds)}}))

    def fig(task: str, **inputs) -> Node:
        return g.add(task, "paper", job.params_for(task, {task: _labels(task, names, ab2_rows, clip_names, opts,
                                                                      tuple(m.name for m in job.motions),
                                                                      tuple(n for n in _cameras(job) if n))}),
                     **inputs)

    figures = [
        fig("fig_teaser", prepared=col["prep"], clips=col["clips"]),
        fig("fig_line_kinds", synth=synth, prepared=col["prep"], contour=col["contour"]),
        fig("fig_contour_removal", prepared=col["prep"], learned=col["contour"], learned_inpainted=col["inpaint"],
            classical=col["classical"], classical_inpainted=col["classical_inp"]),
        fig("fig_mesh_stages", thin=col["thin"], coarse=col["coarse"], cut=col["cut"], colorize=col["colorize"]),
        fig("fig_geometry_ablation", variants=col["ab2"]),
    ]
    if col["ab1_prep"]:
        figures.append(fig("fig_contour_ablation", prepared=col["ab1_prep"], without=col["ab1_without"],
                           with_removal=col["ab1_with"]))
        figures.append(fig("fig_failure", normal_render=col["fail_normal_render"], normal=col["fail_normal"],
                           low_render=col["fail_low_render"], low=col["fail_low"]))
    if col["ab3_prep"]:
        figures.append(fig("fig_ric_ablation", prepared=col["ab3_prep"], render=col["ab3_render"],
                           plain=col["ab3_plain"], ric=col["ab3_ric"], plain_rest=col["ab3_plain_rest"],
                           ric_rest=col["ab3_ric_rest"]))
        g.target("paper/ab3", figures[-1:])
    if col["single_prep"]:
        figures.append(fig("fig_two_stage", prepared=col["single_prep"], two_stage=col["two_stage"],
                           single=col["single"]))
        g.target("paper/two-stage", figures[-1:])
    if col["arap_show"]:
        figures.append(fig("fig_arap_comparison", prepared=col["arap_prep"], arap=col["arap_show"],
                           front=col["arap_front"], orbit=col["arap_orbit"] or None))
        figures.append(fig("fig_user_study", prepared=col["study_prep"], keyframe=col["study_key"],
                           rest=col["study_rest"], arap=col["study_arap"], render=col["study_render"],
                           stylized=col["study_styl"]))
    index = g.add("paper_index", "paper", job.params_for("paper_index"), figures=figures)
    g.target("paper", [index])


def _labels(task: str, names: tuple[str, ...], ab2_rows: list[str], clip_names: list[str],
            opts: PaperOptions, motion_names: tuple[str, ...], cameras: tuple[str, ...] = ()) -> dict[str, Any]:
    """Return the label params of a figure task (row and column names in input order)."""
    if task == "fig_teaser":
        return {"characters": names, "clips": tuple(clip_names)}
    if task == "fig_geometry_ablation":
        return {"rows": tuple(ab2_rows)}
    if task == "fig_contour_ablation":
        return {"characters": tuple(n for n in names if n in opts.ablation_characters)}
    if task == "fig_ric_ablation":
        return {"characters": tuple(n for n in names if n in opts.ablation_characters), "ric": opts.ab3_ric}
    if task == "fig_two_stage":
        motion = opts.ab1_clip.split("/")[0] if opts.ab1_clip else motion_names[0]
        return {"characters": tuple(n for n in names if n in opts.ablation_characters),
                "clips": tuple(f"{motion}/{c}" for c in cameras)}
    if task == "fig_failure":
        return {"characters": tuple(n for n in names if n in opts.ablation_characters), "low": opts.low_edge_threshold}
    if task in ("fig_arap_comparison", "fig_user_study"):
        chosen = tuple(n for n in names if opts.arap_characters is None or n in opts.arap_characters)
        if task == "fig_user_study":
            return {"characters": chosen, "motions": motion_names}
        return {"characters": chosen, "motion": opts.arap_motion or motion_names[0]}
    if task == "paper_index":
        return {}
    return {"characters": names}


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
