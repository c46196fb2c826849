"""Bad input through the real CLI: one line `error: ...`, exit 1, and a store that still verifies."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from conftest import EXAMPLES, spinup

CHAR = EXAMPLES / "characters" / "char1"


def write_job(root: Path, drawing="d.png", mask="m.png", joints="j.yaml", extra="") -> None:
    lines = [extra + 'preset = "tiny"', "[[characters]]", 'name = "c"', f'drawing = "{drawing}"']
    lines += [f'mask = "{mask}"'] if mask else []
    lines += [f'joints = "{joints}"'] if joints else []
    lines += ["[options]", 'contour = "baseline"']  # these cases are about prepare, not the model
    (root / "job.toml").write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("bad")
    for src, dst in (("texture.png", "d.png"), ("mask.png", "m.png"), ("char_cfg.yaml", "j.yaml")):
        shutil.copy(CHAR / src, root / dst)
    write_job(root)
    spinup("make", "job.toml", "--until", "prepare", cwd=root)  # a store with real results to protect
    return root


def _cut_joint(text: str) -> str:
    i = text.index("- loc:", text.index("name: left_elbow") - 60)
    j = text.index("- loc:", text.index("name: left_elbow"))
    return text[:i] + text[j:]


CASES = {
    "missing file": (lambda r: write_job(r, drawing="nope.png"), "file not found"),
    "text named .png": (lambda r: ((r / "t.png").write_text("not an image"), write_job(r, drawing="t.png")),
                        "drawing"),
    "mask of another size": (lambda r: (shutil.copy(EXAMPLES / "characters" / "char2" / "mask.png", r / "m2.png"),
                                        write_job(r, mask="m2.png")), "expected the same size"),
    "empty mask": (lambda r: (_empty_mask(r), write_job(r, mask="m0.png")), "mask"),
    "missing joint": (lambda r: ((r / "j2.yaml").write_text(_cut_joint((r / "j.yaml").read_text())),
                                 write_job(r, joints="j2.yaml")), "left_elbow"),
    "joint outside image": (lambda r: ((r / "j3.yaml").write_text((r / "j.yaml").read_text().replace(
        "  - 449\n", "  - 4490\n", 1)), write_job(r, joints="j3.yaml")), "joints"),
    "unknown job key": (lambda r: write_job(r, extra="colour = 3\n"), "key 'colour': unknown key"),
    "30k x 30k png": (lambda r: (_bomb_png(r), write_job(r, drawing="bomb.png")), "over the limit of 40.0 MP"),
    "system file as drawing": (lambda r: write_job(r, drawing="/etc/passwd"), "is a text file; expected a PNG"),
    "malformed toml": (lambda r: (r / "job.toml").write_text("[[characters]\nname = 'c'\n"), "malformed TOML"),
}


def _bomb_png(root: Path) -> None:
    from hostile import png_bytes

    (root / "bomb.png").write_bytes(png_bytes(30000, 30000))


def test_a_system_file_named_as_a_drawing_is_never_copied_or_echoed(built: Path, tmp_path: Path):
    secret = tmp_path / "secret"
    secret.write_text("root:x:0:0:hunter2:/root:/bin/bash\n")
    write_job(built, drawing=str(secret))
    try:
        p = spinup("make", "job.toml", "--until", "prepare", cwd=built, check=False)
    finally:
        write_job(built)
    assert p.returncode == 1 and "hunter2" not in p.stderr + p.stdout and "root:x" not in p.stderr
    from store import hash_bytes

    digest = hash_bytes(secret.read_bytes())
    assert not list((built / ".spinup").rglob(digest))  # refused before it was copied into the store


def _empty_mask(root: Path) -> None:
    import numpy as np
    from PIL import Image

    w, h = Image.open(root / "m.png").size
    Image.fromarray(np.zeros((h, w), np.uint8)).save(root / "m0.png")


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_gives_one_line_error(built: Path, case: str):
    setup, fragment = CASES[case]
    setup(built)
    try:
        p = spinup("make", "job.toml", "--until", "prepare", cwd=built, check=False)
    finally:
        write_job(built)
    assert p.returncode == 1, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert fragment in lines[0], lines[0]
    print(f"{case}: {lines[0]}")
    assert ".spinup/objects" not in lines[0] and "Traceback" not in p.stdout + p.stderr
    spinup("store", "verify", cwd=built)
    st = spinup("make", "job.toml", "--until", "prepare", cwd=built)
    assert "cached    prepare" in st.stdout  # the good result was never touched
