"""A `spinup serve` project folder: drawings, motions, the job file and the store, all under one DIR.

    DIR/job.toml                        the job the browser edits (the only state; `spinup make` reads it too)
    DIR/characters/NAME/drawing.png     an uploaded drawing (.jpg for a JPEG)
    DIR/characters/NAME/mask.png        the mask as brushed in the browser (0/255, the drawing's size)
    DIR/characters/NAME/char_cfg.yaml   the joints as dragged in the browser (AnimatedDrawings' format)
    DIR/characters/NAME/retarget.yaml   the retarget config of a non-biped template
    DIR/motions/NAME.bvh                a bundled motion copied in, or an uploaded one
    DIR/.spinup/                        the artifact store
    DIR/out/                            `spinup export` and `spinup report` of the job

Every file is written through store.outfiles (atomic, never through a symlink, never outside DIR);
every upload is bounded and sniffed with the CLI's own limits (spinup.job.input_cap, sniff).
"""

from __future__ import annotations

import os
import re
import threading
import tomllib
from pathlib import Path
from typing import Any

from spinup.errors import JobError, UploadError, shown
from spinup.job import NAME, check_source, input_cap, read_toml, sniff
from store.outfiles import write_inside

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
# Joint-tree templates a non-biped picks: (char_cfg.yaml of an example, retarget config or None).
TEMPLATES = {"biped": ("char1/char_cfg.yaml", None), "quadruped": ("pig/char_cfg.yaml", "pig/four_legs.yaml"),
             "six_arms": ("bug/char_cfg.yaml", "bug/six_arms.yaml")}
CAMERAS = {"front": {}, "side": {"azimuth": 90.0}, "three_quarter": {"azimuth": 45.0, "elevation": 15.0},
           "orbit": {"orbit": True}}
MAX_JOINTS = 128
_PLAIN = re.compile(r"[^A-Za-z0-9_.-]+")


def plain_name(filename: str) -> str:
    """Return a target name made from an uploaded file's name; UploadError for a path or a NUL byte."""
    if not filename or "\0" in filename or "/" in filename or "\\" in filename or filename in (".", ".."):
        raise UploadError(f"upload name {shown(filename, 80)!r} is a path or empty; expected a plain file name")
    stem = filename.rsplit(".", 1)[0] if "." in filename[1:] else filename
    name = _PLAIN.sub("_", stem).strip("._-")[:40] or "drawing"
    if not re.fullmatch(NAME, name) or name == "motions":
        name = "d_" + name
    return name


def check_target(name: str, what: str = "character") -> str:
    """Return `name` if it is a plain target name, else UploadError (a browser path never names a folder)."""
    if not isinstance(name, str) or not re.fullmatch(NAME, name) or len(name) > 64:
        raise UploadError(f"{what} name {shown(str(name), 80)!r} is not a plain name; expected letters, digits, _ . -")
    return name


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise JobError(f"job value {shown(repr(v), 80)} of type {type(v).__name__}; expected a TOML value")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def dump_toml(doc: dict[str, Any]) -> str:
    """Write a job document as TOML: top-level values, then tables, then arrays of tables."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))
             or (isinstance(v, list) and not all(isinstance(x, dict) for x in v))]
    for k, v in doc.items():
        if isinstance(v, dict):
            for sub, body in v.items():
                if isinstance(body, dict):
                    lines += ["", f"[{_toml_key(k)}.{_toml_key(sub)}]"] + [f"{_toml_key(a)} = {_toml_value(b)}"
                                                                       for a, b in body.items()]
                else:
                    lines += ["", f"[{_toml_key(k)}]", f"{_toml_key(sub)} = {_toml_value(body)}"]
    for k, v in doc.items():
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines += ["", f"[[{_toml_key(k)}]]"] + [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in item.items()]
    text = "\n".join(lines).lstrip("\n") + "\n"
    tomllib.loads(text)  # what is written must read back
    return text


class Project:
    """One project folder; `lock` serialises edits of the job file and the character files."""

    def __init__(self, root: Path | str):
        self.root = Path(root).resolve()
        self.root.mkdir(parents=True, exist_ok=True)
        self.lock = threading.RLock()

    @property
    def job_path(self) -> Path:
        return self.root / "job.toml"

    @property
    def store_path(self) -> Path:
        return self.root / ".spinup"

    @property
    def out(self) -> Path:
        return self.root / "out"

    def inside(self, rel: str) -> Path:
        """Return DIR/rel for a relative path from the job file; JobError if it leads outside DIR."""
        full = (self.root / rel).resolve()
        if not full.is_relative_to(self.root):
            raise JobError(f"{shown(rel)}: leads outside the project folder {shown(str(self.root))}")
        return full

    def write(self, rel: str, data: bytes | str) -> Path:
        return write_inside(self.root, rel, data=data)

    # -- the job file: the project's only state -------------------------------------------------

    def read_job(self) -> dict[str, Any]:
        """Return the job document (a new project's: no characters, no motions, the front camera)."""
        doc = read_toml(self.job_path) if self.job_path.exists() else {}
        doc.setdefault("characters", [])
        doc.setdefault("motions", [])
        return doc

    def write_job(self, doc: dict[str, Any]) -> None:
        self.write("job.toml", dump_toml({k: v for k, v in doc.items() if v != [] or k == "characters"}))

    def character(self, doc: dict[str, Any], name: str) -> dict[str, Any]:
        """Return the job's table of character `name`; UploadError when the job has none."""
        check_target(name)
        for ch in doc["characters"]:
            if ch.get("name") == name:
                return ch
        raise UploadError(f"no character {name!r} in {shown(str(self.job_path))}; expected one uploaded first", 404)

    def set_character(self, name: str, **fields: str | None) -> None:
        """Add or update character `name` in the job file (a None field is removed)."""
        with self.lock:
            doc = self.read_job()
            chars = [c for c in doc["characters"] if c.get("name") != name]
            old = next((c for c in doc["characters"] if c.get("name") == name), {"name": name})
            new = {**old, **fields}
            chars.append({k: v for k, v in new.items() if v is not None})
            doc["characters"] = sorted(chars, key=lambda c: c["name"])
            self.write_job(doc)

    def set_selection(self, motions: list[str], cameras: list[str]) -> None:
        """Put the chosen motions (files under DIR/motions/) and cameras into the job file."""
        if not motions:
            raise UploadError("no motion chosen; expected at least one")
        if not cameras:
            raise UploadError("no camera chosen; expected at least one of " + ", ".join(CAMERAS))
        for m in motions:
            check_target(m, "motion")
            if not (self.root / "motions" / f"{m}.bvh").is_file():
                self.copy_bundled_motion(m)
        bad = [c for c in cameras if c not in CAMERAS]
        if bad:
            raise UploadError(f"camera {shown(bad[0], 40)!r} is unknown; expected one of {', '.join(CAMERAS)}")
        with self.lock:
            doc = self.read_job()
            doc["motions"] = [{"name": m, "bvh": f"motions/{m}.bvh"} for m in motions]
            doc["cameras"] = [{"name": c, **CAMERAS[c]} for c in cameras]
            self.write_job(doc)

    # -- uploads ----------------------------------------------------------------------------------

    def motions(self) -> list[str]:
        """Return the motions one may pick: bundled ones and those uploaded into DIR/motions/."""
        names = {p.stem for p in (EXAMPLES / "motions").glob("*.bvh")}
        names |= {p.stem for p in (self.root / "motions").glob("*.bvh")} if (self.root / "motions").is_dir() else set()
        return sorted(n for n in names if re.fullmatch(NAME, n))

    def copy_bundled_motion(self, name: str) -> None:
        src = EXAMPLES / "motions" / f"{check_target(name, 'motion')}.bvh"
        if not src.is_file():
            raise UploadError(f"motion {name!r} is neither bundled nor uploaded; expected one of "
                              + ", ".join(self.motions()), 404)
        self.write(f"motions/{name}.bvh", src.read_bytes())

    def save_upload(self, rel: str, tmp: Path, field: str, kind: str) -> Path:
        """Check a received file (size, kind: the CLI's checks) and move it to DIR/rel; UploadError if refused."""
        try:
            if (problem := check_source(tmp, field)) is not None:
                raise UploadError(f"{field} upload {problem}", 413 if "over the limit" in problem else 400)
            if (seen := sniff(tmp, kind)) is not None:
                what = {"image": "a PNG or JPEG image", "bvh": "a BVH motion (text starting with HIERARCHY)"}[kind]
                raise UploadError(f"{field} upload is {seen}; expected {what}", 415)
            if kind == "image":
                self._check_image(tmp, field)
            return write_inside(self.root, rel, tmp, link=False)
        finally:
            tmp.unlink(missing_ok=True)

    @staticmethod
    def _check_image(path: Path, field: str) -> None:
        from PIL import Image

        try:
            with Image.open(path) as im:
                im.verify()
        except Exception as e:  # noqa: BLE001 - any decoder complaint means: not an image we can use
            raise UploadError(f"{field} upload does not decode ({type(e).__name__}); expected a PNG or JPEG image",
                              415) from None

    def temp_upload(self) -> Path:
        """Return a fresh path under DIR/.uploads/ for a file being received."""
        folder = self.root / ".uploads"
        folder.mkdir(exist_ok=True)
        if folder.is_symlink() or not folder.is_dir():  # a planted link must not carry uploads out of DIR
            raise UploadError(f"{shown(str(folder))} is a symlink or not a folder; expected the server's own", 500)
        return folder / f"up-{os.getpid()}-{os.urandom(6).hex()}"

    @staticmethod
    def upload_cap(field: str) -> int:
        return input_cap(field)
