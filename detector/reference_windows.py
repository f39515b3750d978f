"""Reference histograms of the learning phase: one view's window cut into parts.

``part_boxes_unit`` lays out the parts (the whole window, then a grid row by row) in unit
coordinates, ``part_pixel_boxes`` in a window's pixels, and ``reference_histograms`` makes
a view's colour, texture and depth histograms of each part the way
``windows.window_histograms`` reads a detection window (module doc of ``detector.model``
for the choices), so that a correct window and its reference read alike.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from pfmf.detector.cct import N_CCT, cct_codes
from pfmf.detector.features import (
    DEFAULT_DEPTH_FLOOR_QUANTILE,
    N_HS,
    depth_floor,
    hod_counts,
    hs_bin_index,
)
from pfmf.detector.windows.sampling import central_boxes, check_region

from pfmf.errors import InputError

DEPTH_REFERENCE_MODES = ("object", "window")
"""What a reference's depth histogram counts (``reference_histograms``)."""


def part_boxes_unit(parts: tuple[int, int]) -> np.ndarray:
    """(1 + gx * gy, 4) unit boxes: the whole window, then the grid row by row."""
    gx, gy = parts
    if int(gx) != gx or int(gy) != gy or not (1 <= gx <= 8 and 1 <= gy <= 8):
        raise InputError(f"parts must be a (gx, gy) grid of integers in [1, 8], got {parts}")
    boxes = [(0.0, 0.0, 1.0, 1.0)]
    for iy in range(gy):
        for ix in range(gx):
            boxes.append((ix / gx, iy / gy, 1.0 / gx, 1.0 / gy))
    return np.array(boxes, dtype=np.float64)


def part_pixel_boxes(window_wh: tuple[int, int], parts_unit: np.ndarray) -> np.ndarray:
    """(P, 4) int64 part boxes (x, y, w, h) inside a window of (w, h) pixels (edges rounded)."""
    w, h = window_wh
    x0 = np.rint(parts_unit[:, 0] * w).astype(np.int64)
    y0 = np.rint(parts_unit[:, 1] * h).astype(np.int64)
    x1 = np.rint((parts_unit[:, 0] + parts_unit[:, 2]) * w).astype(np.int64)
    y1 = np.rint((parts_unit[:, 1] + parts_unit[:, 3]) * h).astype(np.int64)
    return np.stack([x0, y0, x1 - x0, y1 - y0], axis=1)


def reference_histograms(
    colour: np.ndarray, depth: np.ndarray, mask: np.ndarray, window: np.ndarray,
    parts_unit: np.ndarray, extent: float, n_bins: int, radius: float, threshold: float,
    table: np.ndarray, floor_quantile: float = DEFAULT_DEPTH_FLOOR_QUANTILE,
    pixels: str = "object", depth_pixels: str = "window", depth_region: float = 1.0,
    depth_anchor: str = "centre", cct_relative: float | None = None,
    cct_smooth: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Learning-side histograms of one reference window and its parts.

    colour (H, W, 3) uint8, depth (H, W) metres, mask (H, W) bool object pixels, ``window``
    (x, y, w, h) pixels (may overhang the image), ``parts_unit`` (P, 4). Colour and texture
    count the object's pixels of each part; depth bins the object's depths from their floor
    (``features.depth_floor``) over ``extent`` and counts every other pixel of the part,
    and the object's depths outside the range, in the beyond bin.
    The CCT is computed on a crop with a margin, so the window sees true neighbours.
    With ``pixels="window"`` every pixel of the part counts instead, as at detection time
    (``window_histograms`` without ``foreground``). Returns (P, 320), (P, 834),
    (P, n_bins + 1) float64 normalised (zero rows when a part has no object pixel) and the
    object fraction (P,) of each part. ``depth_pixels="window"`` makes the depth histogram
    exactly as ``window_histograms`` makes a detection window's: every valid depth of the
    part's central ``depth_region`` (``central_boxes`` of the part clipped to the image),
    floor from those depths, the ones outside the range in the beyond bin (invalid depths
    not counted).
    """
    if pixels not in ("object", "window"):
        raise InputError(f"pixels must be 'object' or 'window', got {pixels!r}")
    if depth_pixels not in DEPTH_REFERENCE_MODES:
        raise InputError(f"depth_pixels must be one of {', '.join(DEPTH_REFERENCE_MODES)}, "
                         f"got {depth_pixels!r}")
    depth_region = check_region(depth_region)
    H, W = mask.shape
    x, y, w, h = (int(v) for v in window)
    m = math.ceil(radius) + 1
    cx0, cy0 = max(x - m, 0), max(y - m, 0)
    cx1, cy1 = min(x + w + m, W), min(y + h + m, H)
    gray = cv2.cvtColor(np.ascontiguousarray(colour[cy0:cy1, cx0:cx1]), cv2.COLOR_BGR2GRAY)
    cct = cct_codes(gray, radius=radius, threshold=threshold, class_table=table,
                    relative=cct_relative, smooth=cct_smooth)
    hs = hs_bin_index(np.ascontiguousarray(colour[cy0:cy1, cx0:cx1]))
    p_count = len(parts_unit)
    out_c = np.zeros((p_count, N_HS))
    out_t = np.zeros((p_count, N_CCT))
    out_d = np.zeros((p_count, n_bins + 1))
    frac = np.zeros(p_count)
    for p, (px, py, pw, ph) in enumerate(part_pixel_boxes((w, h), parts_unit)):
        ax0, ay0 = max(x + px, 0), max(y + py, 0)  # the part clipped to the image
        ax1, ay1 = min(x + px + pw, W), min(y + py + ph, H)
        if ax1 <= ax0 or ay1 <= ay0:
            continue
        sl = (slice(ay0, ay1), slice(ax0, ax1))
        cl = (slice(ay0 - cy0, ay1 - cy0), slice(ax0 - cx0, ax1 - cx0))
        frac[p] = mask[sl].mean()
        mk = mask[sl] if pixels == "object" else np.ones(mask[sl].shape, bool)
        out_c[p] = np.bincount(hs[cl][mk], minlength=N_HS)
        out_t[p] = np.bincount(cct[cl][mk], minlength=N_CCT)
        if depth_pixels == "window":
            dx, dy, dw, dh = central_boxes(np.array([[ax0, ay0, ax1 - ax0, ay1 - ay0]]),
                                           depth_region)[0]
            z = depth[dy:dy + dh, dx:dx + dw].ravel()
            z = z[np.isfinite(z)]
            if depth_anchor == "centre":
                # the central third (3 dx >= w, 3 dx < 2 w) of the region, as detection takes it
                zc = depth[dy + -(-dh // 3): dy + -(-2 * dh // 3),
                           dx + -(-dw // 3): dx + -(-2 * dw // 3)].ravel()
                zc = np.sort(zc[np.isfinite(zc)])
                if zc.size and z.size:
                    lo = float(zc[(zc.size - 1) // 2]) - 0.5 * extent
                    out_d[p] = hod_counts(z, lo, extent, n_bins, beyond_bin=True)
                    continue
            if z.size:
                lo = depth_floor(z, floor_quantile)
                out_d[p] = hod_counts(z, lo, extent, n_bins, beyond_bin=True)
            continue
        z = depth[sl][mk]
        z = z[np.isfinite(z)]
        if z.size:
            lo = depth_floor(z, floor_quantile)
            out_d[p] = hod_counts(z, lo, extent, n_bins, beyond_bin=True)
            out_d[p, n_bins] += (~mk).sum()  # background pixels of the part (none: window)
    norm = [a / np.maximum(a.sum(axis=1, keepdims=True), 1e-300) for a in (out_c, out_t, out_d)]
    return norm[0], norm[1], norm[2], frac
