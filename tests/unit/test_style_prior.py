"""The style prior: its canvas of many characters, fine-tuning from it, the `preview` preset, and its key."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from spinup.errors import InputError, JobError
from spinup.graph import Source
from workflows.drawing_spinup import STYLE_PRIOR

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _pair(h: int, w: int, seed: int):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (6, h, w)).astype(np.float32)
    m = np.zeros((h, w), bool)
    m[h // 4:3 * h // 4, w // 4:3 * w // 4] = True
    x[3] = m
    return x, rng.uniform(-1, 1, (3, h, w)).astype(np.float32), m


def test_pairs_lie_side_by_side_apart_and_every_centre_is_a_characters():
    from tasks.style.train_prior import GAP, enlarge, side_by_side

    pairs = [_pair(64, 64, 0), _pair(48, 40, 1)]
    x, y, centres = side_by_side(pairs)
    assert x.shape == (6, 64, 64 + GAP + 40 + GAP) and y.shape == (3, 64, x.shape[2])
    assert np.array_equal(x[:, :64, :64], pairs[0][0]) and np.array_equal(x[:, :48, 64 + GAP:104 + GAP], pairs[1][0])
    assert (x[:3, :, 64:64 + GAP] == 1).all() and (x[3:, :, 64:64 + GAP] == 0).all()  # white paper, no body
    masks = np.zeros(x.shape[1:], bool)
    masks[:64, :64], masks[:48, 64 + GAP:104 + GAP] = pairs[0][2], pairs[1][2]
    near = np.zeros_like(masks)
    near[:, :64 + 3], near[:, 64 + GAP - 3:104 + GAP + 3] = True, True
    assert near[tuple(centres.T)].all()  # centres lie on a character (mask grown by 3), never between two
    gx, gy, gm = enlarge(*pairs[0], 2)
    assert gx.shape == (6, 128, 128) and gm.sum() == 4 * pairs[0][2].sum() and set(np.unique(gx[3])) <= {0.0, 1.0}


def test_zero_steps_from_a_prior_keep_it_exactly_and_fine_tuning_starts_from_it():
    import torch

    from tasks.style.style_training import train_patches
    from tasks.style.train_texture import StyleTrainParams

    p = StyleTrainParams(width=2, blocks=1)
    x, y, m = _pair(64, 64, 3)
    from tasks.style.style_training import patch_centres

    net, _ = train_patches(p.net_config(), x, y, patch_centres(m), {"steps": 5, "batch": 4, "holdout": 0.0})
    init = {k: v.clone() for k, v in net.state_dict().items()}
    kept, report = train_patches(p.net_config(), x, y, patch_centres(m), {"steps": 0, "holdout": 0.0}, init=init)
    assert report["from_prior"] and report["steps"] == 0
    assert all(torch.equal(kept.state_dict()[k], v) for k, v in init.items())
    with pytest.raises(InputError, match="steps = 0 without a style prior"):
        train_patches(p.net_config(), x, y, patch_centres(m), {"steps": 0, "holdout": 0.0})


def test_a_prior_of_another_shape_is_refused_in_one_line(tmp_path: Path):
    from tasks.style.style_net import build
    from tasks.style.style_training import prior_state, save_weights
    from tasks.style.train_texture import StyleTrainParams

    p = StyleTrainParams(width=2, blocks=1)
    save_weights(tmp_path / "w.pt", build(**p.net_config()))
    assert prior_state(tmp_path / "w.pt", p.net_config(), "prior")  # the same shape loads
    with pytest.raises(InputError, match=r"^prior: the prior's net differs in blocks, widths .*\"none\"$"):
        prior_state(tmp_path / "w.pt", StyleTrainParams(width=4, blocks=2).net_config(), "prior")


def test_the_shipped_prior_is_small_and_loads_into_the_default_nets():
    from tasks.style.style_training import prior_state
    from tasks.style.train_outline import TrainOutlineParams
    from tasks.style.train_texture import TrainTextureParams

    for role, params in (("texture", TrainTextureParams()), ("outline", TrainOutlineParams())):
        assert STYLE_PRIOR[role].is_file() and STYLE_PRIOR[role].stat().st_size <= 5e6
        assert prior_state(STYLE_PRIOR[role], params.net_config(), role)


def _readers_of_the_prior(loaded) -> set[str]:
    """Tasks of the nodes that read the style prior, directly or through another node."""
    nodes = list(loaded.graph.nodes.values())
    reads: dict[str, bool] = {}

    def reads_prior(n) -> bool:
        if n.id not in reads:
            reads[n.id] = False
            for v in n.inputs.values():
                for x in (v if isinstance(v, list) else [v]):
                    if isinstance(x, Source) and x.role == "options.style_prior" or hasattr(x, "inputs") and reads_prior(x):
                        reads[n.id] = True
        return reads[n.id]

    return {n.task for n in nodes if reads_prior(n)}


@pytest.fixture()
def job(tmp_path: Path) -> Path:
    for f in ("texture.png", "mask.png", "char_cfg.yaml"):
        shutil.copy(EXAMPLES / "characters" / "char1" / f, tmp_path / f)
    shutil.copy(EXAMPLES / "motions" / "dab.bvh", tmp_path / "dab.bvh")
    (tmp_path / "job.toml").write_text('preset = "tiny"\n[[characters]]\nname = "c"\ndrawing = "texture.png"\n'
                                       'mask = "mask.png"\njoints = "char_cfg.yaml"\n'
                                       '[[motions]]\nname = "dab"\nbvh = "dab.bvh"\n')
    return tmp_path / "job.toml"


def test_the_prior_is_an_input_of_exactly_the_style_tasks(job: Path):
    from spinup import runs

    loaded = runs.load(job, [])
    priors = {n.task: n.inputs["prior"] for n in loaded.graph.nodes.values() if n.task.startswith("train_")}
    assert {t: s.path for t, s in priors.items()} == {"train_texture": STYLE_PRIOR["texture"],
                                                      "train_outline": STYLE_PRIOR["outline"]}
    # a file input: its content is in the key, so a retrained prior re-keys these and nothing upstream
    assert _readers_of_the_prior(loaded) == {"train_texture", "train_outline", "stylize", "encode"}
    folder = job.parent / "prior"
    folder.mkdir()
    for role, path in STYLE_PRIOR.items():
        shutil.copy(path, folder / f"{role}.pt")
    own = runs.load(job, [], options={"style_prior": str(folder)})
    assert {n.inputs["prior"].path for n in own.graph.nodes.values() if n.task.startswith("train_")} == {
        folder / "texture.pt", folder / "outline.pt"}
    none = runs.load(job, [], options={"style_prior": "none"})
    assert _readers_of_the_prior(none) == set()
    (folder / "outline.pt").unlink()
    with pytest.raises(JobError, match=r"options.style_prior.*outline.pt not found"):
        runs.load(job, [], options={"style_prior": str(folder)})


def test_the_preview_preset_trains_nothing_and_keeps_the_rest_of_the_chain(job: Path):
    from spinup import runs

    job.write_text(job.read_text().replace('preset = "tiny"', 'preset = "preview"'))
    loaded = runs.load(job, [])
    steps = {n.task: n.params.steps for n in loaded.graph.nodes.values() if n.task.startswith("train_")}
    assert steps == {"train_texture": 0, "train_outline": 0}
    assert all(n.inputs.get("prior") is not None for n in loaded.graph.nodes.values() if n.task.startswith("train_"))


def test_the_report_says_a_preview_is_one(job: Path):
    from spinup import runs
    from spinup.report import PREVIEW_NOTE, is_preview, render_html

    assert not is_preview(runs.load(job, []).graph.nodes.values())
    job.write_text(job.read_text().replace('preset = "tiny"', 'preset = "preview"'))
    assert is_preview(runs.load(job, []).graph.nodes.values())
    assert PREVIEW_NOTE in render_html(job, [], preview=True) and PREVIEW_NOTE not in render_html(job, [])
