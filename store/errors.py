"""The store's errors, and the root of spinup's one exception tree (drawn in `spinup.errors`).

The root sits here, in the bottom layer, so that the store needs nothing above it; everyone else
imports the whole tree from `spinup.errors`.
"""

from __future__ import annotations


class SpinupError(Exception):
    """Base of every error spinup raises on purpose."""

    exit_code = 1


class StoreError(SpinupError):
    """The artifact store is unusable for the requested operation."""


class CorruptObjectError(StoreError):
    """A stored object's bytes no longer hash to its name."""


SHOWN_CHARS = 120  # the most characters of user data an error message echoes


def shown(value: object, limit: int = SHOWN_CHARS) -> str:
    """Return `value` as an error message may echo it: bounded and with control characters escaped.

    Strings are shown as they are (escapes such as ANSI colour codes written as ``\\x1b``), anything
    else as a `reprlib` repr, which never builds the whole repr of a huge or deeply nested value (a
    YAML "billion laughs" expands to gigabytes). Longer results end in "... (N more characters)"."""
    if isinstance(value, str):
        head = value[: limit + 1]
        text = head.encode("unicode_escape").decode("ascii") if not head.isprintable() else head
        more = len(value) - limit
    else:
        import reprlib

        r = reprlib.Repr()
        r.maxlevel, r.maxlong, r.maxstring, r.maxother = 3, 40, limit, limit
        r.maxdict = r.maxlist = r.maxtuple = r.maxset = r.maxfrozenset = r.maxdeque = r.maxarray = 8
        text = r.repr(value)
        text = text.encode("unicode_escape").decode("ascii") if not text.isprintable() else text
        more = len(text) - limit
    if more > 0:
        return text[:limit] + f"... ({more} more characters)"
    return text[:limit]
