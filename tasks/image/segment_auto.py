"""Choose a segmentation among several methods, and never return the page (seg_method = "auto").

Candidates, made in this order (each a tasks.image.segment.Segmentation at the photo's size):

- "ink": tasks.image.segment.segment, the classical method (adaptive threshold), on the sheet;
- "net": tasks.image.segment_net.segment_net, the learned network;
- "faint": segment(..., faint=True): the light flattened first, strokes found by hysteresis against
  the paper's noise (tasks.image.sheet); made only when the first two do not agree.

**The gate** (`silly`) rejects a candidate that shows no character: empty or specks (under
MIN_SHARE of the photo), covering most of the sheet (over MAX_SHEET_SHARE), following the paper's
rectangle (it fills RECT_FILL of its rotated bounding box and covers RECT_SHARE of the photo), a
frame of the page (its filled outline covers FRAME_FILL of the photo while the mask itself covers
less than half of that), touching all four of the photo's borders, a straight line (over
MAX_ELONGATION times longer than wide: a pen, a ruler), or one of MANY_MARKS or more alike marks (a
page of text). A photo whose median level is under PAPER_LEVEL shows no paper at all.

**The score** among the candidates that pass is agreement: a candidate's IoU with the other passing
candidates, best first. Two candidates agree when their IoU is at least AGREE_IOU; the first of an
agreeing pair in PREFERENCE order wins (ink's and faint's edges are the ink's own; the network's are
coarser). When no two agree, ink wins if its outline is bold and closed (BOLD_EDGE, BOLD_CLOSURE:
a clean drawing the network misreads), else the network if it passed (it was trained on faint
strokes, tables and shadows, which is where the classical methods break), else the classical
candidate whose outline is most closed: the largest share of its edge on ink. When nothing passes,
`segment_auto` raises InputError naming what each method saw.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.common.scores import iou

if TYPE_CHECKING:
    import numpy as np

    from tasks.image.segment import Segmentation

# Gate: a mask under this share of the photo is specks ...
MIN_SHARE = 0.0005
# ... over this share of the sheet is the sheet ...
MAX_SHEET_SHARE = 0.6
# ... filling this much of its rotated bounding box while covering this share of the photo is the paper ...
RECT_FILL, RECT_SHARE = 0.9, 0.2
# ... and an outline filled over this share of the photo, the mask itself under half that, is a frame.
FRAME_FILL = 0.5
# ... a mask this many times longer than wide is a pen, a ruler or an edge ...
MAX_ELONGATION = 8.0
# ... and a method that saw this many alike marks saw text or a pattern.
MANY_MARKS = 8
# A photo whose median darkest channel is under this shows no paper (a table, a wall), 8-bit levels.
PAPER_LEVEL = 90
# Candidates agree at this IoU.
AGREE_IOU = 0.75
PREFERENCE = ("ink", "faint", "net")
# When no two agree, the classical mask still wins when its edge is this dark against the paper (share of
# the paper's level: bold drawings 0.26-0.66, faint ones 0.05-0.19 on the tuning photos) and this closed.
BOLD_EDGE, BOLD_CLOSURE = 0.25, 0.9


@dataclass(frozen=True)
class Choice:
    """The kept segmentation, its method, and one line per candidate (what was seen, kept or why not)."""

    seg: Segmentation
    method: str
    report: tuple[str, ...]


def silly(mask: np.ndarray, sheet_share: float = 1.0, seen: int = 1) -> str | None:
    """Say why an (H, W) bool candidate mask shows no character, or None when it may be one.

    `sheet_share`: the sheet's share of the photo (1.0 when no table shows); `seen`: how many
    characters the method saw (a page of text shows dozens of alike marks)."""
    import cv2
    import numpy as np

    from tasks.image.segment import fill_from_border

    if seen >= MANY_MARKS:
        return f"{seen} alike marks (a page of text or a pattern, not one drawing)"
    share = float(mask.mean())
    if share < MIN_SHARE:
        return f"{'nothing' if share == 0 else 'specks'} ({100 * share:.2f} % of the photo)"
    if share > MAX_SHEET_SHARE * sheet_share:
        return f"most of the sheet ({100 * share / sheet_share:.0f} %)"
    edges = sum(bool(e.any()) for e in (mask[0], mask[-1], mask[:, 0], mask[:, -1]))
    if edges == 4:
        return f"a region touching {edges} borders of the photo"
    pts = cv2.findNonZero(mask.astype(np.uint8))
    (_, _), (rw, rh), _ = cv2.minAreaRect(pts)
    if max(rw, rh) > MAX_ELONGATION * max(min(rw, rh), 1.0):
        return f"a straight line {max(rw, rh):.0f} px long (a pen, a ruler, the paper's edge)"
    if share >= RECT_SHARE and mask.sum() >= RECT_FILL * rw * rh:
        return f"the paper's rectangle ({100 * share:.0f} % of the photo, {100 * mask.sum() / (rw * rh):.0f} % of its box)"
    filled = float(fill_from_border(mask).mean())  # the mask with its holes filled
    if filled >= FRAME_FILL and share < 0.5 * filled:
        return f"a frame of the page (its outline encloses {100 * filled:.0f} % of the photo)"
    return None


def edge_contrast(rgb: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """How an (H, W) bool mask's edge stands against the paper just outside it, in an (H, W, 3) photo:
    the share of edge pixels darker than that paper (a closed outline: near 1), and the edge's median
    darkness as a share of the paper's level (bold ink 0.26-0.66, faint 0.05-0.19)."""
    import cv2
    import numpy as np

    from tasks.image.ink import local_mean

    m8 = mask.astype(np.uint8)
    edge = mask & (cv2.erode(m8, np.ones((3, 3), np.uint8), iterations=2) == 0)
    if not edge.any():
        return 0.0, 0.0
    dark = rgb.min(axis=2).astype(np.float32)
    outside = cv2.dilate(m8, np.ones((3, 3), np.uint8), iterations=3) == 0
    paper = np.maximum(local_mean(dark, outside, 4.0)[0], 1.0)
    inkl = cv2.erode(dark, np.ones((3, 3), np.uint8))  # the stroke's darkest pixel next to the edge
    closed = float(((paper - dark) > 6.0)[edge].mean())
    return closed, float(np.median(np.clip((paper - inkl) / paper, 0, 1)[edge]))


def pick(cands: dict[str, Segmentation], why: dict[str, str | None], rgb: np.ndarray) -> tuple[str | None, str]:
    """Name the candidate of the (H, W, 3) photo to keep among those `why` lets pass (None if none), and how."""
    ok = [n for n in PREFERENCE if n in cands and why.get(n) is None]
    if not ok:
        return None, "nothing passed"
    for a in ok:
        for b in ok:
            if a != b and iou(cands[a].mask, cands[b].mask) >= AGREE_IOU:
                return a, f"agrees with {b}"
    contrast = {n: edge_contrast(rgb, cands[n].mask) for n in ok if n != "net"}
    if "ink" in ok and contrast["ink"][1] >= BOLD_EDGE and contrast["ink"][0] >= BOLD_CLOSURE:
        return "ink", "no two agree; a bold closed outline"
    if "net" in ok:
        return "net", "no two agree; the network"
    best = max(ok, key=lambda n: contrast[n][0])
    return best, "no two agree; the most closed outline"


def refusal(rgb: np.ndarray, seen: str) -> InputError:
    """The one-line error for a photo in which no character was found: what was `seen`, what to do."""
    h, w = rgb.shape[:2]
    return InputError(f"drawing: could not find a character on the sheet of the {w}x{h} photo ({seen}); "
                      "expected one drawing on light paper: give its mask with `mask = \"...\"` (0/255 PNG, "
                      "the photo's size)")


def describe(name: str, seg: Segmentation, why: str | None) -> str:
    """One line for the report: method, what its mask covers, and the gate's verdict."""
    return f"{name}: {100 * float(seg.mask.mean()):.2f} % of the photo" + (f", rejected: {why}" if why else "")


def segment_auto(rgb: np.ndarray, work_size: int = 1000, block: int = 51, offset: float = 8.0, gap: float = 0.03,
                 holes: bool = False, weights=None) -> Choice:
    """Segment an (H, W, 3) uint8 photo with every candidate method and keep one (module docstring).

    Raises InputError when no candidate passes the gate."""
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    from tasks.image.segment import segment, shrink
    from tasks.image.segment_net import segment_net
    from tasks.image.sheet import find_sheet

    small = shrink(rgb, work_size)
    sheet_share = float(find_sheet(small).mean())
    paper = float(np.median(small.min(axis=2)))
    if paper < PAPER_LEVEL:
        raise refusal(rgb, f"no paper: the photo's median level is {paper:.0f} of 255")
    cands: dict[str, Segmentation] = {}
    why: dict[str, str | None] = {}

    def add(name: str, seg: Segmentation) -> None:
        cands[name], why[name] = seg, silly(seg.mask, sheet_share, seg.characters)

    # The two are independent and release the GIL (OpenCV, torch): side by side on two cores.
    with ThreadPoolExecutor(max_workers=2) as pool:
        ink = pool.submit(segment, rgb, work_size, block, offset, gap=gap, holes=holes)
        net = pool.submit(segment_net, rgb, weights)
        add("ink", ink.result())
        add("net", net.result())
    ok = [n for n in cands if why[n] is None]
    if len(ok) < 2 or iou(cands["ink"].mask, cands["net"].mask) < AGREE_IOU:
        add("faint", segment(rgb, work_size, block, offset, gap=gap, holes=holes, faint=True))
    name, how = pick(cands, why, rgb)
    report = tuple(describe(n, cands[n], why[n]) for n in cands)
    if name is None:
        raise refusal(rgb, "; ".join(report))
    return Choice(cands[name], name, report + (f"kept {name}: {how}",))

