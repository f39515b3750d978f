"""A colour detector for ``pfmf table1 --detector``: a template to start your own from.

Each object's hue-saturation histogram is read from the object database that the learning
phase made (``pfmf.load_database``: the mean of its whole-window reference histograms,
32 hue x 10 saturation bins); ``detect`` back-projects it onto the frame
(``cv2.calcBackProject``), smooths and thresholds the result and reports each large enough
blob's box with its mean back-projection as the score. No depth, no texture: it is the
simplest detector that can find anything, and it fails in the dark.

Run from the repository's root (docs/plugins.md, examples/README.md)::

    pfmf table1 --scenes out/scenes --db out/db.npz --out out/table1 \\
        --detector examples.colour_detector:make

The contract: pfmf calls ``make(object_names, seed, database)`` once per worker process,
then ``detect(frame, object_name)`` per (scene, object), which returns a list of
``((x, y, w, h), score)`` with boxes in pixels and scores in [0, 1]. ``frame.colour`` is
(H, W, 3) uint8 BGR, ``frame.depth`` (H, W) float32 metres (NaN invalid), ``frame.K`` (3, 3).
"""

from __future__ import annotations

import cv2
import numpy as np

from pfmf import load_database


class ColourDetector:
    """HS histogram back-projection, one blob per detection."""

    def __init__(self, histograms: dict[str, np.ndarray], threshold: float = 0.25,
                 min_area_px: int = 150, max_detections: int = 5):
        self.histograms = histograms  # name -> (32, 10) float32, peak 255
        self.threshold = threshold  # smoothed back-projection kept, fraction of the peak
        self.min_area_px = min_area_px  # smaller blobs are dropped, pixels
        self.max_detections = max_detections

    def detect(self, frame, object_name: str):
        hsv = cv2.cvtColor(frame.colour, cv2.COLOR_BGR2HSV)
        back = cv2.calcBackProject([hsv], [0, 1], self.histograms[object_name],
                                   [0, 180, 0, 256], 1)
        back = cv2.GaussianBlur(back.astype(np.float32) / 255.0, (0, 0), 3)
        blobs = (back >= self.threshold).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(blobs)
        found = []
        for i in range(1, n):
            x, y, w, h, area = (int(v) for v in stats[i])
            if area >= self.min_area_px:
                score = float(np.clip(back[labels == i].mean(), 0.0, 1.0))
                found.append(((float(x), float(y), float(w), float(h)), score))
        found.sort(key=lambda d: -d[1])
        return found[:self.max_detections]


def make(object_names, seed: int, database: str) -> ColourDetector:
    """The factory ``pfmf table1 --detector examples.colour_detector:make`` calls."""
    models = load_database(database)
    histograms = {}
    for name in object_names:
        hs = models[name].colour[:, :, 0, :].reshape(-1, 32, 10).mean(axis=0)  # part 0: whole
        histograms[name] = (255.0 * hs / max(float(hs.max()), 1e-12)).astype(np.float32)
    return ColourDetector(histograms)
