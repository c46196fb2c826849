"""Task keys: xxh3-128 over a canonical, type-prefixed pre-image of everything a result depends on.

pre-image = encode(["spinup-task-key", KEY_SCHEMA, task name, code version, params,
                    input digests, library versions])

Each value is written with a type tag and a length or terminator, so ``1`` and ``"1"`` and
``1.0`` differ, dict order never matters, and no two different values share an encoding.
"""

from __future__ import annotations

import math
from typing import Any

import xxhash

KEY_SCHEMA = 1


def encode(value: Any) -> bytes:
    """Return the canonical byte encoding of a JSON-like value (None, bool, int, float, str, list, dict)."""
    out: list[bytes] = []
    _encode(value, out)
    return b"".join(out)


def _encode(v: Any, out: list[bytes]) -> None:
    if v is None:
        out.append(b"n")
    elif v is True or v is False:
        out.append(b"T" if v else b"F")
    elif isinstance(v, int):
        out.append(b"i%d;" % v)
    elif isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            raise ValueError(f"cannot hash non-finite float {v!r}")
        out.append(b"f" + float.hex(v).encode() + b";")
    elif isinstance(v, str):
        b = v.encode("utf-8")
        out.append(b"s%d:" % len(b) + b)
    elif isinstance(v, (list, tuple)):
        out.append(b"l%d[" % len(v))
        for x in v:
            _encode(x, out)
        out.append(b"]")
    elif isinstance(v, dict):
        items = sorted(v.items())
        out.append(b"d%d{" % len(items))
        for k, x in items:
            if not isinstance(k, str):
                raise TypeError(f"dict keys must be str, saw {type(k).__name__}")
            _encode(k, out)
            _encode(x, out)
        out.append(b"}")
    else:
        raise TypeError(f"cannot hash a value of type {type(v).__name__}")


def task_key(task: str, code_version: str, params: dict[str, Any], inputs: dict[str, str | None],
             libs: dict[str, str]) -> str:
    """Return the cache key of one task invocation (32 hex chars)."""
    pre = encode(["spinup-task-key", KEY_SCHEMA, task, code_version, params, inputs, libs])
    return xxhash.xxh3_128_hexdigest(pre)
