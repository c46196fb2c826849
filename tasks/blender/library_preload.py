"""Load native libraries two bundled packages both ship, so that either can be imported after the other."""

from __future__ import annotations

from pathlib import Path


def share_native_libraries() -> None:
    """Load bpy's Embree and TBB process-wide before another library brings its older copies.

    pymeshlab ships an older libembree4.so.4 with the same soname; once it is loaded, importing bpy
    in that process fails (undefined symbol rtcGetSceneTraversable). bpy's newer copy serves both.
    """
    import ctypes
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.origin:
        return
    lib = Path(spec.origin).parent / "lib"
    for name in ("libtbb.so.12", "libtbbmalloc.so.2", "libembree4.so.4"):
        if (lib / name).is_file():
            ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)
