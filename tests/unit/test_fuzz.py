"""Property-based fuzzing (hypothesis) of the parsers users feed: BVH, job files, images.

Every case must end in a result or one SpinupError subclass with a one-line message: never another
exception (a traceback). Deterministic (derandomize) and bounded: N_CASES examples per campaign.
"""

from __future__ import annotations


import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from spinup.errors import InputError, JobError, SpinupError  # noqa: E402

N_CASES = {"bvh": 300, "job": 200, "image": 300}  # docs/hardening.md quotes the total


def FUZZ(n: int):
    return settings(max_examples=n, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


GOOD_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 1 2 3
0 91 0 5 0 0 1 2 3
"""
TOKENS = ["HIERARCHY", "ROOT", "JOINT", "End", "Site", "{", "}", "OFFSET", "CHANNELS", "MOTION", "Frames:",
          "Frame", "Time:", "Xposition", "Zrotation", "3", "6", "0", "-1", "1e999", "nan", "inf", "0.0", "\n", " ",
          "\t", "\ufeff", "\0", "é", "999999999999"]


def _mutate(base: str, edits: list[tuple[int, int, str]]) -> str:
    s = base
    for pos, cut, ins in edits:
        p = pos % (len(s) + 1)
        s = s[:p] + ins + s[p + cut % 8:]
    return s


edits = st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 7),
                           st.one_of(st.sampled_from(TOKENS), st.text(max_size=6))), max_size=6)


@FUZZ(N_CASES["bvh"])
@given(st.one_of(edits.map(lambda e: _mutate(GOOD_BVH, e)),
                 st.lists(st.sampled_from(TOKENS), max_size=60).map(" ".join),
                 st.binary(max_size=200)))
def test_fuzz_bvh_parser(data):
    from tasks.motion.bvh import parse_bvh

    try:
        b = parse_bvh(data)
    except InputError as e:
        assert str(e).startswith("bvh: ") and "\n" not in str(e)
        return
    assert b.values.shape == (b.num_frames, sum(len(c) for c in b.channels))
    b.local_rotations()
    b.local_translations()


GOOD_JOB = """workflow = "enginewf"
[[characters]]
name = "a"
drawing = "a.txt"
[[motions]]
name = "walk"
bvh = "walk.bvh"
[params.wf_upper]
repeat = 2
"""
JOB_TOKENS = ["[[characters]]", "[[motions]]", "[params.wf_upper]", "[options]", "name", "=", '"', "'", "a",
              "drawing", "../../etc/passwd", "/etc/passwd", "repeat", "-1", "1e9", "true", "[", "]", "\n", "preset",
              "workflow", '"os"', '"tiny"', "cameras", "{}", "\0", "\\u0000", "é"]


@FUZZ(N_CASES["job"])
@given(st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 7),
                          st.one_of(st.sampled_from(JOB_TOKENS), st.text(max_size=5))), max_size=5))
def test_fuzz_job_files(tmp_path, e):
    from spinup.job import load_job

    root = tmp_path
    (root / "a.txt").write_text("drawing a")
    (root / "walk.bvh").write_text("motion walk")
    path = root / "job.toml"
    path.write_text(_mutate(GOOD_JOB, e), encoding="utf-8", errors="surrogatepass")
    try:
        load_job(path)
    except SpinupError as err:
        assert isinstance(err, JobError) and "\n" not in str(err).strip(), str(err)


def _image(draw) -> bytes:
    import cv2
    import numpy as np

    h, w = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    ch = draw(st.sampled_from([1, 3, 4]))
    img = np.zeros((h, w, ch), np.uint8) + draw(st.integers(0, 255))
    ext = draw(st.sampled_from([".png", ".jpg"]))
    if ext == ".jpg" and ch == 4:
        img = img[:, :, :3]
    data = bytearray(cv2.imencode(ext, img)[1].tobytes())
    for pos, val in draw(st.lists(st.tuples(st.integers(0, len(data) - 1), st.integers(0, 255)), max_size=8)):
        data[pos] = val  # flip header and body bytes: sizes, chunk lengths, markers
    return bytes(data[: draw(st.integers(0, len(data)))] if draw(st.booleans()) else data)


@FUZZ(N_CASES["image"])
@given(st.one_of(st.composite(lambda draw: _image(draw))(), st.binary(max_size=100).map(lambda b: b"\x89PNG\r\n\x1a\n" + b),
                 st.binary(max_size=100).map(lambda b: b"\xff\xd8\xff" + b), st.binary(max_size=60)))
def test_fuzz_image_inputs(tmp_path, data: bytes):
    from tasks.common.raster import read_mask, read_rgba

    import os

    p = tmp_path / "d.png"
    p.write_bytes(data)
    os.environ["SPINUP_MAX_PIXELS"] = "4096"  # a flipped size byte must hit the cap, not a 40 MP decode
    try:
        for read in (lambda: read_rgba(p, "drawing"), lambda: read_mask(p, "mask")):
            try:
                read()
            except InputError as err:
                assert "\n" not in str(err)
    finally:
        del os.environ["SPINUP_MAX_PIXELS"]
