"""The top-down map of a search episode as a PNG: the room's floor (furniture dark, free
floor light, the cells that see the object within 2 m tinted green), the base's path (blue,
start circled), where it stopped (red cross; an orange ring for "not here", none at the
time limit) and the object (green star; absent objects are not drawn). North (+y) is up.
"""

from __future__ import annotations

import cv2
import numpy as np

from pfmf.errors import InputError

SCALE = 4
"""Pixels per grid cell."""


def map_png(floor, rec: dict, *, goals: np.ndarray | None = None) -> bytes:
    """The map of episode record ``rec`` (``path``, ``answer``, ``object_xy``, ``success``,
    ``object``, ``condition``) on ``floor`` (``search.floor.FloorGrid``) as PNG bytes."""
    ny, nx = floor.shape
    img = np.full((ny, nx, 3), 235, np.uint8)
    img[~floor.free] = (200, 200, 200)
    img[floor.occupied] = (70, 70, 70)
    if goals is not None:
        img[goals] = (170, 225, 170)
    img = cv2.resize(img, (nx * SCALE, ny * SCALE), interpolation=cv2.INTER_NEAREST)

    def px(xy):
        c = (xy[0] - floor.origin[0]) / floor.cell_m
        r = (xy[1] - floor.origin[1]) / floor.cell_m
        return int(round((c + 0.5) * SCALE)), int(round((r + 0.5) * SCALE))

    pts = np.array([px(p) for p in rec["path"]], np.int32)
    if len(pts) > 1:
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (200, 90, 20), 2, cv2.LINE_AA)
    if len(pts):
        cv2.circle(img, tuple(int(v) for v in pts[0]), 7, (200, 90, 20), 2, cv2.LINE_AA)
    if rec.get("object_xy") is not None:
        cv2.drawMarker(img, px(rec["object_xy"]), (0, 150, 0), cv2.MARKER_STAR, 16, 2)
    if len(pts) and rec.get("answer") == "here":
        cv2.drawMarker(img, tuple(int(v) for v in pts[-1]), (0, 0, 220), cv2.MARKER_CROSS,
                       18, 3)
    elif len(pts) and rec.get("answer") == "not_here":
        cv2.circle(img, tuple(int(v) for v in pts[-1]), 10, (0, 140, 255), 3, cv2.LINE_AA)
    img = np.ascontiguousarray(img[::-1])  # +y up
    verdict = ("success" if rec.get("success") else
               ("correct not here" if rec.get("correct_not_here") else
                (rec.get("answer") or "time limit")))
    text = (f"{rec['object']} {rec['condition']} "
            f"{'present' if rec.get('present', True) else 'absent'}: {verdict}")
    cv2.putText(img, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise InputError("the search map cannot be encoded as PNG")
    return buf.tobytes()
