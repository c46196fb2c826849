"""Named parameter sets a job picks with ``preset = "..."``; job [params] tables override them.

Each preset maps task name -> {field: value}; fields not named keep the task's own defaults.
"""

from __future__ import annotations

from typing import Any

PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # The task defaults: the paper's working resolution (512²) and our measured stage settings.
    "default": {},
    # The authors' settings where they differ from ours (kept for comparison runs): their U-Nets
    # (RIC everywhere in U_texture, 7 blocks, 7x7 outer convs, L1 + LSGAN + perceptual, ~10k steps,
    # U_outline also on the keyframe over its rotated copy; hours per character on this CPU) and
    # Canny-on-depth edges.
    "paper": {
        "render": {"edges": "depth_canny"},
        "train_texture": {"width": 32, "blocks": 7, "k_outer": 7, "smoothers": 2, "residual": False, "steps": 10000,
                          "batch": 40, "lr": 4e-4, "weight_decay": 1e-5, "w_l1": 4.0, "w_adv": 0.5, "w_perc": 6.0,
                          "perceptual": "random", "holdout": 0.0, "rot90": False, "bf16": False, "ric": "all",
                          "from_prior": False},
        "train_outline": {"width": 32, "blocks": 7, "k_outer": 7, "smoothers": 2, "residual": False, "steps": 10000,
                          "batch": 40, "lr": 4e-4, "weight_decay": 1e-5, "w_l1": 4.0, "w_adv": 0.5, "w_perc": 6.0,
                          "perceptual": "random", "holdout": 0.0, "rot90": False, "bf16": False, "ric": "none",
                          "overlap": True, "from_prior": False},
    },
    # Narrower U-Nets (widths 4…16 instead of 8…32): inference 3.6x and a training step 1.9x faster on
    # this CPU, the same novel-view score, but 0.2-1.2 dB lower rest-frame PSNR on the bundled
    # drawings (docs/speed.md, "2026-12-17: a renderer without Blender").
    "fast": {
        "train_texture": {"width": 4, "from_prior": False},  # the prior is a width-8 net
        "train_outline": {"width": 4, "from_prior": False},
    },
    # No per-character training: both U-Nets are the shipped style prior as it is (tasks/weights/style_*.pt),
    # so a never-seen drawing gets its first stylised clip in seconds; the report says it is a preview.
    "preview": {
        "train_texture": {"steps": 0},
        "train_outline": {"steps": 0},
    },
    # Small images for end-to-end tests: every stage runs, in seconds.
    "tiny": {
        "prepare": {"resolution": 128},
        "coarse_shape": {"resolution": 128},
        "cut": {"max_faces": 20_000},
        "colorize": {"turntable_views": 4, "turntable_size": 128},
        "retarget": {"fps": 10.0, "end_s": 1.0},
        "render": {"max_frames": 6, "preview_size": 64},
        "train_texture": {"steps": 120, "eval_every": 40, "batch": 16},
        "train_outline": {"steps": 120, "eval_every": 40, "batch": 16},
    },
}
