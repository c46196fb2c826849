"""The pipeline's stages, one module per stage, in subpackages by paper section.

    common/      array helpers every stage shares: images, frames, meshes, joints, scores, npz, weights
    blender/     the only modules that import bpy (scene building, rendering, library preload)
    image/       §3, §3.1   prepare, segmentation, joints, contour detection, inpainting
    shape/       §3.2       coarse shape, front-view cutting, thinning, vertex colours
    motion/      §3.3       BVH, kinematics, rigging, retargeting
    render/      §3.4, §4.1 flat renders of the rest pose and of each clip (F, G_mask, G_pos, G_edge)
    style/       §3.4       the two stylisation U-Nets, their training, inference and encoding
    synth/       synthetic training data: procedural bipeds, sphere tracing, pen strokes
    baseline/    §4.2       the 2D ARAP baseline (AnimatedDrawings) the paper compares against
    training/    the offline training jobs of the shipped networks (contour, keypoints, segmentation)
    evaluation/  metrics and evaluation tasks; stages never import it
    figures/     the paper's figures, composed from stage outputs; stages never import it

Imports point one way: training, evaluation, figures -> stages -> common/blender -> the engine (`spinup.task`).
`STAGES` names every task and its module; workflows hand it to the engine, which imports a
module only when one of its tasks is first needed.
"""

STAGES: dict[str, str] = {
    "prepare": "tasks.image.prepare",
    "contour_mask": "tasks.image.contour_mask",
    "contour_mask_baseline": "tasks.image.contour_mask_baseline",
    "inpaint": "tasks.image.inpaint",
    "train_contour": "tasks.training.train_contour",
    "train_keypoints": "tasks.training.train_keypoints",
    "train_segment": "tasks.training.train_segment",
    "coarse_shape": "tasks.shape.coarse_shape",
    "cut": "tasks.shape.cut",
    "thin": "tasks.shape.thin",
    "colorize": "tasks.shape.colorize",
    "read_motion": "tasks.motion.read_motion",
    "rig": "tasks.motion.rig",
    "retarget": "tasks.motion.retarget",
    "keyframe": "tasks.render.keyframe",
    "render": "tasks.render.render",
    "train_texture": "tasks.style.train_texture",
    "train_outline": "tasks.style.train_outline",
    "train_style_prior": "tasks.style.train_prior",
    "outline_stroke": "tasks.style.outline_stroke",
    "stylize": "tasks.style.stylize",
    "encode": "tasks.style.encode",
    "synth_bipeds": "tasks.synth.synth_bipeds",
    "synth_photos": "tasks.synth.synth_photos",
    "synth_seed": "tasks.synth.synth_seed",
    "eval_contour": "tasks.evaluation.eval_contour",
    "eval_keypoints": "tasks.evaluation.eval_keypoints",
    "eval_segment": "tasks.evaluation.eval_segment",
    "segment_case": "tasks.evaluation.eval_segment",
    "eval_geometry": "tasks.evaluation.eval_geometry",
    "novel_pose": "tasks.evaluation.novel_pose",
    "score_style_novel": "tasks.evaluation.eval_style_novel",
    "eval_style_novel": "tasks.evaluation.eval_style_novel",
    "eval_prepare": "tasks.evaluation.eval_prepare",
    "score_prepare": "tasks.evaluation.eval_prepare",
    "score_contour_removal": "tasks.evaluation.score_contour_removal",
    "score_contour_real": "tasks.evaluation.score_contour_real",
    "check_prepare": "tasks.evaluation.regress_checks",
    "check_mesh": "tasks.evaluation.regress_checks",
    "check_style": "tasks.evaluation.regress_checks",
    "check_motion": "tasks.evaluation.regress_checks",
    "check_rig": "tasks.evaluation.regress_checks",
    "check_pose": "tasks.evaluation.regress_checks",
    "check_clip": "tasks.evaluation.regress_checks",
    "arap_2d": "tasks.baseline.arap_2d",
    "fig_teaser": "tasks.figures.teaser",
    "fig_line_kinds": "tasks.figures.contour_figures",
    "fig_contour_removal": "tasks.figures.contour_figures",
    "fig_mesh_stages": "tasks.figures.geometry_figures",
    "fig_geometry_ablation": "tasks.figures.geometry_figures",
    "fig_contour_ablation": "tasks.figures.style_figures",
    "fig_failure": "tasks.figures.style_figures",
    "fig_arap_comparison": "tasks.figures.baseline_figures",
    "fig_user_study": "tasks.figures.user_study",
    "fig_ric_ablation": "tasks.figures.variant_figures",
    "fig_two_stage": "tasks.figures.variant_figures",
    "paper_index": "tasks.figures.paper_index",
}
