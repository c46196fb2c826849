"""Key stability: literal digests pinned so an accidental change of any key fails CI."""

from __future__ import annotations

from pathlib import Path

import pytest

from spinup.keys import KEY_SCHEMA, encode, task_key
from spinup.task import Params, code_version, get_task

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.usefixtures("catalog")  # get_task by name: register the catalog here


def test_encoding_is_type_prefixed_and_order_free():
    assert encode({"b": 1, "a": [1.0, "1", None, True]}) == encode({"a": [1.0, "1", None, True], "b": 1})
    variants = [1, 1.0, "1", True, [1], {"1": 1}, None, "", [], {}]
    assert len({encode(v) for v in variants}) == len(variants)
    assert encode(["ab", "c"]) != encode(["a", "bc"])
    with pytest.raises(ValueError):
        encode(float("nan"))


def test_pinned_key_digest():
    # If this changes, every cached result of every user is invalidated: bump KEY_SCHEMA on purpose.
    assert KEY_SCHEMA == 1
    key = task_key("prepare", "v:1", {"resolution": 512, "margin": 0.05}, {"drawing": "ab" * 16, "mask": None},
                   {"opencv-contrib-python-headless": "4.11.0.86"})
    assert key == "fde5ca113f8b6b23a5e166ec3f584da6"


def test_pinned_default_params_of_pipeline_tasks():
    # Changing a task's defaults changes its results: make it a conscious edit of this table.
    import xxhash

    pinned = {"prepare": "a7f9fc8a0bbe616a",  # 2026-12-23: seg_method "auto" by default (docs/prepare.md)
              "contour_mask_baseline": "c780d039d667448a",
              "inpaint": "50571dc589bf6545",  # f5ea09e: dilate 2 -> 0 (docs/contour-removal.md sweep)
              "read_motion": "5a0601f18b88f3dd"}
    for name, digest in pinned.items():
        params = get_task(name).params().model_dump(mode="json")
        assert xxhash.xxh3_64_hexdigest(encode(params)) == digest, (name, params)


def test_code_version_follows_the_code_a_task_can_run():
    from spinup.task import task_fingerprint

    tdef = get_task("inpaint")
    v = code_version(tdef)
    assert v.startswith("ast:") and len(v) == 36
    fp = task_fingerprint(tdef)
    assert "tasks.image.inpaint" in fp.modules and all(m.startswith("tasks") for m in fp.modules)
    assert "tasks/image/inpaint.py:inpaint" in fp.units and "tasks/common/raster.py:write_png" in fp.units
    assert "tasks/common/raster.py:square_crop" not in fp.units  # in raster.py, but inpaint never calls it
    # train_outline imports style_training, which imports style_net: the fingerprint follows that second step
    fp = task_fingerprint(get_task("train_outline"))
    assert "tasks.style.style_net" in fp.modules
    assert "tasks.style.style_net" not in (ROOT / "tasks/style/train_outline.py").read_text()


PINNED_PROBE_VERSION = "ast:200a5c964238f3a42065118a8f641d8f"  # probe_hashed: a.py -> b.py:g -> c.py:h

PROBE = {  # a hashed package (probe.hashed) inside a package whose other modules do not count (probe.util)
    "probe/__init__.py": "",
    "probe/util.py": "U = 1\n",
    "probe/hashed/__init__.py": "",
    "probe/hashed/a.py": (
        "import json\n"
        "from spinup.task import Params, task\n"
        "from .b import g\n"
        "from ..util import U\n\n"
        "@task(params=Params, name='probe_hashed')\ndef probe_hashed(ctx, params):\n    return g() + U\n\n"
        "@task(params=Params, name='probe_pinned', version='x')\ndef probe_pinned(ctx, params):\n    return g()\n"),
    "probe/hashed/b.py": "from .c import h\n\ndef g():\n    return h()\n",
    "probe/hashed/c.py": "def h():\n    return 1\n",
}


@pytest.fixture
def probe(tmp_path, monkeypatch):
    """Write PROBE under tmp_path, count `probe.hashed` as a hashed package, import probe.hashed.a (its two tasks)."""
    import importlib
    import sys

    import spinup.task as st

    for rel, text in PROBE.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(sys, "dont_write_bytecode", True)  # a reload after a same-size edit must read the source
    monkeypatch.setattr(st, "_HASHED_PACKAGES", ("tasks", "probe.hashed"))
    monkeypatch.setattr(st, "_VERSION_CACHE", {})
    monkeypatch.setattr(st, "REGISTRY", dict(st.REGISTRY))
    importlib.import_module("probe.hashed.a")
    yield tmp_path
    for m in [m for m in sys.modules if m == "probe" or m.startswith("probe.")]:
        del sys.modules[m]


def probe_versions(edit=None) -> tuple[str, str]:
    """(code version of probe_hashed, of probe_pinned) after applying `edit` (path, new text), cache cleared.

    An edit of a.py re-imports it, so that a changed `version=` pin is seen."""
    import importlib
    import sys

    import spinup.task as st

    if edit is not None:
        edit[0].write_text(edit[1])
        if edit[0].name == "a.py":
            importlib.reload(sys.modules["probe.hashed.a"])
    st._VERSION_CACHE.clear()
    return code_version(get_task("probe_hashed")), code_version(get_task("probe_pinned"))


def test_code_version_covers_what_runs_and_nothing_else(probe):
    from spinup.task import task_fingerprint

    v0, pinned = probe_versions()
    assert v0.startswith("ast:") and pinned == "v:x"
    # c is imported only by b, which a imports: a change of what c's h does changes a's version
    v1, _ = probe_versions((probe / "probe/hashed/c.py", "def h():\n    return 2\n"))
    assert v1 != v0
    # a comment, a docstring, blank lines and a reformat change nothing that runs
    b = PROBE["probe/hashed/b.py"]
    for text in (b + "# edited\n", b.replace("def g():\n", 'def g():\n    """Call h."""\n'),
                 b.replace("\n\n", "\n\n\n\n"), b.replace("return h()", "return (\n        h()\n    )")):
        assert probe_versions((probe / "probe/hashed/b.py", text))[0] == v1, text
    # a module outside the hashed packages does not count, though a imports it (as it does json and spinup.task)
    assert probe_versions((probe / "probe/util.py", "U = 2\n"))[0] == v1
    assert probe_versions((probe / "probe/hashed/c.py", PROBE["probe/hashed/c.py"]))[0] == v0
    fp = task_fingerprint(get_task("probe_hashed"))
    assert fp.modules == {"probe.hashed.a", "probe.hashed.b", "probe.hashed.c"} and fp.fallbacks == ()
    assert set(fp.units) == {"probe/hashed/a.py:probe_hashed", "probe/hashed/b.py:g", "probe/hashed/c.py:h"}


def test_pinned_code_version_digest(probe):
    # If this changes, every cached result of every user is invalidated: change the fingerprint on purpose.
    assert probe_versions()[0] == PINNED_PROBE_VERSION


def test_a_pinned_version_ignores_edits_and_a_bump_re_keys(probe):
    from spinup.task import code_units

    _, pinned = probe_versions()
    for rel in ("probe/hashed/a.py", "probe/hashed/b.py", "probe/hashed/c.py"):
        edited = probe_versions((probe / rel, PROBE[rel] + "\nEDITED = True\n"))
        assert edited == (edited[0], "v:x") and edited[0] != probe_versions((probe / rel, PROBE[rel]))[0], rel
    # the body of the pinned task itself: still v:x; the pin is the maintainer's "this re-runs" switch
    a = probe / "probe/hashed/a.py"
    assert probe_versions((a, PROBE["probe/hashed/a.py"].replace("return g()\n", "return g() + 1\n")))[1] == "v:x"
    assert probe_versions((a, PROBE["probe/hashed/a.py"].replace("version='x'", "version='y'")))[1] == "v:y"
    assert pinned == "v:x" and code_units(get_task("probe_pinned")) == {}


def test_params_are_frozen_and_strict():
    from pydantic import ValidationError

    p = get_task("prepare").params()
    with pytest.raises(ValidationError):
        p.resolution = 3  # type: ignore[misc]
    with pytest.raises(ValidationError):
        get_task("prepare").params(resolutoin=512)
    for name in ("prepare", "contour_mask_baseline", "inpaint", "read_motion"):
        model = get_task(name).params
        assert issubclass(model, Params)
        for fname, f in model.model_fields.items():
            assert f.description, f"{name}.{fname} has no description"


def test_python_and_the_computing_libraries_are_in_every_key(monkeypatch):
    import sys
    from importlib import metadata

    import spinup.task as st
    from spinup.graph import Node
    from spinup.scheduler import Planner

    tdef = get_task("inpaint")
    libs = st.library_versions(tdef)
    assert libs["python"] == f"{sys.version_info[0]}.{sys.version_info[1]}"
    assert set(st.KEY_LIBRARIES) <= set(libs) and set(tdef.libraries) <= set(libs)
    assert libs["numpy"] == metadata.version("numpy")
    node = Node("inpaint", "a", tdef.params(), {})
    key = Planner(None).key_of(node, {})[0]
    for lib, fake in (("numpy", "0.0.1"), ("bpy", "absent"), ("opencv-contrib-python-headless", "9.9")):
        with monkeypatch.context() as m:
            m.setitem(st._LIB_CACHE, lib, fake)
            assert Planner(None).key_of(node, {})[0] != key, lib
    assert Planner(None).key_of(node, {})[0] == key
