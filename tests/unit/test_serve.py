"""`spinup serve` without a browser: hostile uploads and paths, the loopback bind, the job file it writes."""

from __future__ import annotations

import io
import json
import tomllib
from pathlib import Path

import pytest
from conftest import EXAMPLES
from served import request, serving, wait_build

PNG = (EXAMPLES / "characters" / "char1" / "texture.png").read_bytes()


def tree(root: Path) -> set[str]:
    """Every path under `root` but the store's own (its SQLite side files come and go)."""
    return {str(p.relative_to(root)) for p in root.rglob("*") if not {".uploads", ".spinup"} & set(p.parts)}


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A served project (tiny preset) with char1 uploaded and prepared; yields (base URL, DIR)."""
    root = tmp_path_factory.mktemp("serve") / "proj"
    root.mkdir()
    (root / "job.toml").write_text('preset = "tiny"\n')
    with serving(root, jobs=1) as (base, _app):
        status, body = request(base, "POST", "/api/drawings?filename=char1.png", PNG)
        assert status == 200, body
        done = wait_build(base, json.loads(body)["build"])
        assert done["error"] is None and done["ran"] == ["prepare (char1)"], done
        yield base, root


@pytest.mark.parametrize("name", ["../../x.png", "/etc/x.png", "a%00b.png", "..", "dir%2Fx.png", "a%5C..%5Cx.png", ""])
def test_path_like_upload_names_are_refused_and_write_nothing(project, name):
    base, root = project
    before, outside = tree(root), tree(root.parent)
    status, body = request(base, "POST", f"/api/drawings?filename={name}", PNG)
    assert status == 400 and "expected a plain file name" in json.loads(body)["error"], (status, body)
    assert tree(root) == before and tree(root.parent) == outside


@pytest.mark.parametrize("data, field, path", [
    (b"not an image at all", "drawing", "/api/drawings?filename=x.png"),
    (b"\x89PNG\r\n\x1a\n" + b"\0" * 100, "drawing", "/api/drawings?filename=x.png"),  # a PNG signature, no image
    (PNG, "bvh", "/api/motions?filename=walk.bvh"),
    (b"", "drawing", "/api/drawings?filename=x.png"),
])
def test_wrong_type_uploads_are_refused(project, data, field, path):
    base, root = project
    before = tree(root)
    status, body = request(base, "POST", path, data)
    assert status in (400, 415), (status, body)
    assert "expected" in json.loads(body)["error"]
    assert tree(root) == before


def test_an_uploaded_bvh_becomes_a_motion_to_pick(project):
    base, root = project
    status, body = request(base, "POST", "/api/motions?filename=my%20walk.bvh",
                           (EXAMPLES / "motions" / "zombie.bvh").read_bytes())
    assert status == 200 and json.loads(body) == {"motion": "my_walk"}, body
    assert "my_walk" in json.loads(request(base, "GET", "/api/state")[1])["motions"]
    assert (root / "motions" / "my_walk.bvh").read_bytes() == (EXAMPLES / "motions" / "zombie.bvh").read_bytes()


def test_oversized_uploads_are_refused_with_the_cli_limit(project, monkeypatch):
    base, root = project
    before = tree(root)
    monkeypatch.setenv("SPINUP_MAX_INPUT_BYTES", "1000")  # the CLI's own override (spinup.job.input_cap)
    status, body = request(base, "POST", "/api/drawings?filename=big.png", PNG)
    assert status == 413 and "over the limit of 0.0 MB for a drawing file" in json.loads(body)["error"], body
    status, body = request(base, "POST", "/api/characters/char1/mask", PNG)
    assert status == 413, body
    assert tree(root) == before


def test_browser_paths_never_leave_the_project(project, tmp_path):
    base, root = project
    (root.parent / "secret.txt").write_text("TOPSECRET-42")
    (root / "out" / "link.txt").symlink_to(root.parent / "secret.txt")
    for path in ["/files/../job.toml", "/files/%2e%2e/job.toml", "/files/..%2fsecret.txt", "/files//etc/passwd",
                 "/files/char1/../../secret.txt", "/files/link.txt", "/files/char1/prepare/%00.png",
                 "/api/characters/..%2F..%2Fx/drawing", "/api/characters/nobody/drawing", "/static/..%2Fapp.py"]:
        status, body = request(base, "GET", path)
        assert status in (400, 404), (path, status)
        assert b"TOPSECRET-42" not in body and b"root:" not in body, path
    status, body = request(base, "GET", "/files/char1/prepare/overlay.png")
    assert status == 200 and body.startswith(b"\x89PNG")


def test_changes_need_the_page_header_and_a_loopback_host(project):
    base, root = project
    before = tree(root)
    status, _ = request(base, "POST", "/api/drawings?filename=x.png", PNG, headers={"X-Spinup": "0"})
    assert status == 403  # a form on another site cannot add the header without a preflight
    status, _ = request(base, "GET", "/api/state", headers={"Host": "evil.example:80"})
    assert status == 400  # DNS rebinding: a foreign name resolving to 127.0.0.1
    assert tree(root) == before


def test_bad_masks_and_joints_are_refused_with_one_line(project):
    from PIL import Image

    base, root = project
    buf = io.BytesIO()
    Image.new("RGBA", (10, 10), (255, 0, 0, 255)).save(buf, "PNG")
    status, body = request(base, "POST", "/api/characters/char1/mask", buf.getvalue())
    assert status == 400 and "expected the drawing's 508x602" in json.loads(body)["error"]
    buf = io.BytesIO()
    Image.new("RGBA", (508, 602), (0, 0, 0, 0)).save(buf, "PNG")
    status, body = request(base, "POST", "/api/characters/char1/mask", buf.getvalue())
    assert status == 400 and "mask is empty" in json.loads(body)["error"]
    status, body = request(base, "GET", "/api/characters/char1/joints")
    sk = json.loads(body)["skeleton"]
    cycle = [{**j, "parent": "neck"} if j["parent"] is None else j for j in sk]
    outside = [{**j, "loc": [9999, 5]} if j["name"] == "left_hand" else j for j in sk]
    for bad, words in [(cycle, "root joints"), (outside, "lies outside the 508x602 drawing"),
                       ({"template": "octopus"}, "expected one of biped, quadruped, six_arms")]:
        body_in = json.dumps(bad if isinstance(bad, dict) else {"skeleton": bad}).encode()
        status, body = request(base, "POST", "/api/characters/char1/joints", body_in,
                               headers={"Content-Type": "application/json"})
        assert status == 400 and words in json.loads(body)["error"], body
    assert not (root / "characters" / "char1" / "mask.png").exists()
    assert not (root / "characters" / "char1" / "char_cfg.yaml").exists()


def test_a_template_writes_an_animated_drawings_tree_and_its_retarget_config(project):
    import yaml

    base, root = project
    status, body = request(base, "POST", "/api/characters/char1/joints", json.dumps({"template": "quadruped"}).encode())
    assert status == 200, body
    wait_build(base, json.loads(body)["build"])
    cfg = yaml.safe_load((root / "characters" / "char1" / "char_cfg.yaml").read_text())
    pig = yaml.safe_load((EXAMPLES / "characters" / "pig" / "char_cfg.yaml").read_text())
    assert (cfg["width"], cfg["height"]) == (508, 602)
    assert [(j["name"], j["parent"]) for j in cfg["skeleton"]] == [(j["name"], j["parent"]) for j in pig["skeleton"]]
    assert all(0 <= j["loc"][0] < 508 and 0 <= j["loc"][1] < 602 for j in cfg["skeleton"])
    job = tomllib.loads((root / "job.toml").read_text())
    ch = job["characters"][0]
    assert ch["joints"] == "characters/char1/char_cfg.yaml" and ch["retarget"] == "characters/char1/retarget.yaml"
    assert (root / ch["retarget"]).read_bytes() == (EXAMPLES / "characters" / "pig" / "four_legs.yaml").read_bytes()
    status, body = request(base, "POST", "/api/characters/char1/joints", json.dumps({"template": "biped"}).encode())
    wait_build(base, json.loads(body)["build"])
    assert "retarget" not in tomllib.loads((root / "job.toml").read_text())["characters"][0]


def test_serve_binds_loopback_only(monkeypatch, tmp_path):
    import argparse

    import uvicorn

    from workflows.serve import run_serve

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(kw))
    run_serve(argparse.Namespace(dir=tmp_path, port=8123, jobs=1, store=None))
    assert seen["host"] == "127.0.0.1" and seen["port"] == 8123


def test_job_writer_round_trips():
    from workflows.serve.project import dump_toml

    doc = {"preset": "tiny", "params": {"prepare": {"margin": 0.1, "seg_method": "ink"}},
           "characters": [{"name": "a", "drawing": 'x "y".png', "params": {"prepare": {"resolution": 128}}}],
           "cameras": [{"name": "orbit", "orbit": True}]}
    assert tomllib.loads(dump_toml(doc)) == doc


def test_serve_command_line_errors_are_one_line(tmp_path):
    from conftest import spinup

    (tmp_path / "f").write_text("x")
    for args, words in [(["--port", "70000"], "expected 1-65535"), (["f"], "expected a project folder"),
                        (["--store", "s"], "expected no --store")]:
        p = spinup("serve", *args, cwd=tmp_path, check=False)
        assert p.returncode == 2 and p.stderr.count("\n") == 1 and words in p.stderr, p.stderr


def test_a_phone_photo_is_edited_the_way_it_is_shown(tmp_path):
    """A JPEG stored sideways with an EXIF orientation: prepare, the browser and the mask all see it upright."""
    from PIL import Image

    upright = Image.open(EXAMPLES / "characters" / "char1" / "texture.png").convert("RGB")  # 508 x 602
    exif = Image.Exif()
    exif[0x0112] = 6  # "rotate 90 degrees clockwise to show"
    buf = io.BytesIO()
    upright.transpose(Image.Transpose.ROTATE_90).save(buf, "JPEG", quality=92, exif=exif)  # stored 602 x 508
    root = tmp_path / "proj"
    root.mkdir()
    (root / "job.toml").write_text('preset = "tiny"\n')
    with serving(root, jobs=1) as (base, _app):
        status, body = request(base, "POST", "/api/drawings?filename=IMG_0042.JPG", buf.getvalue())
        assert status == 200, body
        assert wait_build(base, json.loads(body)["build"])["error"] is None
        status, mask = request(base, "GET", "/api/characters/IMG_0042/mask")
        assert status == 200 and Image.open(io.BytesIO(mask)).size == (508, 602)
        joints = json.loads(request(base, "GET", "/api/characters/IMG_0042/joints")[1])
        assert (joints["width"], joints["height"]) == (508, 602)
        neck = next(j["loc"] for j in joints["skeleton"] if j["name"] == "neck")
        foot = next(j["loc"] for j in joints["skeleton"] if j["name"] == "left_foot")
        assert neck[1] < foot[1]  # head up, feet down, as the photo is shown
    assert (root / "characters" / "IMG_0042" / "drawing.jpg").read_bytes() == buf.getvalue()
