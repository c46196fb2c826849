"""Read char_cfg.yaml and joints.json documents safely: a bounded, tuple-aware YAML loader and the joint
locations they hold.

AnimatedDrawings writes its retarget configs with ``!!python/tuple`` tags; they are read with a
SafeLoader subclass that knows that one tag (a sequence becomes a tuple), never with the unsafe loader.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from spinup.errors import InputError, shown


def safe_yaml_loader():
    """A yaml.SafeLoader subclass that also reads ``!!python/tuple`` (as a tuple), and nothing else unsafe."""
    import yaml

    class TupleSafeLoader(yaml.SafeLoader):
        pass

    def tuple_ctor(loader, node):
        return tuple(loader.construct_sequence(node, deep=True))

    TupleSafeLoader.add_constructor("tag:yaml.org,2002:python/tuple", tuple_ctor)
    return TupleSafeLoader


MAX_YAML_DEPTH = 64  # a char_cfg.yaml nests 3 deep; the composer recurses once per level
MAX_YAML_NODES = 100_000  # counted with every alias expanded (a 360-byte "billion laughs" is 10^9 nodes)


def check_yaml(text: str, role: str, what: str) -> None:
    """Refuse YAML nested deeper than MAX_YAML_DEPTH or of more than MAX_YAML_NODES nodes once its
    aliases are expanded, from the parser's event stream (iterative) before anything is built."""
    import yaml

    depth = nodes = 0
    sizes: dict[str, int] = {}  # anchor -> nodes under it, aliases expanded
    open_: list[tuple[str | None, int]] = []
    for ev in yaml.parse(text, Loader=safe_yaml_loader()):
        if isinstance(ev, yaml.AliasEvent):
            nodes += sizes.get(ev.anchor, 1)
        elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth, nodes = depth + 1, nodes + 1
            open_.append((ev.anchor, nodes))
            if depth > MAX_YAML_DEPTH:
                raise InputError(f"{role}: YAML nested more than {MAX_YAML_DEPTH} levels deep; expected {what}")
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1
            anchor, start = open_.pop()
            if anchor is not None:
                sizes[anchor] = nodes - start + 1
        elif isinstance(ev, yaml.ScalarEvent):
            nodes += 1
            if ev.anchor is not None:
                sizes[ev.anchor] = 1
        if nodes > MAX_YAML_NODES:
            raise InputError(f"{role}: YAML of more than {MAX_YAML_NODES} values once its aliases (*name) are "
                             f"expanded; expected {what}")


def parse_yaml(path: Path, role: str) -> Any:
    """Load a YAML (or JSON) file, or raise InputError with the parser's one-line reason."""
    import yaml

    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{role}: file {path} does not exist; expected a char_cfg.yaml") from None
    except (OSError, UnicodeDecodeError) as e:
        why = e.__class__.__name__
        raise InputError(f"{role}: cannot read {path} as text ({why}); expected a char_cfg.yaml") from None
    try:
        check_yaml(text, role, "a char_cfg.yaml")
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(e, "problem", None) or e.__class__.__name__).split())
        raise InputError(f"{role}: malformed YAML in {path}{where} ({problem}); expected a char_cfg.yaml") from None


def as_point(value: Any, name: str, role: str) -> tuple[float, float]:
    """Check that `value` is an [x, y] pair of numbers."""
    ok = isinstance(value, (list, tuple)) and len(value) == 2
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok:
        raise InputError(f"{role}: joint {name} has loc {shown(value)}; expected [x, y] in pixels")
    return float(value[0]), float(value[1])


def joint_locations(doc: Any, role: str) -> tuple[dict[str, tuple[float, float]], tuple[int, int] | None]:
    """Pull {name: (x, y)} and the declared (width, height) out of a char_cfg or joints.json document."""
    if not isinstance(doc, dict):
        raise InputError(f"{role}: top level is {type(doc).__name__}; expected a mapping with a 'skeleton' list")
    locs: dict[str, tuple[float, float]] = {}
    if isinstance(doc.get("joints"), dict):  # our own joints.json
        for name, loc in doc["joints"].items():
            locs[str(name)] = as_point(loc, name, role)
        size = doc.get("size")
    elif isinstance(doc.get("skeleton"), list):  # AnimatedDrawings char_cfg.yaml
        for item in doc["skeleton"]:
            if not isinstance(item, dict) or "name" not in item or "loc" not in item:
                raise InputError(
                    f"{role}: skeleton entry {shown(item)} lacks 'name' or 'loc'; expected {{name, loc, parent}}"
                )
            locs[str(item["name"])] = as_point(item["loc"], item["name"], role)
        size = [doc["width"], doc["height"]] if "width" in doc and "height" in doc else None
    else:
        keys = ", ".join(map(str, doc)) or "none"
        raise InputError(f"{role}: no 'skeleton' list (keys: {keys}); expected a char_cfg.yaml")
    if size is not None:
        try:
            size = (int(size[0]), int(size[1]))
        except (TypeError, ValueError, IndexError):
            raise InputError(f"{role}: width/height {shown(size)} are not integers; expected pixels") from None
    return locs, size
