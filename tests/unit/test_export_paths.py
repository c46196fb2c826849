"""`spinup export`'s readable paths: the target as written, and no two files ever on one path."""

from __future__ import annotations

import itertools

import pytest

from spinup.errors import JobError
from spinup.graph import Graph
from spinup.runs import readable_path, readable_paths
from spinup.task import register_catalog
from tasks import STAGES
from workflows.drawing_spinup import EXPORTS

# names the old flat scheme had to escape, and names that look like the layout's own parts
NAMES = ["a", "a_b", "b", "b_c", "a.b", "x-y", "front", "front.strip", "strips", "gif", "m.gif"]


def graph(targets) -> Graph:
    register_catalog(STAGES)
    g = Graph()
    for t in targets:
        g.add("encode", t, None, stylized=None, frames=None, prepared=None)
    return g


def test_paths_are_the_target_as_written():
    assert readable_path(EXPORTS["encode"]["animation.gif"], "char1/jumping_jacks/front") == \
        "animations/char1/jumping_jacks/front.gif"
    assert readable_path(EXPORTS["encode"]["animation.mp4"], "char1/jumping_jacks/front") == \
        "animations/char1/jumping_jacks/front.mp4"
    assert readable_path(EXPORTS["encode"]["strip.gif"], "char1/jumping_jacks/front") == \
        "animations/char1/jumping_jacks/strips/front.gif"


def test_no_two_exported_files_share_a_path():
    targets = ["/".join(t) for t in itertools.product(NAMES, repeat=3)]
    paths = readable_paths(graph(targets), EXPORTS)
    flat = [p for files in paths.values() for p in files.values()]
    assert len(flat) == 3 * len(targets) == len(set(flat))
    files = set(flat)
    folders = {"/".join(p.split("/")[:i]) for p in flat for i in range(1, p.count("/") + 1)}
    assert not files & folders  # no file where another file needs a folder
    for nid, got in paths.items():
        char, motion, camera = nid.split(":")[0].split("/")
        for p in got.values():
            assert p.split("/")[1:3] == [char, motion] and p.rsplit("/", 1)[1].startswith(camera + ".")


def test_a_pattern_that_would_clash_is_refused_before_writing():
    flat = {"encode": {"animation.gif": "animations/{leaf}.gif"}}  # drops the character and motion
    with pytest.raises(JobError, match="both to animations/front.gif"):
        readable_paths(graph(["a/m/front", "b/m/front"]), flat)
    nested = {"encode": {"animation.gif": "animations/{target}", "strip.gif": "animations/{target}/s.gif"}}
    with pytest.raises(JobError, match="to animations/a/m, a folder of animations/a/m/s.gif"):
        readable_paths(graph(["a/m"]), nested)


def test_a_character_named_like_the_export_folder_is_refused():
    with pytest.raises(JobError, match="inside the outputs of target 'animations'"):
        readable_paths(graph(["animations/m/front", "b/m/front"]), EXPORTS)
