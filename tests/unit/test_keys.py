"""Key stability: literal digests pinned so an accidental change of any key fails CI."""

from __future__ import annotations

import pytest

from spinup.keys import KEY_SCHEMA, encode, task_key
from spinup.task import Params, code_version, get_task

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

    pinned = {"prepare": "ddec6af3dfd76713",  # issue 11: seg_method, seg_gap, seg_holes, joints_model
              "contour_mask_baseline": "c780d039d667448a",
              "inpaint": "50571dc589bf6545",  # session 5: dilate 2 -> 0 (docs/contour-removal.md sweep)
              "read_motion": "5a0601f18b88f3dd"}
    for name, digest in pinned.items():
        params = get_task(name).params().model_dump(mode="json")
        assert xxhash.xxh3_64_hexdigest(encode(params)) == digest, (name, params)


def test_code_version_follows_source_and_pins():
    tdef = get_task("inpaint")
    v = code_version(tdef)
    assert v.startswith("src:") and len(v) == 36
    from spinup.task import source_closure

    closure = source_closure(tdef.module)
    assert "tasks.image.inpaint" in closure and all(m.startswith("tasks") for m in closure)
    # train_outline imports style_training, which imports style_net: the closure follows that second step
    closure = source_closure(get_task("train_outline").module)
    assert "tasks.style.style_net" in closure
    assert "from tasks.style.style_net" not in closure["tasks.style.train_outline"]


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
    monkeypatch.setattr(st, "_HASHED_PACKAGES", ("tasks", "probe.hashed"))
    monkeypatch.setattr(st, "_VERSION_CACHE", {})
    monkeypatch.setattr(st, "REGISTRY", dict(st.REGISTRY))
    importlib.import_module("probe.hashed.a")
    yield tmp_path
    for m in [m for m in sys.modules if m == "probe" or m.startswith("probe.")]:
        del sys.modules[m]


def probe_versions(edit=None) -> tuple[str, str]:
    """(code version of probe_hashed, of probe_pinned) after applying `edit` (path, new text), cache cleared."""
    import spinup.task as st

    if edit is not None:
        edit[0].write_text(edit[1])
    st._VERSION_CACHE.clear()
    return code_version(get_task("probe_hashed")), code_version(get_task("probe_pinned"))


def test_code_version_covers_the_transitive_closure_and_nothing_outside(probe):
    from spinup.task import source_closure

    v0, pinned = probe_versions()
    assert v0.startswith("src:") and pinned == "v:x"
    # c is imported only by b, which a imports: editing c changes a's version
    v1, _ = probe_versions((probe / "probe/hashed/c.py", "def h():\n    return 2\n"))
    assert v1 != v0
    v2, _ = probe_versions((probe / "probe/hashed/b.py", PROBE["probe/hashed/b.py"] + "# edited\n"))
    assert v2 not in (v0, v1)
    # a module outside the hashed packages does not count, though a imports it (as it does json and spinup.task)
    v3, _ = probe_versions((probe / "probe/util.py", "U = 2\n"))
    assert v3 == v2
    assert probe_versions((probe / "probe/hashed/c.py", PROBE["probe/hashed/c.py"]))[0] not in (v0, v1, v2)
    assert set(source_closure("probe.hashed.a")) == {"probe.hashed.a", "probe.hashed.b", "probe.hashed.c"}


def test_a_pinned_version_ignores_source_edits(probe):
    _, pinned = probe_versions()
    for rel in ("probe/hashed/a.py", "probe/hashed/b.py", "probe/hashed/c.py"):
        edited = probe_versions((probe / rel, PROBE[rel] + "\nEDITED = True\n"))
        assert edited == (edited[0], "v:x") and edited[0] != probe_versions((probe / rel, PROBE[rel]))[0], rel
    assert pinned == "v:x"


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
