"""`workflows/paper.py` on the tiny preset: every figure is a cached task with a caption, the index shows
them all in a real browser, and a stylisation change re-draws only the figures of stylised frames."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import EXAMPLES, spinup, statuses

FIGURES = {"fig_teaser": "teaser", "fig_line_kinds": "line_kinds", "fig_contour_removal": "contour_removal",
           "fig_mesh_stages": "mesh_stages", "fig_geometry_ablation": "ab2_cut_thin",
           "fig_contour_ablation": "ab1_contour_removal", "fig_failure": "failure_edge_threshold",
           "fig_arap_comparison": "comparison_2d", "fig_user_study": "user_study", "fig_ric_ablation": "ab3_ric",
           "fig_two_stage": "two_stage"}
STYLISED = {"fig_teaser", "fig_contour_ablation", "fig_failure", "fig_arap_comparison", "fig_user_study",
            "fig_ric_ablation", "fig_two_stage"}
JOB = '''workflow = "workflows.paper"
preset = "tiny"
[options]
ablation_characters = ["char1"]
[params.synth_bipeds]
resolution = 128
[params.train_texture]   # 5 trainings with ab3's and two_stage's variants: a third of tiny's steps each
steps = 40
[params.train_outline]
steps = 40
[params.stylize]
alpha_grow = {grow}
[[characters]]
name = "char1"
drawing = "char1/texture.png"
mask = "char1/mask.png"
joints = "char1/char_cfg.yaml"
[[motions]]
name = "dab"
bvh = "dab.bvh"
[[cameras]]
name = "front"
[[cameras]]
name = "orbit"
orbit = true
'''


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("paper")
    shutil.copytree(EXAMPLES / "characters" / "char1", root / "char1")
    shutil.copy(EXAMPLES / "motions" / "dab.bvh", root / "dab.bvh")
    (root / "job.toml").write_text(JOB.format(grow=0))
    spinup("make", "job.toml", "paper", "-j", "2", "--report", "r1.json", cwd=root)
    spinup("export", "job.toml", "out", "paper", cwd=root)
    return root


def test_every_figure_has_a_png_and_a_caption(built: Path):
    index = built / "out" / "paper" / "paper_index"
    page = (index / "index.html").read_text()
    for name in FIGURES.values():
        assert (index / f"{name}.png").stat().st_size > 1000, name
        cap = (index / f"{name}.md").read_text()
        assert cap.startswith(("**Mirrors:** the paper's `fig:", "**Mirrors:** the paper's §")), name
        assert "Differs from the paper" in cap, name
        assert f"src='{name}.png'" in page, name


def test_the_user_study_stand_ins_are_numbers_not_ratings(built: Path):
    index = built / "out" / "paper" / "paper_index"
    assert "not a user study" in (index / "user_study.md").read_text()
    doc = json.loads(next((built / "out" / "paper").rglob("user_study.json")).read_text())
    style = doc["characters"]["char1"]["style"]
    assert set(style) == {"ours", "2D ARAP", "F (unstylised)"}
    assert style["2D ARAP"]["l1"] == 0 and style["2D ARAP"]["ssim"] > 0.99  # at rest the 2D baseline is the drawing
    motion = doc["characters"]["char1"]["motion"]["dab"]
    assert all(0 <= motion[m]["pck"] <= 1 and motion[m]["frames"] > 0 for m in style)


def test_the_index_opens_whole_in_chromium(built: Path):
    from tests.browser.check_page import check

    got = check(built / "out" / "paper" / "paper_index" / "index.html", built / "shot.png")
    assert got["images"] == len(FIGURES) and got["bad_images"] == [] and got["outside_requests"] == []
    assert got["screenshot_std"] > 10


def test_the_variants_are_scored(built: Path):
    out = built / "out" / "paper"
    two = json.loads(next(out.rglob("two_stage.json")).read_text())["characters"]["char1"]
    assert set(two) == {"two-stage", "single net"} and all(0 < v["ssim"] <= 1 for v in two.values())
    ab3 = json.loads(next(out.rglob("ab3_ric.json")).read_text())
    assert ab3["ric"] == "inner" and set(ab3["characters"]["char1"]) == {"frames", "plain + rot90", "RIC inner"}


def test_a_second_make_runs_nothing_and_a_style_change_redraws_only_stylised_figures(built: Path):
    spinup("make", "job.toml", "paper", "--report", "r2.json", cwd=built)
    assert set(statuses(built / "r2.json").values()) == {"cached"}
    (built / "job.toml").write_text(JOB.format(grow=2))  # a stylisation parameter that changes O's alpha
    spinup("make", "job.toml", "paper", "--report", "r3.json", cwd=built)
    ran = {t for (t, _), s in statuses(built / "r3.json").items() if s == "ran"}
    figures_ran = ran & set(FIGURES)
    assert "stylize" in ran and "fig_teaser" in figures_ran
    assert figures_ran <= STYLISED and "arap_2d" not in ran
    assert not ran & {"fig_line_kinds", "fig_contour_removal", "fig_mesh_stages", "fig_geometry_ablation",
                      "train_texture", "train_outline", "render"}
    doc = json.loads((built / "r3.json").read_text())
    assert any(t["task"] == "paper_index" for t in doc["tasks"])
