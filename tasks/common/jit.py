"""Compile a module's numeric loop with numba on first use (numba loads in ~0.5 s, so never at import)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any


@functools.cache
def compiled(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Return the numba-compiled version of loop `fn` (nopython, the GIL released, cached on disk)."""
    import numba

    return numba.njit(cache=True, nogil=True)(fn)
