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
