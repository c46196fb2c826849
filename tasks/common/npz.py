"""Write .npz archives that are byte-for-byte reproducible, so early cut-off can fire on them.

The same arrays always give the same bytes: members in sorted name order, fixed entry dates,
owner and permissions, deflate at a fixed level, no pickles. Read them back with ``np.load``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

# The earliest date a zip entry can hold: a constant instead of the wall clock np.savez may stamp.
ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)
COMPRESS_LEVEL = 6


def write_npz(path: Path | str, /, **arrays: Any) -> None:
    """Write `arrays` (name -> array-like of any shape) to `path` as a deflated, reproducible .npz."""
    import io
    import zipfile

    import numpy as np

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=COMPRESS_LEVEL) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            # C order: the same values in a Fortran-ordered array would otherwise write another header
            np.lib.format.write_array(buf, np.asarray(arrays[name], order="C"), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_EPOCH)
            info.create_system = 3  # "Unix" on every platform, so the bytes do not depend on where they were written
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue(), compress_type=zipfile.ZIP_DEFLATED, compresslevel=COMPRESS_LEVEL)
