"""Hostile and huge inputs (issue 13): each is a one-line InputError, refused before the costly work.

How long a refusal takes is a benchmark, not a test assertion: `make bench` (tests/bench/timing.py).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from hostile import png_bytes

from spinup.errors import InputError


def test_a_small_png_of_30k_by_30k_pixels_is_refused_from_its_header(tmp_path: Path, monkeypatch):
    import cv2

    from tasks.common.raster import read_rgba

    p = tmp_path / "bomb.png"
    p.write_bytes(png_bytes(30000, 30000))
    assert p.stat().st_size < 1 << 20

    def never(*a, **k):
        raise AssertionError("the 30k x 30k PNG reached the decoder")

    with monkeypatch.context() as m:  # refused from the header: nothing is decoded
        for name in ("imdecode", "imread"):
            m.setattr(cv2, name, never)
        with pytest.raises(InputError, match=r"30000x30000 pixels .* over the limit of 40\.0 MP.*SPINUP_MAX_PIXELS") as e:
            read_rgba(p, "characters[0].drawing")
    assert "\n" not in str(e.value)
    monkeypatch.setenv("SPINUP_MAX_PIXELS", "100")  # configurable
    small = tmp_path / "small.png"
    small.write_bytes(png_bytes(20, 20, 8))
    with pytest.raises(InputError, match="limit of 0.0 MP"):
        read_rgba(small, "d")


def test_jpeg_header_size_is_read_without_decoding(tmp_path: Path):
    import cv2

    from tasks.common.raster import header_size

    ok, buf = cv2.imencode(".jpg", np.zeros((37, 53, 3), np.uint8))
    assert header_size(buf.tobytes()) == (53, 37)


def test_a_non_image_is_never_echoed_into_the_error(tmp_path: Path):
    from tasks.common.raster import read_rgba

    p = tmp_path / "passwd"
    p.write_text("root:x:0:0:root:/root:/bin/bash\n")
    with pytest.raises(InputError) as e:
        read_rgba(p, "characters[0].drawing")
    assert "root:x" not in str(e.value)


# -- BVH ---------------------------------------------------------------------------------------------

HEAD = "HIERARCHY\nROOT hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zrotation\n"


def test_a_deeply_nested_bvh_is_an_input_error_not_a_recursion_error():
    from tasks.motion.bvh import parse_bvh

    depth = 5000
    text = (HEAD + "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\n" for i in range(depth)) + "End Site\n{\nOFFSET 0 1 0\n}\n"
            + "}\n" * (depth + 1) + "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")
    with pytest.raises(InputError, match="nested more than 200 levels"):
        parse_bvh(text)


def test_a_bvh_of_millions_of_frames_is_refused_before_its_rows_are_read(tmp_path: Path):
    from tasks.motion.bvh import parse_bvh

    # 3 million rows of 2 values for 3 channels (12 MB): a parser that read or checked the rows first would
    # refuse "frame 0 has 2 values"; refused on the frame count, the rows were never looked at
    text = HEAD + "}\nMOTION\nFrames: 3000000\nFrame Time: 0.01\n" + "0 0\n" * 3_000_000
    with pytest.raises(InputError, match="over the limit of 500000 frames.*SPINUP_MAX_BVH_FRAMES"):
        parse_bvh(text)


def test_a_bvh_over_the_byte_limit_is_refused_unread(monkeypatch):
    from tasks.motion.bvh import check_size, parse_bvh

    monkeypatch.setenv("SPINUP_MAX_BVH_BYTES", "1000")
    with pytest.raises(InputError, match="over the limit of 0.0 MB"):
        check_size(5000)
    with pytest.raises(InputError, match="SPINUP_MAX_BVH_BYTES"):
        parse_bvh(HEAD + "}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n" + " " * 2000)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999"])
def test_non_finite_bvh_channels_are_input_errors(value: str):
    from tasks.motion.bvh import parse_bvh

    with pytest.raises(InputError, match="finite"):
        parse_bvh(HEAD + f"}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 {value} 0\n")


@pytest.mark.parametrize("ft", ["0", "0.0", "-0.1", "nan"])
def test_zero_or_negative_bvh_frame_time_is_an_input_error(ft: str):
    from tasks.motion.bvh import parse_bvh

    with pytest.raises(InputError, match="frame time"):
        parse_bvh(HEAD + f"}}\nMOTION\nFrames: 1\nFrame Time: {ft}\n0 0 0\n")


# -- sdf.npz and meshes ------------------------------------------------------------------------------


def test_a_zip_bomb_sdf_npz_is_refused_before_it_is_inflated(tmp_path: Path, monkeypatch):
    from tasks.shape.coarse_shape import check_npz

    p = tmp_path / "sdf.npz"
    np.savez_compressed(p, f=np.zeros((200, 200, 200), np.float32), origin=np.zeros(3), spacing=1.0, side=200)
    assert p.stat().st_size < 100_000  # 32 MB of grid in a few kB
    monkeypatch.setenv("SPINUP_MAX_NPZ_BYTES", str(8 << 20))
    with pytest.raises(InputError, match="would decompress to 0.03 GB, over the limit"):
        check_npz(p)
    monkeypatch.delenv("SPINUP_MAX_NPZ_BYTES")
    check_npz(p)  # under the default limit it is fine


def test_an_npz_whose_header_claims_a_huge_array_is_refused(tmp_path: Path):
    from tasks.shape.coarse_shape import check_npz

    header = np.lib.format.header_data_from_array_1_0(np.zeros((2, 2, 2), np.float32))
    header["shape"] = (100000, 100000, 1000)  # 40 TB, with 32 bytes of data behind it
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    buf.write(b"\0" * 32)
    p = tmp_path / "lie.npz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("f.npy", buf.getvalue())
    with pytest.raises(InputError, match="declares"):
        check_npz(p)


def test_obj_face_indices_are_range_checked(tmp_path: Path):
    from tasks.shape.coarse_shape import read_external_mesh

    p = tmp_path / "m.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n")
    with pytest.raises(InputError, match="outside its 3 vertices"):
        read_external_mesh(p)
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")  # OBJ counts from 1: 0 is not an index
    with pytest.raises(InputError, match="outside"):
        read_external_mesh(p)
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    v, f = read_external_mesh(p)
    assert f.tolist() == [[0, 1, 2]]


def test_ascii_ply_with_a_quad_raises_as_the_binary_path_does(tmp_path: Path):
    from tasks.common.mesh_io import read_ply

    p = tmp_path / "m.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                 "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n4 0 1 3 2\n")
    with pytest.raises(InputError, match="only triangle faces"):
        read_ply(p)


def test_ply_with_an_absurd_element_count_is_an_input_error(tmp_path: Path):
    from tasks.common.mesh_io import read_ply

    p = tmp_path / "m.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 999999999999\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n")
    with pytest.raises(InputError):
        read_ply(p)
