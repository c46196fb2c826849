"""Lay out figure panels: read stage images, label them, put them in rows, write PNG + caption.

Every figure task composes with these, so all figures share one look: white background, a
header strip above each panel, rows of equal height, a title line on top.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

PAD = 6
HEADER = 22


def read_rgb(path: Path) -> np.ndarray:
    """Read a PNG/JPEG as (H, W, 3) uint8 RGB, composited over white when it has alpha."""
    from tasks.common.raster import composite_over_white, read_rgba

    rgb, alpha = read_rgba(Path(path), Path(path).name)
    return rgb if alpha is None else composite_over_white(rgb, alpha)


def fit(img: np.ndarray, height: int) -> np.ndarray:
    """Scale (H, W, 3) `img` to `height` rows keeping its aspect; (height, W', 3) uint8."""
    import cv2

    h, w = img.shape[:2]
    width = max(1, round(w * height / h))
    interp = cv2.INTER_AREA if height < h else cv2.INTER_NEAREST
    return cv2.resize(img, (width, height), interpolation=interp)


def text_strip(text: str, width: int, height: int = HEADER, scale: float = 0.45) -> np.ndarray:
    """Render one line of dark text on white, cut to `width`; (height, width, 3) uint8."""
    import cv2
    import numpy as np

    strip = np.full((height, max(width, 1), 3), 255, np.uint8)
    cv2.putText(strip, text, (3, height - 7), cv2.FONT_HERSHEY_SIMPLEX, scale, (30, 30, 30), 1, cv2.LINE_AA)
    return strip


def panel(img: np.ndarray, label: str, height: int) -> np.ndarray:
    """Fit `img` to `height` and put `label` above it; (HEADER + height, W, 3) uint8."""
    import numpy as np

    body = fit(img, height)
    return np.concatenate([text_strip(label, body.shape[1]), body], axis=0)


def row(panels: Sequence[np.ndarray], label: str = "") -> np.ndarray:
    """Put equally tall panels side by side with a gap, `label` (a row name) first; (H, W, 3) uint8."""
    import numpy as np

    h = max(p.shape[0] for p in panels)
    gap = np.full((h, PAD, 3), 255, np.uint8)
    parts = []
    if label:
        width = max(90, 9 * len(label) + 8)
        name = np.full((h, width, 3), 255, np.uint8)
        top = max(0, h // 2 - HEADER // 2)
        name[top: top + HEADER] = text_strip(label, width, scale=0.45)[: h - top]
        parts += [name, gap]
    for p in panels:
        p = np.pad(p, ((0, h - p.shape[0]), (0, 0), (0, 0)), constant_values=255)
        parts += [p, gap]
    return np.concatenate(parts[:-1], axis=1)


def stack(rows: Sequence[np.ndarray], title: str) -> np.ndarray:
    """Stack rows (left-aligned) under a title line, with a white margin; (H, W, 3) uint8."""
    import numpy as np

    w = max(r.shape[1] for r in rows)
    out = [text_strip(title, w, 30, 0.6)]
    for r in rows:
        out.append(np.pad(r, ((0, PAD), (0, w - r.shape[1]), (0, 0)), constant_values=255))
    return np.pad(np.concatenate(out, axis=0), ((PAD, PAD), (PAD, PAD), (0, 0)), constant_values=255)


def write_figure(out: Path, name: str, img: np.ndarray, caption: str) -> None:
    """Write `name`.png and its caption `name`.md (Markdown) into `out`."""
    from tasks.common.raster import write_png

    write_png(Path(out) / f"{name}.png", img)
    (Path(out) / f"{name}.md").write_text(caption.strip() + "\n", encoding="utf-8")


def spread(count: int, n: int) -> list[int]:
    """Return `n` frame indices evenly spaced over a clip of `count` frames (centres of n equal parts)."""
    return [min(count - 1, int(count / n * (k + 0.5))) for k in range(n)]


def members(listed: Path) -> list[Path]:
    """Return the directories of a list input (<name>/0, <name>/1, ...) in order."""
    return sorted((p for p in Path(listed).iterdir() if p.is_dir()), key=lambda p: int(p.name))


def side_view(turntable: np.ndarray, views: Sequence[int]) -> np.ndarray:
    """Cut views (indices) out of a colorize turntable strip of square views; (S, S * len(views), 3)."""
    import numpy as np

    s = turntable.shape[0]
    return np.concatenate([turntable[:, v * s:(v + 1) * s] for v in views], axis=1)
