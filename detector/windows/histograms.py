"""Fast per-window histograms: the detector's hot path.

Per frame, ``precompute`` turns the image into per-pixel bins once (HS bin, CCT class, valid
depth). Per particle set, ``window_histograms`` gathers each window's pixels on a sub-sampled
grid (a step chosen from the window size so that every window keeps about ``min_samples``
pixels, ``texture_samples`` for the 834-bin texture, all of them when smaller), and builds
all windows' histograms with one ``np.bincount`` per feature over ``window * n_bins + bin``.
Distances to references are then one matrix product of square roots
(``features.bhattacharyya_matrix``). On the grid, the cells a window smaller than the grid
leaves unused point into a margin of ``FrameFeatures.padded`` (bins past the last, NaN
depth), so no gather needs a mask; a window's centre depth comes from the central block of
its grid only (its central third is a contiguous range of grid rows and columns), and its
floor only where the depth range falls back to it. ``features`` leaves out the histograms
not needed (the colour-only method builds colour alone). The per-frame features
(``precompute``) and the sampling grids are ``detector.windows.sampling``'s, the depth helpers
``detector.windows.depth``'s.

Windows are clipped to the image. A window with no pixel left, or no valid depth, gets an
all-zero histogram (distance 1 to everything) and ``depth_valid`` False.

Depth histogram of a window (paper: depths from the window's minimum over the object's
learned extent). We anchor the range on the window's centre by default
(``DEFAULT_DEPTH_ANCHOR`` "centre"): from half the extent in front of the lower median of
the valid samples in the window's central third, to half the extent behind it (windows
without a valid central depth fall back to the floor rule); every other valid depth goes
to the beyond bin. Why: on a table the nearest surface in an object's window is the table
top in front of it, so the floor slides the object out of its own range. The references
(``reference_windows.reference_histograms``, ``depth_pixels="window"``) are made by the
same rule on the reference window: every valid depth of it, same anchor, same beyond bin,
invalid depths not counted, so a correct window and its reference read alike. A central
``depth_region`` (depths of the window's central part only) is off (1.0): it separates
objects less well. Evidence: ``docs/results/depth.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pfmf.detector.cct import N_CCT
from pfmf.detector.features import (
    DEFAULT_DEPTH_FLOOR_QUANTILE,
    DEFAULT_N_DEPTH_BINS,
    N_HS,
    _check_quantile,
    hod_bin_index,
)
from pfmf.detector.windows.depth import (
    _centre_depths,
    _grid_centre_depths,
    _grid_floor,
    _in_foreground,
    _segment_floor,
    foreground_mode,
)
from pfmf.detector.windows.sampling import (
    FrameFeatures,
    _grid_cells,
    central_boxes,
    check_region,
    clip_boxes,
    strided_samples,
)

from pfmf.errors import InputError

DEFAULT_MIN_SAMPLES = 400
"""The automatic grid samples ceil(sqrt(this))^2 pixels per window (fewer if smaller)."""
DEFAULT_DEPTH_REGION = 1.0
"""Side of the central region of a window whose depths make its depth histogram, as a
fraction of the window's side (1 = the whole window). Read at call time when
``window_histograms(depth_region=None)``."""
DEFAULT_DEPTH_ANCHOR = "centre"
"""Where a window's depth range starts (read at call time when ``depth_anchor=None``):
"floor" at the low quantile of its valid depths, "centre" half the extent in front of the
lower median depth of its central third (``_centre_depths``)."""
DEPTH_ANCHORS = ("floor", "centre")
"""The choices of ``depth_anchor``."""
WINDOW_FEATURES = ("colour", "texture", "depth")
"""The histograms ``window_histograms`` can build (its ``features``)."""
DEFAULT_TEXTURE_SAMPLES = 400
"""Pixels sampled per window for the texture histogram (834 bins), the same way; more
helps texture at about twice the cost of all windows (``docs/results/texture.md``)."""


@dataclass(frozen=True, eq=False)
class WindowHistograms:
    """The L1-normalised histograms of N windows (rows of zeros for empty windows); a
    feature not asked of ``window_histograms`` (its ``features``) holds None."""

    colour: np.ndarray | None
    """(N, 320) float32 HS histograms."""
    texture: np.ndarray | None
    """(N, 834) float32 CCT histograms."""
    depth: np.ndarray | None
    """(N, Nd + 1) float32 HOD (last column: valid pixels beyond the range), or (N, Nd)."""
    depth_valid: np.ndarray | None
    """(N,) bool: the window had at least one valid depth (None with ``depth``)."""
    n_samples: np.ndarray
    """(N,) int64 pixels sampled per window (after clipping and striding)."""
    boxes_xywh: np.ndarray
    """(N, 4) int64 boxes after clipping to the image, pixels."""
    strides: np.ndarray
    """(N,) float64 sampling step per window (the larger of x and y), pixels."""


def window_histograms(
    ff: FrameFeatures,
    boxes_xywh: np.ndarray,
    *,
    depth_extent_m: float,
    n_depth_bins: int = DEFAULT_N_DEPTH_BINS,
    stride: int | None = None,
    min_samples: int = DEFAULT_MIN_SAMPLES,
    beyond_bin: bool = True,
    floor_quantile: float = DEFAULT_DEPTH_FLOOR_QUANTILE,
    foreground: bool | str = False,
    texture_samples: int = DEFAULT_TEXTURE_SAMPLES,
    depth_region: float | None = None,
    depth_anchor: str | None = None,
    features: tuple[str, ...] | None = None,
) -> WindowHistograms:
    """Colour, texture and depth histograms of N windows (x, y, w, h) at once.

    ``stride`` None (the fast path) samples each window on a G x G grid, G =
    ceil(sqrt(min_samples)), with an even stride of w / G pixels (every pixel of a side
    shorter than G; see ``grid_samples``); texture on its own grid of ``texture_samples``
    when that differs (its 834 bins gain from more samples; see DEFAULT_TEXTURE_SAMPLES). An
    int samples every ``stride``-th pixel in x and y from the window's corner (1 = every
    pixel). The depth histogram of a window keeps its valid depths in [floor, floor +
    depth_extent_m], the floor being the ``floor_quantile`` quantile of its valid samples
    (``features.hod_window``), with the trailing outside-the-range bin when ``beyond_bin``.
    ``foreground`` removes background from colour and texture (the model's references count
    only the object's pixels; see ``windows.depth.FOREGROUND_MODES``): "none" (False) whole
    windows; "floor" (True) the samples whose depth is in the depth histogram's range;
    "centre" the samples within depth_extent_m of the window's centre depth (lower median of the valid depths in its central third);
    samples without depth are always kept. ``depth_region`` (None: DEFAULT_DEPTH_REGION)
    takes the depth histogram (its samples, floor and ``depth_valid``) from the window's
    central ``central_boxes`` region only, sampled the same way; the foreground's floor
    stays the whole window's. ``features`` (None: all of ``WINDOW_FEATURES``) names the
    histograms to build; the others are not computed and hold None in the result, as does
    ``depth_valid`` without "depth". The histograms built are the same either way (a
    foreground still reads the depths it needs).
    """
    if not (np.isfinite(depth_extent_m) and depth_extent_m > 0):
        raise InputError(f"depth_extent_m must be positive and finite, got {depth_extent_m}")
    if int(n_depth_bins) != n_depth_bins or not 1 <= n_depth_bins <= 1024:
        raise InputError(f"n_depth_bins must be an integer in [1, 1024], got {n_depth_bins}")
    if min_samples < 1 or texture_samples < 1:
        raise InputError(f"min_samples and texture_samples must be >= 1, got {min_samples}, "
                         f"{texture_samples}")
    _check_quantile(floor_quantile)
    if stride is not None and (int(stride) != stride or stride < 1):
        raise InputError(f"stride must be a positive integer or None, got {stride}")
    region = check_region(DEFAULT_DEPTH_REGION if depth_region is None else depth_region)
    anchor = DEFAULT_DEPTH_ANCHOR if depth_anchor is None else depth_anchor
    if anchor not in DEPTH_ANCHORS:
        raise InputError(f"depth_anchor must be one of {', '.join(DEPTH_ANCHORS)}, got {anchor!r}")
    opts = _Options(extent=depth_extent_m, n_bins=int(n_depth_bins),
                    beyond_bin=bool(beyond_bin), quantile=float(floor_quantile),
                    mode=foreground_mode(foreground), region=region, anchor=anchor,
                    features=_check_features(features))
    boxes = clip_boxes(boxes_xywh, ff.shape)
    if stride is None:
        return _grid_histograms(ff, boxes, opts, min_samples, texture_samples)
    return _strided_histograms(ff, boxes, opts, int(stride))


@dataclass(frozen=True)
class _Options:
    """The checked options of one ``window_histograms`` call."""

    extent: float
    """Depth extent of the range, metres (as given: its type enters the arithmetic)."""
    n_bins: int
    """Depth bins in the range."""
    beyond_bin: bool
    """Whether the depth histogram has the trailing outside-the-range bin."""
    quantile: float
    """Floor quantile of the valid depths."""
    mode: str
    """Foreground mode (``windows.depth.FOREGROUND_MODES``)."""
    region: float
    """Side of the depth histogram's central region, fraction of the window's."""
    anchor: str
    """Depth anchor (``DEPTH_ANCHORS``)."""
    features: tuple[str, ...]
    """Histograms to build (``WINDOW_FEATURES``)."""


def _check_features(features: tuple[str, ...] | None) -> tuple[str, ...]:
    if features is None:
        return WINDOW_FEATURES
    if isinstance(features, str) or any(f not in WINDOW_FEATURES for f in features):
        raise InputError(f"features must be a tuple of names from {', '.join(WINDOW_FEATURES)}"
                         f" (or None for all), got {features!r}")
    return tuple(features)


def _grid_histograms(ff: FrameFeatures, boxes: np.ndarray, o: _Options, min_samples: int,
                     texture_samples: int) -> WindowHistograms:
    """``window_histograms`` on the automatic grid; boxes (N, 4) already clipped."""
    hs_p, cct_p, z_p = ff.padded
    want_c, want_t = "colour" in o.features, "texture" in o.features
    want_d = "depth" in o.features
    fg = o.mode != "none" and (want_c or want_t)
    xs, ys, flat, counts = _grid_cells(boxes, min_samples, ff.shape)
    z = z_p[flat] if fg or (want_d and o.region >= 1.0) else None
    ref = centre = zmin = None  # zmin, centre: of the whole windows, when computed
    if fg:  # colour and texture of the samples in the depth range (or without depth)
        if o.mode == "floor":
            zmin = _grid_floor(z, o.quantile)
            ref = np.where(np.isfinite(zmin), zmin, 0.0)
        else:
            ref = centre = _grid_centre_depths(z_p, xs, ys, boxes, ff.shape)
    depth = depth_valid = None
    if want_d:
        if o.region < 1.0:  # the depth histogram from the central region's own samples
            dboxes = central_boxes(boxes, o.region)
            dxs, dys, dflat, _ = _grid_cells(dboxes, min_samples, ff.shape)
            dz = z_p[dflat]
            c, floor = None, None
        else:
            dboxes, dxs, dys, dz, c, floor = boxes, xs, ys, z, centre, zmin
        if o.anchor == "centre":  # windows without a valid depth in their central third: floor
            if c is None:
                c = _grid_centre_depths(z_p, dxs, dys, dboxes, ff.shape)
            dmin = c.astype(np.float64) - 0.5 * o.extent
            missing = np.flatnonzero(~np.isfinite(c))  # the floor of these rows only
            if missing.size:
                dmin[missing] = floor[missing] if floor is not None else \
                    _grid_floor(dz[missing], o.quantile)
        else:
            dmin = floor if floor is not None else _grid_floor(dz, o.quantile)
        depth_valid = np.isfinite(dmin)
        dlo = np.where(depth_valid, dmin, 0.0)
        depth = _grid_depth_histograms(dz, dlo, o)
    strides = np.maximum(boxes[:, 2:].max(axis=1) / math.ceil(math.sqrt(min_samples)), 1.0)
    colour = texture = None
    if want_c:
        keep = _in_foreground(z, ref[:, None], o.mode, o.extent, o.n_bins) if fg else None
        colour = _grid_counts(hs_p[flat], N_HS, keep)
        colour = _row_normalise(colour, None if fg else counts)
    if want_t:
        if texture_samples != min_samples:  # texture on its own, denser grid
            flat_t, counts_t = _grid_cells(boxes, texture_samples, ff.shape)[2:]
            z_t = z_p[flat_t] if fg else None
        else:
            flat_t, counts_t, z_t = flat, counts, z
        keep_t = _in_foreground(z_t, ref[:, None], o.mode, o.extent, o.n_bins) if fg else None
        texture = _grid_counts(cct_p[flat_t], N_CCT, keep_t)
        texture = _row_normalise(texture, None if fg else counts_t)
    return WindowHistograms(colour=colour, texture=texture, depth=depth,
                            depth_valid=depth_valid, n_samples=counts, boxes_xywh=boxes,
                            strides=strides)


def _grid_counts(bins: np.ndarray, n_bins: int, keep: np.ndarray | None) -> np.ndarray:
    """(N, M) per-sample bins in [0, n_bins] (n_bins: not counted) -> (N, n_bins) int64
    counts per row; ``keep`` (N, M) bool drops the samples where False."""
    n = bins.shape[0]
    if keep is not None:
        bins = np.where(keep, bins, n_bins)
    idx = bins + (np.arange(n, dtype=np.int64) * (n_bins + 1))[:, None]
    out = np.bincount(idx.ravel(), minlength=n * (n_bins + 1))
    return out.reshape(n, n_bins + 1)[:, :n_bins]


def _grid_depth_histograms(z: np.ndarray, lo: np.ndarray, o: _Options) -> np.ndarray:
    """(N, M) grid depths (NaN invalid or unused) and (N,) range starts -> (N, n_cols)
    normalised depth histograms (``hod_bin_index``; invalid depths not counted)."""
    b = hod_bin_index(z, lo[:, None], o.extent, o.n_bins)  # NaN: n_bins
    if o.beyond_bin:  # n_bins is the beyond column; invalid depths to the column after it
        b[~np.isfinite(z)] = o.n_bins + 1
    n_cols = o.n_bins + (1 if o.beyond_bin else 0)
    return _row_normalise(_grid_counts(b, n_cols, None))


def _strided_histograms(ff: FrameFeatures, boxes: np.ndarray, o: _Options, stride: int
                        ) -> WindowHistograms:
    """``window_histograms`` on every ``stride``-th pixel; boxes (N, 4) already clipped."""
    n, width = len(boxes), ff.shape[1]
    want_c, want_t = "colour" in o.features, "texture" in o.features
    want_d = "depth" in o.features
    fg = o.mode != "none" and (want_c or want_t)
    flat, counts = strided_samples(boxes, stride, width)
    win = np.repeat(np.arange(n, dtype=np.int64), counts)
    z = ff.depth_m.ravel()[flat] if fg or want_d else None
    need_floor = (fg and o.mode == "floor") or (want_d and o.region >= 1.0)
    zmin = _segment_floor(z, win, counts, o.quantile) if need_floor else None
    centre = None
    depth = depth_valid = None
    if want_d:
        if o.region < 1.0:  # the depth histogram from the central region's own samples
            dboxes = central_boxes(boxes, o.region)
            dflat, dcounts = strided_samples(dboxes, stride, width)
            dwin = np.repeat(np.arange(n, dtype=np.int64), dcounts)
            dz = ff.depth_m.ravel()[dflat]
            dmin = _segment_floor(dz, dwin, dcounts, o.quantile)
        else:
            dboxes, dflat, dwin, dz, dmin = boxes, flat, win, z, zmin
        if o.anchor == "centre":  # windows without a valid depth in their central third: floor
            c = _centre_depths(dz, dflat, dwin, dboxes, width, n).astype(np.float64)
            if dboxes is boxes:
                centre = c
            dmin = np.where(np.isfinite(c), c - 0.5 * o.extent, dmin)
        depth_valid = np.isfinite(dmin)
        dlo = np.where(depth_valid, dmin, 0.0)
        n_cols = o.n_bins + (1 if o.beyond_bin else 0)
        b = hod_bin_index(dz, dlo[np.minimum(dwin, max(n - 1, 0))], o.extent, o.n_bins)
        keep = np.isfinite(dz) if o.beyond_bin else np.isfinite(dz) & (b < o.n_bins)
        depth = np.bincount(np.where(keep, dwin * n_cols + b, n * n_cols),
                            minlength=(n + 1) * n_cols)
        depth = _row_normalise(depth[: n * n_cols].reshape(n, n_cols))
    win_c = win
    if fg:  # colour and texture of the samples in the depth range (or without depth)
        if o.mode == "floor":
            ref = np.where(np.isfinite(zmin), zmin, 0.0)
        else:
            ref = centre if centre is not None else \
                _centre_depths(z, flat, win, boxes, width, n)
        ref_s = ref[np.minimum(win, max(n - 1, 0))]
        win_c = np.where(~_in_foreground(z, ref_s, o.mode, o.extent, o.n_bins), n, win)
    totals = None if fg else counts
    colour = texture = None
    if want_c:
        colour = np.bincount(win_c * N_HS + ff.hs_bins.ravel()[flat], minlength=(n + 1) * N_HS)
        colour = _row_normalise(colour[: n * N_HS].reshape(n, N_HS), totals)
    if want_t:
        texture = np.bincount(win_c * N_CCT + ff.cct.ravel()[flat],
                              minlength=(n + 1) * N_CCT)
        texture = _row_normalise(texture[: n * N_CCT].reshape(n, N_CCT), totals)
    return WindowHistograms(colour=colour, texture=texture, depth=depth,
                            depth_valid=depth_valid, n_samples=counts, boxes_xywh=boxes,
                            strides=np.full(n, float(stride)))


def _row_normalise(counts: np.ndarray, totals: np.ndarray | None = None) -> np.ndarray:
    """(N, M) counts -> float32 rows summing to 1 (``totals`` (N,) the row sums if known);
    all-zero rows stay zero."""
    c = counts.astype(np.float32)
    total = c.sum(axis=1) if totals is None else totals
    inv = np.divide(1.0, total, out=np.zeros(len(c)), where=total > 0).astype(np.float32)
    c *= inv[:, None]
    return c
