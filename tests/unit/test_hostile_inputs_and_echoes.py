"""Hostile job files, YAML, BVH headers, drawings, unreadable
objects, echoes. Each test fails on the code before the fix (docs/hardening.md)."""

from __future__ import annotations

import builtins
import os
import sys
from pathlib import Path

import pytest

from spinup.errors import InputError, JobError

BVH_HEAD = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 3 Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 0 5 0
  }
}
MOTION
Frames: 2
Frame Time: %s
0 0 0
0 1 0
"""


def _job(tmp_path: Path, body: str, name: str = "job.toml") -> Path:
    (tmp_path / "a.txt").write_text("drawing a")
    (tmp_path / "walk.bvh").write_text("motion walk")
    p = tmp_path / name
    p.write_text('workflow = "enginewf"\n' + body)
    return p


CHAR = '[[characters]]\nname = "a"\ndrawing = "a.txt"\n'


# -- job files -------------------------------------------------------------------------------------


def test_a_toml_nested_100000_deep_is_a_job_error(tmp_path: Path):
    from spinup.job import load_job

    p = _job(tmp_path, "x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(JobError, match="nested") as e:
        load_job(p)
    assert "\n" not in str(e.value)


def test_a_job_file_over_the_size_limit_is_refused_unparsed(tmp_path: Path, monkeypatch):
    import tomllib

    from spinup.job import load_job

    p = _job(tmp_path, CHAR + ("# padding\n" * 200_000))  # 2 MB of comments: valid TOML
    monkeypatch.setattr(tomllib, "loads", lambda *a, **k: pytest.fail("parsed before the size check"))
    with pytest.raises(JobError, match="over the limit"):
        load_job(p)


def test_a_workflow_is_never_an_arbitrary_module(tmp_path: Path, capsys):
    from spinup.job import load_job

    sys.modules.pop("this", None)
    with pytest.raises(JobError, match="key 'workflow'.*is not a workflow"):
        p = tmp_path / "w.toml"
        p.write_text('workflow = "this"\n')
        load_job(p)
    assert "this" not in sys.modules and "Zen" not in capsys.readouterr().out


def test_a_camera_out_of_range_is_one_line_naming_the_key(tmp_path: Path):
    from spinup.job import load_job

    with pytest.raises(JobError) as e:
        load_job(_job(tmp_path, CHAR + '[[cameras]]\nname = "f"\nazimuth = 400\n'))
    msg = str(e.value)
    assert "\n" not in msg and "cameras[0].azimuth" in msg and "400" in msg and "360" in msg, msg


def test_a_parameter_a_workflow_derives_is_a_job_error(tmp_path: Path):
    from spinup.job import load_job

    job = load_job(_job(tmp_path, CHAR))
    with pytest.raises(JobError, match=r"params\.wf_upper\.repeat") as e:
        job.params_for("wf_upper", {"wf_upper": {"repeat": 0}})
    assert "\n" not in str(e.value)


def test_the_name_pattern_is_shown_as_it_is(tmp_path: Path):
    from spinup.job import load_job

    with pytest.raises(JobError, match=r"\[A-Za-z0-9\]"):
        load_job(_job(tmp_path, '[[characters]]\nname = "-a"\ndrawing = "a.txt"\n'))


@pytest.mark.parametrize("kind, make, said", [
    ("fifo", lambda p: os.mkfifo(p), "named pipe"),
    ("dir", lambda p: p.mkdir(), "directory"),
    ("dev", lambda p: p.symlink_to("/dev/zero"), "character device"),
])
def test_a_drawing_that_is_not_a_file_says_what_it_is(tmp_path: Path, kind, make, said):
    from spinup.job import load_job

    make(tmp_path / "d.png")
    with pytest.raises(JobError) as e:
        load_job(_job(tmp_path, '[[characters]]\nname = "a"\ndrawing = "d.png"\n'))
    assert said in str(e.value) and "not found" not in str(e.value), str(e.value)


def test_an_input_over_its_size_limit_is_refused_before_it_is_hashed(tmp_path: Path, monkeypatch):
    from spinup.job import load_job

    big = tmp_path / "big.bvh"
    with open(big, "wb") as f:  # sparse: 1 GB on paper, nothing on disk
        f.write(b"HIERARCHY\n")
        f.truncate(1 << 30)
    import store.objects

    monkeypatch.setattr(store.objects, "hash_file", lambda *a, **k: pytest.fail("hashed before the size check"))
    with pytest.raises(JobError, match="over the limit"):
        load_job(_job(tmp_path, CHAR + '[[motions]]\nname = "m"\nbvh = "big.bvh"\n'))


# -- YAML, BVH, drawings ---------------------------------------------------------------------------


def _laughs(levels: int) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nskeleton: *a{levels - 1}\nwidth: 10\nheight: 10\n"


@pytest.mark.parametrize("reader", ["joints", "tree"])
def test_a_billion_laughs_joints_yaml_gives_a_short_error(tmp_path: Path, reader: str):
    from tasks.common.joint_tree import read_tree
    from tasks.common.joints import read_joints

    p = tmp_path / "char_cfg.yaml"
    p.write_text(_laughs(6))  # 9^6 "lol"s once expanded: the old message was megabytes
    with pytest.raises(InputError) as e:
        (read_joints if reader == "joints" else read_tree)(p, (10, 10), "joints")
    assert len(str(e.value)) < 400 and "\n" not in str(e.value), len(str(e.value))


@pytest.mark.parametrize("text", ["[" * 50_000 + "]" * 50_000, "skeleton:\n" + "".join("  " * i + "-\n" for i in range(1, 3000))])
def test_a_deeply_nested_joints_yaml_is_an_input_error(tmp_path: Path, text: str):
    from tasks.common.joints import read_joints

    p = tmp_path / "char_cfg.yaml"
    p.write_text(text)
    with pytest.raises(InputError, match="nested"):
        read_joints(p, (10, 10), "joints")


@pytest.mark.parametrize("frame_time", ["1e308", "1e-320", "3600", "1e6"])
def test_a_bvh_frame_time_out_of_bounds_is_one_line(frame_time: str):
    from tasks.motion.bvh import parse_bvh

    with pytest.raises(InputError, match="frame time") as e:
        parse_bvh(BVH_HEAD % frame_time)
    assert "\n" not in str(e.value)


def test_a_bvh_lasting_over_the_duration_limit_is_refused():
    from tasks.motion.bvh import parse_bvh

    text = (BVH_HEAD % "1").replace("Frames: 2", "Frames: 4000")  # 4000 s at 1 fps
    with pytest.raises(InputError, match="over the limit"):
        parse_bvh(text)


def test_a_clip_of_too_many_output_frames_is_refused_before_allocating():
    import numpy as np

    from tasks.motion.retarget_solve import resample

    motion = {"rotations": np.zeros((3601, 1, 4)), "translations": np.zeros((3601, 1, 3)), "frame_time": 1.0}
    with pytest.raises(InputError, match="over the limit"):
        resample(motion, 240.0)  # an hour at 240 fps: 864,001 frames


def test_a_40000_by_1_drawing_without_a_mask_is_an_input_error(tmp_path: Path):
    import numpy as np

    from spinup.task import TaskContext
    from tasks.common.raster import write_png
    from tasks.image.prepare import PrepareParams, prepare

    img = np.full((1, 40000, 3), 255, np.uint8)
    img[0, 100:200] = 0
    write_png(tmp_path / "d.png", img)
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match="40000x1"):
        prepare(TaskContext(out=tmp_path / "out"), PrepareParams(), tmp_path / "d.png")


# -- unreadable objects ----------------------------------------------------------------------------


def _unreadable(monkeypatch, names: set[str]):
    """Make opening the store files named in `names` fail with EACCES (as root, chmod cannot)."""
    import store.objects as objects

    real_open, real_os_open = builtins.open, os.open

    def name_of(f) -> str:
        return Path(os.readlink(f"/proc/self/fd/{f}") if isinstance(f, int) else f).name

    def fake_open(f, *a, **k):
        if name_of(f) in names:
            if isinstance(f, int):
                os.close(f)
            raise PermissionError(13, "Permission denied")
        return real_open(f, *a, **k)

    def fake_os_open(path, *a, **k):
        if Path(path).name in names:
            raise PermissionError(13, "Permission denied")
        return real_os_open(path, *a, **k)

    monkeypatch.setattr(objects, "open", fake_open, raising=False)
    monkeypatch.setattr(objects.os, "open", fake_os_open)


def test_unreadable_objects_are_corrupt_and_verify_checks_every_one(tmp_path: Path, monkeypatch):
    from store import Store, maintenance

    st = Store(tmp_path / "s").init()
    digests = [st.objects.put_bytes(f"object {i}".encode()) for i in range(4)]
    rot = st.objects.path(digests[3])
    os.chmod(rot, 0o644)
    rot.write_bytes(b"rotten!!")
    _unreadable(monkeypatch, {digests[0], digests[2]})
    rep = maintenance.verify(st)
    monkeypatch.undo()
    assert sorted(rep.corrupt_objects) == sorted([digests[0], digests[2], digests[3]])  # none missed after the first
    assert st.objects.verify(digests[1]) and not st.objects.path(digests[0]).exists()


def test_an_unreadable_object_is_a_corrupt_object_error_and_quarantined(tmp_path: Path, monkeypatch):
    from spinup.errors import CorruptObjectError
    from store import Store

    st = Store(tmp_path / "s").init()
    d = st.objects.put_bytes(b"payload")
    _unreadable(monkeypatch, {d})
    with pytest.raises(CorruptObjectError):
        st.objects.read_bytes(d)
    with pytest.raises(CorruptObjectError):
        st.objects.materialize({"f.txt": {"digest": d, "size": 7}}, tmp_path / "out")
    monkeypatch.undo()
    assert not st.objects.path(d).exists() and (st.root / "quarantine").exists()


# -- the echo helper -------------------------------------------------------------------------------


def test_echoed_values_are_bounded_and_escaped():
    from spinup.errors import shown

    deep: object = "lol"
    for _ in range(40):
        deep = [deep] * 9  # 9^40 leaves: only a bounded repr can print it
    assert len(shown(deep)) < 200
    assert shown("a\x1b[31mb") == "a\\x1b[31mb" and len(shown("x" * 10**6)) < 200
