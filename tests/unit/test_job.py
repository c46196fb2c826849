"""Job files: the accepted form, parameter layering, and one-line errors naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from spinup.errors import JobError
from spinup.job import load_job

GOOD = '''
preset = "tiny"
[[characters]]
name = "c1"
drawing = "d.png"
mask = "m.png"
[characters.params.prepare]
margin = 0.2
[[characters]]
name = "c2"
drawing = "d.png"
[[motions]]
name = "walk"
bvh = "w.bvh"
[[cameras]]
name = "front"
[[cameras]]
name = "side"
azimuth = 90
[params.prepare]
margin = 0.1
'''


@pytest.fixture
def jobdir(tmp_path: Path) -> Path:
    for f in ("d.png", "m.png", "w.bvh"):  # just the first bytes load_job sniffs (PNG magic, HIERARCHY)
        (tmp_path / f).write_bytes(b"HIERARCHY\n" if f.endswith(".bvh") else b"\x89PNG\r\n\x1a\n")
    return tmp_path


def test_accepts_documented_form_and_layers_params(jobdir: Path):
    (jobdir / "job.toml").write_text(GOOD)
    job = load_job(jobdir / "job.toml")
    assert [c.name for c in job.characters] == ["c1", "c2"]
    assert job.characters[0].drawing == jobdir / "d.png"  # relative to the job file
    assert job.cameras[1].azimuth == 90.0
    p1 = job.params_for("prepare", job.characters[0].params)
    p2 = job.params_for("prepare", job.characters[1].params)
    assert (p1.margin, p2.margin) == (0.2, 0.1)
    assert p1.resolution == 128  # from the tiny preset


@pytest.mark.parametrize("text, fragment", [
    ('[[characters]]\nname = "c"\ndrawng = "d.png"\n', "key 'characters[0].drawng': unknown key"),
    ('[[characters]]\nname = "c"\n', "key 'characters[0].drawing': field required"),
    ('[[characters]]\nname = "c"\ndrawing = "nope.png"\n', "key 'characters[0].drawing': file not found"),
    ('[[characters]]\nname = "c"\ndrawing = "d.png"\n[params.prepare]\nresolution = "big"\n',
     "key 'params.prepare.resolution'"),
    ('[[characters]]\nname = "c"\ndrawing = "d.png"\n[params.prepare]\nresolutoin = 3\n',
     "key 'params.prepare.resolutoin': unknown key"),
    ('[[characters]]\nname = "c"\ndrawing = "d.png"\n[params.nosuchtask]\nx = 1\n', "unknown task 'nosuchtask'"),
    ('preset = "huge"\n[[characters]]\nname = "c"\ndrawing = "d.png"\n', "unknown preset 'huge'"),
    ('[[characters]]\nname = "c"\ndrawing = "d.png"\n[[characters]]\nname = "c"\ndrawing = "d.png"\n',
     "name 'c' appears twice"),
    ('[[characters]]\nname = "a b"\ndrawing = "d.png"\n', "key 'characters[0].name'"),
    ('[[characters]\nname = "c"\n', "malformed TOML"),
    ('bogus = 1\n[[characters]]\nname = "c"\ndrawing = "d.png"\n', "key 'bogus': unknown key"),
])
def test_errors_name_file_and_key(jobdir: Path, text: str, fragment: str):
    (jobdir / "job.toml").write_text(text)
    with pytest.raises(JobError) as e:
        load_job(jobdir / "job.toml")
    msg = str(e.value)
    assert fragment in msg and str(jobdir / "job.toml") in msg and "\n" not in msg, msg


def test_missing_job_file(tmp_path: Path):
    with pytest.raises(JobError, match="job file not found"):
        load_job(tmp_path / "none.toml")
