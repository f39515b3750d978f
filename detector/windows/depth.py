"""Depth helpers of ``detector.windows.histograms``: the foreground of a window (the samples within the
object's depth extent of its reference depth), a window's centre depth and its depth floor,
over the strided samples and over the sub-sampled grid."""

from __future__ import annotations

import numpy as np
from pfmf.detector.features import floor_index, hod_in_range

from pfmf.errors import InputError

FOREGROUND_MODES = ("none", "floor", "centre")
"""Which samples the colour and texture histograms keep (``windows.window_histograms``)."""


def foreground_mode(foreground: bool | str | None) -> str:
    """``foreground`` argument -> one of ``FOREGROUND_MODES`` (True = "floor")."""
    if foreground is None or foreground is False:
        return "none"
    if foreground is True:
        return "floor"
    if foreground not in FOREGROUND_MODES:
        raise InputError(f"foreground must be a bool or one of {', '.join(FOREGROUND_MODES)}, "
                         f"got {foreground!r}")
    return str(foreground)


def _in_foreground(z: np.ndarray, ref: np.ndarray, mode: str, extent: float, n_bins: int
                   ) -> np.ndarray:
    """bool: sample kept by the foreground ``mode`` (depth NaN: kept; ref NaN: all kept)."""
    if mode == "floor":
        inside = hod_in_range(z, ref, extent, n_bins)
    else:
        inside = np.abs(np.asarray(z, np.float64) - ref) <= extent
    return ~np.isfinite(z) | ~np.isfinite(ref) | inside


def _centre_depths(z: np.ndarray, flat: np.ndarray, win: np.ndarray, boxes: np.ndarray,
                   width: int, n: int) -> np.ndarray:
    """(N,) lower median of the valid sampled depths in each window's central third; NaN
    if none. z, flat, win: (T,) concatenated samples of ``strided_samples`` (the grid's
    are ``_grid_centre_depths``)."""
    x, y = flat % width, flat // width
    b = boxes[np.minimum(win, max(n - 1, 0))]
    dx, dy = x - b[:, 0], y - b[:, 1]
    central = ((3 * dx >= b[:, 2]) & (3 * dx < 2 * b[:, 2]) & (3 * dy >= b[:, 3])
               & (3 * dy < 2 * b[:, 3]) & np.isfinite(z))
    out = np.full(n, np.nan)
    zv, wv = z[central], win[central]
    order = np.lexsort((zv, wv))
    nv = np.bincount(wv, minlength=n)
    has = nv > 0
    starts = np.cumsum(nv) - nv
    out[has] = zv[order][starts[has] + (nv[has] - 1) // 2]
    return out


def _grid_centre_depths(z_padded: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                        boxes: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(N,) float32 lower median of the valid grid depths in each window's central third
    (NaN if none), as ``_centre_depths`` takes it, from the central block of the grid only.

    xs, ys (N, G) of ``_grid_cells``: columns grow with their index and unused ones (W)
    fall outside every third, so the central columns of a window are the contiguous range
    [#(3 dx < w), #(3 dx < 2 w)) of column indices (dx = x - x0), and alike for rows."""
    n = len(boxes)
    h, w = shape
    out = np.full(n, np.nan, np.float32)
    if n == 0:
        return out
    ranges = []
    for v, origin, size, pad in ((xs, boxes[:, 0], boxes[:, 2], w),
                                 (ys, boxes[:, 1], boxes[:, 3], h)):
        d3 = 3 * (v - origin[:, None])
        lo = np.count_nonzero(d3 < size[:, None], axis=1)
        hi = np.count_nonzero(d3 < 2 * size[:, None], axis=1)
        k = int((hi - lo).max())
        idx = lo[:, None] + np.arange(k)
        sel = np.take_along_axis(v, np.minimum(idx, v.shape[1] - 1), axis=1)
        ranges.append(np.where(idx < hi[:, None], sel, pad))  # outside the range: margin
    cx, cy = ranges
    if cx.shape[1] == 0 or cy.shape[1] == 0:
        return out
    zc = z_padded[((cy * (w + 1))[:, :, None] + cx[:, None, :]).reshape(n, -1)]
    ok = np.isfinite(zc)
    zs = np.sort(np.where(ok, zc, np.float32(np.nan)), axis=1)  # NaN sort last
    nv = np.count_nonzero(ok, axis=1)
    mid = np.take_along_axis(zs, np.maximum((nv - 1) // 2, 0)[:, None], axis=1)[:, 0]
    return np.where(nv > 0, mid, out)


def _grid_floor(z: np.ndarray, q: float) -> np.ndarray:
    """(N,) floor (``features.depth_floor``) of each row of z (N, M); inf if no valid depth."""
    if z.shape[0] == 0:
        return np.zeros(0)
    zs = np.sort(z, axis=1)  # NaN sort last
    n_valid = np.count_nonzero(np.isfinite(z), axis=1)
    k = np.minimum(floor_index(n_valid, q), z.shape[1] - 1)
    zmin = np.take_along_axis(zs, k[:, None], axis=1)[:, 0]
    return np.where(n_valid > 0, zmin, np.inf)


def _segment_floor(z: np.ndarray, win: np.ndarray, counts: np.ndarray, q: float
                   ) -> np.ndarray:
    """(N,) floor (``features.depth_floor``) of each consecutive segment of z; inf if none."""
    valid = np.isfinite(z)
    zv, wv = z[valid], win[valid]
    order = np.lexsort((zv, wv))
    zs = zv[order]
    n_valid = np.bincount(wv, minlength=len(counts))
    starts = np.cumsum(n_valid) - n_valid
    out = np.full(len(counts), np.inf)
    has = n_valid > 0
    out[has] = zs[starts[has] + floor_index(n_valid[has], q)]
    return out
