"""A template tracker for ``pfmf sweep --tracker``: a template to start your own from.

Normalised cross-correlation (``cv2.matchTemplate``, TM_CCOEFF_NORMED, on grey levels) of
the first box's patch in a search window around the last box; the template follows the
target slowly (a running mean). NCC is blind to a uniform change of brightness and
contrast, which is what the sweep's light ramp mostly is. The box keeps its first size.

Run from the repository's root (docs/plugins.md, examples/README.md)::

    pfmf sweep --object tea_box --frames 30 --out out/sweep \\
        --tracker examples.template_tracker:make

The contract: pfmf calls ``make(object_name, seed)`` once per sweep, then
``init(frame, box_xywh)`` on frame 0 with the true box and ``update(frame)`` on every later
frame, which returns (x, y, w, h) in pixels or None (lost). ``frame.colour`` is (H, W, 3)
uint8 BGR, ``frame.depth`` (H, W) float32 metres (NaN invalid), ``frame.K`` (3, 3).
"""

from __future__ import annotations

import cv2
import numpy as np


class TemplateTracker:
    """NCC template matching in a window around the last box."""

    def __init__(self, search: float = 0.75, min_ncc: float = 0.4, learn: float = 0.1):
        self.search = search  # margin of the search window, in box widths / heights
        self.min_ncc = min_ncc  # below this best correlation the target is reported lost
        self.learn = learn  # weight of the new patch in the template's running mean
        self.template: np.ndarray | None = None
        self.box = (0, 0, 1, 1)

    @staticmethod
    def _grey(frame) -> np.ndarray:
        return cv2.cvtColor(frame.colour, cv2.COLOR_BGR2GRAY).astype(np.float32)

    def init(self, frame, box_xywh) -> None:
        grey = self._grey(frame)
        height, width = grey.shape
        x, y, w, h = (int(round(v)) for v in box_xywh)
        x, y = min(max(x, 0), width - 2), min(max(y, 0), height - 2)
        w, h = max(2, min(w, width - x)), max(2, min(h, height - y))
        self.box = (x, y, w, h)
        self.template = grey[y:y + h, x:x + w].copy()

    def update(self, frame):
        grey = self._grey(frame)
        height, width = grey.shape
        x, y, w, h = self.box
        mx, my = int(self.search * w) + 1, int(self.search * h) + 1
        x0, y0 = max(0, x - mx), max(0, y - my)
        x1, y1 = min(width, x + w + mx), min(height, y + h + my)
        if x1 - x0 < w or y1 - y0 < h:
            return None
        ncc = cv2.matchTemplate(grey[y0:y1, x0:x1], self.template, cv2.TM_CCOEFF_NORMED)
        _, best, _, (bx, by) = cv2.minMaxLoc(ncc)
        if not best >= self.min_ncc:  # also catches NaN (a flat, black window)
            return None
        self.box = (x0 + bx, y0 + by, w, h)
        patch = grey[self.box[1]:self.box[1] + h, self.box[0]:self.box[0] + w]
        self.template = (1 - self.learn) * self.template + self.learn * patch
        return tuple(float(v) for v in self.box)


def make(object_name: str, seed: int) -> TemplateTracker:
    """The factory ``pfmf sweep --tracker examples.template_tracker:make`` calls (the object
    and the seed are not needed here: the tracker learns from the first box alone)."""
    return TemplateTracker()
