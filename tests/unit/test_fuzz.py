"""Property-based fuzzing (hypothesis) of what users and disks feed: BVH (whole files and their MOTION
headers), job files, joints YAML, images, and the store's own files (run records, action entries,
objects, the stat cache).

Every case must end in a result or one SpinupError subclass with a one-line message: never another
exception (a traceback); a damaged store file loses nothing (the store campaign's invariant).
Deterministic (derandomize) and bounded: N_CASES examples per campaign, times $SPINUP_FUZZ_SCALE
(default 1; docs/hardening.md quotes the scaled campaign: SPINUP_FUZZ_SCALE=2 is over 2,000 cases).
"""

from __future__ import annotations

import os

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from spinup.errors import InputError, JobError, SpinupError  # noqa: E402

_SCALE = max(1, int(os.environ.get("SPINUP_FUZZ_SCALE") or 1))
N_CASES = {k: n * _SCALE for k, n in  # docs/hardening.md quotes the total
           {"bvh": 300, "job": 200, "image": 300, "bvh_header": 100, "yaml": 100, "store": 60}.items()}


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
              "workflow", '"os"', '"tiny"', "cameras", "{}", "\0", "\\u0000", "é",
              # issue 30: modules as workflows, cameras out of range, deep nesting, names with newlines
              '"this"', '"tests.regress.fixture_wf"', "[[cameras]]", "azimuth", "400", "elevation", "x = " + "[" * 40,
              "{a=" * 40, '"a\\n"', "\x1b[31m"]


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
    import os

    from tasks.common.raster import read_mask, read_rgba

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


# -- BVH MOTION headers: frame counts and frame times -------------------------------------------------

FRAME_TIMES = ["1e308", "1e-320", "3600", "1e6", "0", "-1", "nan", "inf", "0.0333333", "1", "1.0001", "0.0001",
               "0.00009", "1e-5", "5e-324", "1e309", "0x10", "1_0", "٣"]


@FUZZ(N_CASES["bvh_header"])
@given(st.one_of(st.sampled_from(["0", "1", "2", "4000", "500001", "-2", "1e3", "3601"]), st.integers(-5, 10**7).map(str)),
       st.one_of(st.sampled_from(FRAME_TIMES), st.floats().map(repr), st.floats(1e-6, 10.0).map(str)))
def test_fuzz_bvh_motion_header(frames: str, frame_time: str):
    import numpy as np

    from tasks.motion.bvh import MAX_DURATION_S, MAX_FRAME_TIME, MIN_FRAME_TIME, parse_bvh
    from tasks.motion.retarget_solve import resample

    head, _, _ = GOOD_BVH.partition("MOTION")
    rows = "".join("0 90 0 0 0 0 1 2 3\n" for _ in range(min(max(int(float(frames)) if frames.lstrip("-").isdigit() else 0, 0), 3)))
    try:
        b = parse_bvh(f"{head}MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n{rows}")
    except InputError as e:
        assert str(e).startswith("bvh: ") and "\n" not in str(e) and len(str(e)) < 400
        return
    assert MIN_FRAME_TIME <= b.frame_time <= MAX_FRAME_TIME and b.num_frames * b.frame_time <= MAX_DURATION_S
    motion = {"rotations": np.zeros((b.num_frames, 2, 4)), "translations": np.zeros((b.num_frames, 2, 3)),
              "frame_time": b.frame_time}
    try:
        times, _, _ = resample(motion, 240.0)
        assert len(times) <= 36_000
    except InputError as e:
        assert "\n" not in str(e)


# -- joints YAML (char_cfg.yaml) ------------------------------------------------------------------------

GOOD_CFG = """width: 100
height: 120
skeleton:
- {name: root, loc: [50, 60], parent: null}
- {name: hip, loc: [50, 60], parent: root}
- {name: torso, loc: [50, 40], parent: hip}
"""
YAML_TOKENS = ["&a ", "*a", "&b [*a,*a,*a,*a,*a,*a,*a,*a,*a]", "[", "]", "{", "}", "- ", ": ", "\n", "  ",
               "!!python/tuple ", "!!python/object:os.system ", "!!binary ", "null", "~", "1e999", "-1", ".nan",
               "name", "loc", "parent", "skeleton", "[" * 70, "]" * 70, "? ", "|", ">", "'", '"', "%YAML 1.1\n",
               "---\n", "...\n", "\t", "\0", "\ufeff", "é"]


@FUZZ(N_CASES["yaml"])
@given(st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 7),
                          st.one_of(st.sampled_from(YAML_TOKENS), st.text(max_size=5))), max_size=6))
def test_fuzz_joints_yaml(tmp_path, e):
    from tasks.common.joint_tree import read_tree
    from tasks.common.joints import read_joints

    p = tmp_path / "char_cfg.yaml"
    p.write_text(_mutate(GOOD_CFG, e), encoding="utf-8", errors="surrogatepass")
    for read in (read_joints, read_tree):
        try:
            read(p, (100, 120), "joints")
        except InputError as err:
            assert "\n" not in str(err) and len(str(err)) < 1000, str(err)[:200]


# -- the store's own files: run records, pins, action entries, objects, the stat cache ------------------

STORE_DAMAGE = ["flip", "truncate", "empty", "symlink", "directory"]


@pytest.fixture(scope="module")
def built_store(tmp_path_factory):
    """A textjob built into a store (records, pin, stat-cache rows), and its export: what must never be lost."""
    import time

    from conftest import InlineExecutor, TextJob

    from spinup import runs
    from store import Store

    root = tmp_path_factory.mktemp("fuzzjob")
    job = TextJob(root, chars=("a", "b"), motions=("walk",))
    st = Store(root / "base").init()
    runs.make(runs.load(job.path), st, InlineExecutor(), lambda e: None, pin="keep")
    time.sleep(2.1)  # past the stat cache's racy window, so the next make records its rows
    runs.make(runs.load(job.path), st, InlineExecutor(), lambda e: None)
    reference = _export(job, st, root / "ref")
    if st.stats._conn is not None:
        st.stats._conn.close()  # folds the WAL into statcache.sqlite: the copies start from one file
    files = sorted(p for p in (root / "base").rglob("*") if p.is_file() and not p.name.endswith((".lock", "-wal", "-shm"))
                   and p.parts[-2] != "logs" and p.name != "FORMAT")
    sources = {p: p.read_bytes() for p in root.glob("*.*") if p.suffix in (".txt", ".bvh", ".toml")}
    return job, root / "base", [p.relative_to(root / "base") for p in files], reference, sources


def _export(job, st, dest) -> dict[str, bytes]:
    from spinup import runs

    written, missing = runs.export(runs.load(job.path), st, dest)
    assert not missing
    return {p.relative_to(dest).as_posix(): p.read_bytes() for p in written}


@FUZZ(N_CASES["store"])
@given(st.data())
def test_fuzz_store_files(built_store, tmp_path_factory, data):
    import shutil

    from conftest import InlineExecutor

    from spinup import runs
    from store import Store, maintenance

    job, base, files, reference, sources = built_store
    rel = data.draw(st.sampled_from(files))
    how = data.draw(st.sampled_from(STORE_DAMAGE))
    root = tmp_path_factory.mktemp("fz") / "s"
    shutil.copytree(base, root, symlinks=True)
    target = root / rel
    blob = target.read_bytes()
    os.chmod(target, 0o644)
    if how == "flip":
        b = bytearray(blob)
        for pos, bit in data.draw(st.lists(st.tuples(st.integers(0, max(len(b) - 1, 0)), st.integers(0, 7)), min_size=1, max_size=4)):
            if b:
                b[pos] ^= 1 << bit
        target.write_bytes(bytes(b))
    elif how == "truncate":
        target.write_bytes(blob[: data.draw(st.integers(0, max(len(blob) - 1, 0)))])
    elif how == "empty":
        target.write_bytes(b"")
    elif how == "symlink":
        target.unlink()
        target.symlink_to(root / data.draw(st.sampled_from(files)))
    else:
        target.unlink()
        target.mkdir()
    store = Store(root)
    for step in (lambda: maintenance.verify(store), lambda: maintenance.du(store, []),
                 lambda: _gc(store), lambda: runs.dry_run(runs.load(job.path), store)):
        try:
            step()
        except SpinupError as e:
            assert "\n" not in str(e), str(e)
    done = runs.make(runs.load(job.path), store, InlineExecutor(), lambda e: None)
    assert {o.status for o in done.values()} <= {"ran", "cached"}, [(o.node.id, o.status, o.error) for o in done.values()]
    ran = sum(o.status == "ran" for o in done.values())
    assert ran <= 2, f"{rel} ({how}): {ran} tasks ran again: gc lost results"  # at most the damaged entry's chain
    assert _export(job, store, root.parent / "out") == reference  # 0 files lost or wrong
    assert all(p.read_bytes() == b for p, b in sources.items())  # the user's files untouched


def _gc(store):
    from store import maintenance

    with store.session_lock(exclusive=True):
        return maintenance.gc(store)
