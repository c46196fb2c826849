"""`spinup eval contour --real` scores a hand-labelled drawing through the engine and writes its overlays."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
from conftest import spinup

ROOT = Path(__file__).resolve().parents[2]


def test_eval_contour_real(tmp_path: Path):
    c = ROOT / "examples" / "characters" / "char2"
    (tmp_path / "job.toml").write_text(
        f'[[characters]]\nname = "char2"\ndrawing = "{c / "texture.png"}"\nmask = "{c / "mask.png"}"\n'
        f'joints = "{c / "char_cfg.yaml"}"\n')
    p = spinup("eval", "contour", "--job", "job.toml", "--seeds", "100000:100001", "--real", "--json", "e.json",
               "--overlays", "ov", "-j", "1", cwd=tmp_path)
    assert "face kept" in p.stdout and "char2" in p.stdout
    doc = json.loads((tmp_path / "e.json").read_text())
    r = doc["labelled"]["char2"]
    assert 0 <= r["f1"] <= 1 and 0 <= r["face_kept"] <= 1 and r["counts"]["face_ink"] > 0
    assert doc["labelled_summary"]["face_kept_min"] == r["face_kept"]
    img = cv2.imread(str(tmp_path / "ov" / "char2_labelled.png"))
    assert img.shape == (512, 4 * 512, 3)
    kept = ((img[:, 1024:1536] == (60, 170, 0)).all(-1)).sum()     # BGR of the kept colour
    removed = ((img[:, 1024:1536] == (30, 30, 230)).all(-1)).sum()  # BGR of the removed colour
    assert kept > 0 and removed > 0
    assert (tmp_path / "ov" / "char2_band.png").is_file()
