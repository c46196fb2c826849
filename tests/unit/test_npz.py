"""tasks.common.npz: the same arrays give the same bytes, whatever the call order or memory layout; fixed dates."""

from __future__ import annotations

import zipfile

import numpy as np

from tasks.common.npz import write_npz


def test_same_arrays_same_bytes_and_they_read_back(tmp_path):
    a = {"weight": np.arange(12.0).reshape(3, 4), "index": np.arange(12).reshape(3, 4), "fps": np.float64(30),
         "bones": np.array(["Hips", "Spine"])}
    write_npz(tmp_path / "a.npz", **a)
    write_npz(tmp_path / "b.npz", fps=a["fps"], bones=a["bones"], index=a["index"],
              weight=np.asfortranarray(a["weight"]))
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    with np.load(tmp_path / "b.npz", allow_pickle=False) as z:
        assert sorted(z.files) == sorted(a)
        for k, v in a.items():
            assert np.array_equal(z[k], v) and z[k].shape == np.shape(v)
    with zipfile.ZipFile(tmp_path / "a.npz") as zf:
        assert [i.filename for i in zf.infolist()] == ["bones.npy", "fps.npy", "index.npy", "weight.npy"]
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) and i.compress_type == zipfile.ZIP_DEFLATED
                   for i in zf.infolist())
