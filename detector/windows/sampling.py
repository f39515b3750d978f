"""What ``detector.windows.histograms`` reads its histograms from: a frame's per-pixel features and the
pixels each window samples of them.

Per frame, ``precompute`` turns the image into per-pixel bins once (HS bin, CCT class, valid
depth), a ``FrameFeatures``; its ``padded`` copy adds a margin (bins past the last, NaN depth)
for the sampling grid's unused cells. Per window set, ``clip_boxes`` clips the windows to the
image, ``grid_samples`` and ``_grid_cells`` place the automatic sub-sampled grid,
``strided_samples`` every ``stride``-th pixel, and ``central_boxes`` the central region a
depth histogram may be taken from (``check_region`` checks its fraction)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from pfmf.detector.cct import (
    DEFAULT_CCT_RADIUS,
    DEFAULT_CCT_THRESHOLD,
    N_CCT,
    cct_class_table,
    cct_codes,
)
from pfmf.detector.feature_input import _check_bgr, _check_depth
from pfmf.detector.features import N_HS, hs_bin_index

from pfmf.errors import InputError


@dataclass(frozen=True, eq=False)
class FrameFeatures:
    """Per-pixel features of one frame, computed once and shared by every window."""

    hs_bins: np.ndarray
    """(H, W) int16 HS colour bin in [0, 320)."""
    cct: np.ndarray
    """(H, W) int16 CCT class in [0, 834)."""
    depth_m: np.ndarray
    """(H, W) float32 depth, metres, NaN invalid."""
    shape: tuple[int, int]
    """(H, W) image size, pixels."""
    cct_radius: float = DEFAULT_CCT_RADIUS
    """CCT radius used, pixels."""
    cct_threshold: float = DEFAULT_CCT_THRESHOLD
    """CCT threshold used, 8-bit intensity units."""

    @cached_property
    def padded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """((H + 1) * (W + 1),) flattened int16 HS bins, int16 CCT classes and float32
        depth (metres) of the image with one more row and column holding N_HS, N_CCT and
        NaN: the sampling grid's unused cells point into that margin, so a gather needs no
        mask (``_grid_cells``). Made on first use, kept on the instance."""
        h, w = self.shape
        out = []
        for a, fill in ((self.hs_bins, N_HS), (self.cct, N_CCT), (self.depth_m, np.nan)):
            p = np.full((h + 1, w + 1), fill, dtype=a.dtype)
            p[:h, :w] = a
            out.append(p.ravel())
        return tuple(out)


def precompute(
    colour: np.ndarray,
    depth_m: np.ndarray,
    *,
    cct_radius: float = DEFAULT_CCT_RADIUS,
    cct_threshold: float = DEFAULT_CCT_THRESHOLD,
    class_table: np.ndarray | None = None,
    cct_relative: float | None = None,
    cct_smooth: float = 0.0,
    colour_smooth: float = 0.0,
) -> FrameFeatures:
    """(H, W, 3) uint8 BGR and (H, W) float depth (metres, NaN invalid) -> FrameFeatures.

    The CCT is computed on the grey image (cv2 BGR2GRAY). ``class_table`` may be passed to
    avoid rebuilding ``cct_class_table()`` for every frame. ``colour_smooth`` > 0: the HS
    bins are those of the colour image smoothed by a Gaussian of that std (pixels); the
    CCT's grey image is not affected (it has its own ``cct_smooth``).
    """
    if not colour_smooth >= 0:
        raise InputError(f"colour_smooth must be >= 0 pixels, got {colour_smooth}")
    colour = _check_bgr(colour)
    depth_m = _check_depth(depth_m)
    if depth_m.shape != colour.shape[:2]:
        raise InputError(
            f"depth {depth_m.shape} must have the colour image's (H, W) {colour.shape[:2]}"
        )
    gray = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY)
    table = cct_class_table() if class_table is None else class_table
    return FrameFeatures(
        hs_bins=hs_bin_index(colour if colour_smooth <= 0
                             else cv2.GaussianBlur(colour, (0, 0), float(colour_smooth))),
        cct=cct_codes(gray, radius=cct_radius, threshold=cct_threshold, class_table=table,
                      relative=cct_relative, smooth=cct_smooth),
        depth_m=np.ascontiguousarray(depth_m, dtype=np.float32),
        shape=(int(colour.shape[0]), int(colour.shape[1])),
        cct_radius=float(cct_radius),
        cct_threshold=float(cct_threshold),
    )


def clip_boxes(boxes_xywh: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(N, 4) boxes (x, y, w, h) -> (N, 4) int64 boxes clipped to an (H, W) image.

    Floats are rounded to the nearest pixel; a box fully outside gets w = 0 or h = 0.
    """
    b = np.asarray(boxes_xywh)
    if b.ndim != 2 or b.shape[1] != 4 or not np.issubdtype(b.dtype, np.number):
        raise InputError(f"boxes must be (N, 4) numbers (x, y, w, h), got shape {b.shape}")
    if np.issubdtype(b.dtype, np.floating):
        if not np.isfinite(b).all():
            raise InputError("boxes must be finite")
        b = np.rint(b)
    b = b.astype(np.int64)
    H, W = shape
    x0 = np.clip(b[:, 0], 0, W)
    y0 = np.clip(b[:, 1], 0, H)
    x1 = np.clip(b[:, 0] + np.maximum(b[:, 2], 0), 0, W)
    y1 = np.clip(b[:, 1] + np.maximum(b[:, 3], 0), 0, H)
    return np.stack([x0, y0, x1 - x0, y1 - y0], axis=1)


def grid_samples(
    boxes_xywh: np.ndarray, grid: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The automatic sampling grid: per window gx = min(grid, w) columns, gy rows.

    Column j < gx of window (x0, w) is x0 + floor((j + 0.5) w / gx) (every pixel when
    w <= grid, else an even real-valued stride w / grid). Returns xs (N, grid), ys (N, grid)
    int64 pixel coordinates and xs_ok, ys_ok (N, grid) bool marking j < gx (resp. gy); the
    window's samples are the pairs with both ok, gx * gy of them.
    """
    j = np.arange(grid, dtype=np.float64)[None, :] + 0.5
    out = []
    for origin, size in ((boxes_xywh[:, 0], boxes_xywh[:, 2]), (boxes_xywh[:, 1], boxes_xywh[:, 3])):
        g = np.minimum(size, grid)[:, None]
        ok = j < g
        off = np.floor(j * size[:, None] / np.maximum(g, 1)).astype(np.int64)
        out.append((np.where(ok, origin[:, None] + off, 0), ok))
    (xs, xs_ok), (ys, ys_ok) = out
    return xs, ys, xs_ok, ys_ok


def central_boxes(boxes_xywh: np.ndarray, fraction: float) -> np.ndarray:
    """(N, 4) int64 central part of integer boxes: each side ``fraction`` of the box's side
    (rounded, at least 1 pixel of a non-empty side), centred (the extra pixel of an odd
    margin goes after). ``fraction`` 1 returns the boxes."""
    b = np.asarray(boxes_xywh, np.int64)
    if fraction >= 1.0:
        return b
    wh = b[:, 2:]
    cwh = np.where(wh > 0, np.maximum(np.rint(wh * fraction).astype(np.int64), 1), 0)
    return np.concatenate([b[:, :2] + (wh - cwh) // 2, cwh], axis=1)


def check_region(region: float) -> float:
    region = float(region)
    if not (np.isfinite(region) and 0.0 < region <= 1.0):
        raise InputError(f"depth_region must be in (0, 1], got {region}")
    return region


def strided_samples(
    boxes_xywh: np.ndarray, stride: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel indices of every window's stride grid, concatenated window by window.

    Window i samples x0 + s*j (j < ceil(w/s)), y0 + s*k (k < ceil(h/s)), row by row.
    Returns (flat (T,) int64 indices into an image of that width, counts (N,) int64).
    """
    x0, y0, w, h = (boxes_xywh[:, i] for i in range(4))
    nx = -(-w // stride)
    ny = -(-h // stride)
    counts = nx * ny
    win = np.repeat(np.arange(len(counts)), counts)
    starts = np.cumsum(counts) - counts
    k = np.arange(int(counts.sum()), dtype=np.int64) - starts[win]
    nxw = nx[win]
    flat = (y0[win] + (k // nxw) * stride) * width + x0[win] + (k % nxw) * stride
    return flat, counts


def _grid_cells(boxes: np.ndarray, samples: int, shape: tuple[int, int]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The grid of ``grid_samples`` (G = ceil(sqrt(samples))) in ``FrameFeatures.padded``
    terms: xs, ys (N, G) int64 columns and rows (W, resp. H, in unused ones), flat
    (N, G*G) int64 indices into the (H + 1, W + 1) padded image (an unused cell lands in
    its margin) and (N,) int64 counts of used cells."""
    h, w = shape
    grid = math.ceil(math.sqrt(samples))
    xs, ys, xs_ok, ys_ok = grid_samples(boxes, grid)
    xs = np.where(xs_ok, xs, w)
    ys = np.where(ys_ok, ys, h)
    flat = ((ys * (w + 1))[:, :, None] + xs[:, None, :]).reshape(len(boxes), grid * grid)
    counts = (np.count_nonzero(xs_ok, axis=1) * np.count_nonzero(ys_ok, axis=1)).astype(np.int64)
    return xs, ys, flat, counts

