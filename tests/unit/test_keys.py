"""Key stability: literal digests pinned so an accidental change of any key fails CI."""

from __future__ import annotations

import pytest

from spinup.keys import KEY_SCHEMA, encode, task_key
from spinup.task import Params, code_version, get_task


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

    pinned = {"prepare": "f8ac08c2ef2b75d6", "contour_mask_baseline": "c780d039d667448a",
              "inpaint": "92163b9d6f519d05", "read_motion": "5a0601f18b88f3dd"}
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
