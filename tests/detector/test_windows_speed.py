"""The fast window histograms give bit-identical results to the straightforward code.

``_old_window_histograms`` below is the per-window-set code as it was before the grid path
was made faster (whole-row sorts for the floor and the centre depth, every feature always
built, unused grid cells masked by a dump window); the helpers that did not change
(``windows._segment_floor``, ``_in_foreground``, ``_row_normalise``, the strided
``_centre_depths``) are called, not copied. The fast ``window_histograms`` must give
the same arrays, bit for bit and dtype for dtype, for every option, and ``features`` must
only leave histograms out, never change the others. A per-window brute force checks the
centre depth (lower median of the central third) on its own.
"""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from pfmf.detector import cct
from pfmf.detector import features as F
from pfmf.detector import likelihood as lk
from pfmf.detector.windows import depth as window_depth
from pfmf.detector.windows import histograms as W
from pfmf.detector.windows import sampling as WS

from pfmf.errors import InputError

H_IMG, W_IMG = 90, 130
FEATURE_SETS = [None] + [tuple(c) for r in (1, 2, 3)
                         for c in itertools.combinations(W.WINDOW_FEATURES, r)]
FOREGROUNDS = [False, True, "none", "floor", "centre"]


# --------------------------------------------------------------------- the reference code
def _old_grid(ff, boxes, samples, *, with_depth=True):
    n, width = len(boxes), ff.shape[1]
    grid = math.ceil(math.sqrt(samples))
    xs, ys, xs_ok, ys_ok = WS.grid_samples(boxes, grid)
    flat = (ys[:, :, None] * width + xs[:, None, :]).reshape(n, grid * grid)
    win = np.broadcast_to(np.arange(n)[:, None], flat.shape)
    z = ff.depth_m.ravel()[flat] if with_depth else None
    if not (xs_ok.all() and ys_ok.all()):
        ok = (ys_ok[:, :, None] & xs_ok[:, None, :]).reshape(n, grid * grid)
        win = np.where(ok, win, n)
        if with_depth:
            z = np.where(ok, z, np.float32(np.nan))
    counts = (xs_ok.sum(axis=1) * ys_ok.sum(axis=1)).astype(np.int64)
    return flat, win, counts, z


def _old_grid_floor(z, q):
    if z.shape[0] == 0:
        return np.zeros(0)
    zs = np.sort(z, axis=1)
    n_valid = np.count_nonzero(np.isfinite(z), axis=1)
    k = np.minimum(F.floor_index(n_valid, q), z.shape[1] - 1)
    zmin = np.take_along_axis(zs, k[:, None], axis=1)[:, 0]
    return np.where(n_valid > 0, zmin, np.inf)


def _old_centre_depths(z, flat, win, boxes, width, n):
    if z.ndim == 1:  # strided samples: that code is unchanged (windows._centre_depths)
        return window_depth._centre_depths(z, flat, win, boxes, width, n)
    x, y = flat % width, flat // width
    b = boxes[:, None, :]
    dx, dy = x - b[..., 0], y - b[..., 1]
    central = ((3 * dx >= b[..., 2]) & (3 * dx < 2 * b[..., 2]) & (3 * dy >= b[..., 3])
               & (3 * dy < 2 * b[..., 3]) & np.isfinite(z) & (win < n))
    out = np.full(n, np.nan)
    if n:
        zs = np.sort(np.where(central, z, np.nan), axis=1)
        nv = central.sum(axis=1)
        mid = np.take_along_axis(zs, np.maximum((nv - 1) // 2, 0)[:, None], axis=1)[:, 0]
        out = np.where(nv > 0, mid, np.nan)
    return out




def _old_window_histograms(ff, boxes_xywh, *, depth_extent_m, n_depth_bins=8, stride=None,
                           min_samples=400, beyond_bin=True, floor_quantile=0.02,
                           foreground=False, texture_samples=400, depth_region=None,
                           depth_anchor=None):
    n_cols = n_depth_bins + (1 if beyond_bin else 0)
    boxes = WS.clip_boxes(boxes_xywh, ff.shape)
    n, width = len(boxes), ff.shape[1]
    if stride is None:
        flat, win, counts, z = _old_grid(ff, boxes, min_samples)
        zmin = _old_grid_floor(z, floor_quantile)
        strides = np.maximum(boxes[:, 2:].max(axis=1) / math.ceil(math.sqrt(min_samples)), 1.0)
    else:
        flat, counts = WS.strided_samples(boxes, stride, width)
        win = np.repeat(np.arange(n, dtype=np.int64), counts)
        z = ff.depth_m.ravel()[flat]
        zmin = window_depth._segment_floor(z, win, counts, floor_quantile)
        strides = np.full(n, float(stride))
    region = W.DEFAULT_DEPTH_REGION if depth_region is None else depth_region
    if region < 1.0:
        dboxes = WS.central_boxes(boxes, region)
        if stride is None:
            dflat, dwin, _, dz = _old_grid(ff, dboxes, min_samples)
            dmin = _old_grid_floor(dz, floor_quantile)
        else:
            dflat, dcounts = WS.strided_samples(dboxes, stride, width)
            dwin = np.repeat(np.arange(n, dtype=np.int64), dcounts)
            dz = ff.depth_m.ravel()[dflat]
            dmin = window_depth._segment_floor(dz, dwin, dcounts, floor_quantile)
    else:
        dboxes, dflat, dwin, dz, dmin = boxes, flat, win, z, zmin
    anchor = W.DEFAULT_DEPTH_ANCHOR if depth_anchor is None else depth_anchor
    if anchor == "centre":
        c = _old_centre_depths(dz, dflat, dwin, dboxes, width, n).astype(np.float64)
        dmin = np.where(np.isfinite(c), c - 0.5 * depth_extent_m, dmin)
    depth_valid = np.isfinite(dmin)
    zlo = np.where(np.isfinite(zmin), zmin, 0.0)
    dlo = np.where(depth_valid, dmin, 0.0)
    dlo_s = dlo[:, None] if stride is None else dlo[np.minimum(dwin, max(n - 1, 0))]
    b = F.hod_bin_index(dz, dlo_s, depth_extent_m, n_depth_bins)
    keep = np.isfinite(dz) if beyond_bin else np.isfinite(dz) & (b < n_depth_bins)
    depth = np.bincount(
        np.where(keep, dwin * n_cols + b, n * n_cols).ravel(), minlength=(n + 1) * n_cols
    )
    mode = window_depth.foreground_mode(foreground)
    totals = None if mode != "none" else counts
    if mode != "none":
        ref = zlo if mode == "floor" else _old_centre_depths(z, flat, win, boxes, width, n)
        ref_s = ref[:, None] if stride is None else ref[np.minimum(win, max(n - 1, 0))]
        keep_c = window_depth._in_foreground(z, ref_s, mode, depth_extent_m, n_depth_bins)
        win_c = np.where(~keep_c, n, win)
    else:
        win_c = win
    win_c = win_c.ravel()
    colour = np.bincount(win_c * F.N_HS + ff.hs_bins.ravel()[flat.ravel()],
                         minlength=(n + 1) * F.N_HS)
    if stride is None and texture_samples != min_samples:
        flat_t, win_t, counts_t, z_t = _old_grid(ff, boxes, texture_samples,
                                                 with_depth=mode != "none")
        totals_t = None if mode != "none" else counts_t
        if mode != "none":
            keep_t = window_depth._in_foreground(z_t, ref[:, None], mode, depth_extent_m,
                                                 n_depth_bins)
            win_t = np.where(keep_t, win_t, n)
        flat_t, win_t = flat_t.ravel(), win_t.ravel()
    else:
        flat_t, win_t, totals_t = flat.ravel(), win_c, totals
    texture = np.bincount(win_t * cct.N_CCT + ff.cct.ravel()[flat_t], minlength=(n + 1) * cct.N_CCT)
    return SimpleNamespace(
        colour=W._row_normalise(colour[: n * F.N_HS].reshape(n, F.N_HS), totals),
        texture=W._row_normalise(texture[: n * cct.N_CCT].reshape(n, cct.N_CCT), totals_t),
        depth=W._row_normalise(depth[: n * n_cols].reshape(n, n_cols)),
        depth_valid=depth_valid, n_samples=counts, boxes_xywh=boxes, strides=strides)


# --------------------------------------------------------------------------- test inputs
def _frame(seed: int) -> WS.FrameFeatures:
    """A textured frame with depth steps, scattered and large holes, and a few +inf."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (H_IMG // 6, W_IMG // 6, 3), np.uint8)
    img = cv2.resize(img, (W_IMG, H_IMG), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img + rng.normal(0, 10, img.shape), 0, 255).astype(np.uint8)
    depth = rng.uniform(0.5, 2.5, (H_IMG // 9, W_IMG // 9)).astype(np.float32)
    depth = cv2.resize(depth, (W_IMG, H_IMG), interpolation=cv2.INTER_NEAREST)
    depth += rng.normal(0, 0.02, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.08] = np.nan
    depth[rng.random(depth.shape) < 0.002] = np.inf
    depth[:25, :35] = np.nan  # larger than some windows: no valid depth there
    depth[60:, 100:] = np.round(depth[60:, 100:], 1)  # ties between samples
    return WS.precompute(img, depth, cct_radius=2.0, cct_threshold=4.0)


def _boxes(seed: int) -> np.ndarray:
    """Random boxes, tiny ones (sides 0 to 3), boxes over the borders and in the hole."""
    rng = np.random.default_rng(seed + 50)
    xy = rng.integers(-25, W_IMG + 5, (60, 2))
    wh = rng.integers(1, 90, (60, 2))
    tiny = np.c_[rng.integers(0, W_IMG, (12, 1)), rng.integers(0, H_IMG, (12, 1)),
                 rng.integers(0, 4, (12, 2))]
    fixed = np.array([[0, 0, 20, 20],                   # in the hole: no valid depth
                      [2, 2, 30, 20],                   # central third in the hole
                      [-40, -40, 10, 10],               # fully outside
                      [W_IMG - 10, H_IMG - 10, 40, 40],  # over the corner
                      [-15, 30, 40, 30],                # over the left border
                      [0, 0, W_IMG, H_IMG],             # the whole image
                      [-5, -5, W_IMG + 10, H_IMG + 10],  # larger than the image
                      [50, 40, 19, 21], [50, 40, 20, 20], [50, 40, 21, 19],  # about G
                      [40, 30, 1, 1], [40, 30, 2, 5], [40, 30, 3, 3], [40, 30, 0, 8]])
    return np.vstack([fixed, tiny, np.c_[xy, wh]])


def _assert_identical(new, old, name):
    assert new.dtype == old.dtype, (name, new.dtype, old.dtype)
    assert new.shape == old.shape, (name, new.shape, old.shape)
    np.testing.assert_array_equal(new, old, err_msg=name, strict=True)


def _assert_same_result(new, old, features):
    wanted = W.WINDOW_FEATURES if features is None else features
    for f in ("n_samples", "boxes_xywh", "strides"):
        _assert_identical(getattr(new, f), getattr(old, f), f)
    for f in W.WINDOW_FEATURES:
        if f in wanted:
            _assert_identical(getattr(new, f), getattr(old, f), f)
        else:
            assert getattr(new, f) is None, f
    if "depth" in wanted:
        _assert_identical(new.depth_valid, old.depth_valid, "depth_valid")
    else:
        assert new.depth_valid is None


# --------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("stride", [None, 1, 3])
@pytest.mark.parametrize("foreground", FOREGROUNDS)
@pytest.mark.parametrize("anchor", [None, *W.DEPTH_ANCHORS])
def test_fast_histograms_are_bit_identical_to_the_old_code(seed, stride, foreground, anchor):
    ff = _frame(seed)
    boxes = _boxes(seed)
    textures = (400, 1024) if stride is None else (400,)
    for region, texture_samples, beyond in itertools.product((None, 0.6), textures,
                                                             (True, False)):
        kw = dict(depth_extent_m=0.15, n_depth_bins=8, stride=stride, beyond_bin=beyond,
                  foreground=foreground, texture_samples=texture_samples,
                  depth_region=region, depth_anchor=anchor)
        old = _old_window_histograms(ff, boxes, **kw)
        for features in FEATURE_SETS:
            new = W.window_histograms(ff, boxes, features=features, **kw)
            _assert_same_result(new, old, features)


@pytest.mark.parametrize("min_samples", [1, 9, 100, 401])
@pytest.mark.parametrize("foreground", ["none", "floor", "centre"])
def test_other_grid_sizes_quantiles_and_bin_counts(min_samples, foreground):
    ff = _frame(2)
    boxes = _boxes(2)
    for q, n_bins, extent in ((0.0, 1, 0.05), (0.3, 16, 0.4), (0.02, 8, np.float32(0.15))):
        kw = dict(depth_extent_m=extent, n_depth_bins=n_bins, min_samples=min_samples,
                  texture_samples=4 * min_samples, floor_quantile=q, foreground=foreground)
        old = _old_window_histograms(ff, boxes, **kw)
        for features in FEATURE_SETS:
            _assert_same_result(W.window_histograms(ff, boxes, features=features, **kw), old,
                                features)


@pytest.mark.parametrize("stride", [None, 2])
def test_no_boxes_and_a_frame_without_depth(stride):
    ff = _frame(3)
    for boxes in (np.zeros((0, 4), np.int64), np.array([[0, 0, 0, 0]])):
        old = _old_window_histograms(ff, boxes, depth_extent_m=0.1, stride=stride,
                                     foreground="centre")
        for features in FEATURE_SETS:
            new = W.window_histograms(ff, boxes, depth_extent_m=0.1, stride=stride,
                                      foreground="centre", features=features)
            _assert_same_result(new, old, features)
    img = cv2.cvtColor(np.zeros((H_IMG, W_IMG), np.uint8), cv2.COLOR_GRAY2BGR)
    dry = WS.precompute(img, np.full((H_IMG, W_IMG), np.nan, np.float32))
    for mode, anchor in itertools.product(FOREGROUNDS, W.DEPTH_ANCHORS):
        kw = dict(depth_extent_m=0.1, stride=stride, foreground=mode, depth_anchor=anchor)
        old = _old_window_histograms(dry, _boxes(3), **kw)
        _assert_same_result(W.window_histograms(dry, _boxes(3), **kw), old, None)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("region", [1.0, 0.5])
def test_grid_centre_depth_is_the_lower_median_of_the_central_third(seed, region):
    ff = _frame(seed)
    boxes = WS.central_boxes(WS.clip_boxes(_boxes(seed), ff.shape), region)
    xs, ys, _, _ = WS._grid_cells(boxes, 400, ff.shape)
    got = window_depth._grid_centre_depths(ff.padded[2], xs, ys, boxes, ff.shape)
    for i, (x0, y0, w, h) in enumerate(boxes):  # brute force over the window's grid pixels
        gx, gy = WS.grid_samples(boxes[i : i + 1], 20)[:2]
        cols = [x for x in gx[0, : min(w, 20)] if w <= 3 * (x - x0) < 2 * w]
        rows = [y for y in gy[0, : min(h, 20)] if h <= 3 * (y - y0) < 2 * h]
        z = sorted(float(ff.depth_m[y, x]) for y in rows for x in cols
                   if np.isfinite(ff.depth_m[y, x]))
        if z:
            assert got[i] == z[(len(z) - 1) // 2], i
        else:
            assert np.isnan(got[i]), i


def test_padded_features_hold_the_image_and_sentinels():
    ff = _frame(0)
    hs, cc, z = (a.reshape(H_IMG + 1, W_IMG + 1) for a in ff.padded)
    np.testing.assert_array_equal(hs[:H_IMG, :W_IMG], ff.hs_bins)
    np.testing.assert_array_equal(cc[:H_IMG, :W_IMG], ff.cct)
    np.testing.assert_array_equal(z[:H_IMG, :W_IMG], ff.depth_m)
    assert (hs[H_IMG] == F.N_HS).all() and (hs[:, W_IMG] == F.N_HS).all()
    assert (cc[H_IMG] == cct.N_CCT).all() and (cc[:, W_IMG] == cct.N_CCT).all()
    assert np.isnan(z[H_IMG]).all() and np.isnan(z[:, W_IMG]).all()
    assert ff.padded is ff.padded  # made once per frame


@pytest.mark.parametrize("features", ["colour", ("colour", "shape"), ("depth", None)])
def test_bad_features_raise_input_error_naming_the_valid_ones(features):
    with pytest.raises(InputError, match="colour, texture, depth"):
        W.window_histograms(_frame(0), _boxes(0), depth_extent_m=0.1, features=features)


# ------------------------------------------------------------------ the likelihood's use
def _old_best_distances(ff, model, refs, boxes, half_boxes, scale, features):
    """``likelihood._best_distances`` as it was: every histogram built, square roots per
    scale."""
    kw = dict(depth_extent_m=float(model.depth_extent_m), n_depth_bins=int(model.n_depth_bins),
              floor_quantile=float(model.depth_floor_quantile),
              depth_anchor=model.depth_anchor, depth_region=model.depth_region,
              foreground=model.foreground_mode if model.query_foreground else False)
    n = boxes.shape[0]
    both = _old_window_histograms(ff, np.concatenate([boxes, half_boxes]), **kw)
    out = {f: np.ones(n) for f in features}
    for s in np.unique(scale):
        sel = np.flatnonzero(scale == s)
        for f in features:
            a = np.sqrt(getattr(both, f)[:n][sel])
            d = F.bhattacharyya_from_sqrt(a, refs.whole[f][s]).min(axis=1)
            if refs.parts[f].shape[1] > 0:
                ap = np.sqrt(getattr(both, f)[n:][sel])
                d = np.minimum(d, F.bhattacharyya_from_sqrt(ap, refs.parts[f][s]).min(axis=1))
            out[f][sel] = d
    return out


@pytest.mark.parametrize("foreground", [False, "floor", "centre"])
@pytest.mark.parametrize("features", [("colour",), ("texture", "depth"),
                                      ("colour", "texture", "depth")])
def test_best_distances_equal_the_old_code_for_the_enabled_features(foreground, features):
    ff = _frame(4)
    rng = np.random.default_rng(7)
    n, n_scales, n_views, n_parts = 150, 3, 4, 5
    xy = rng.uniform(0, [W_IMG, H_IMG], (n, 2))
    wh = rng.uniform(4, 60, (n, 2))
    boxes = lk.boxes_at(xy, wh, width=W_IMG, height=H_IMG)
    half = lk.boxes_at(xy, wh / 2, width=W_IMG, height=H_IMG)
    scale = rng.integers(0, n_scales, n)
    sizes = {"colour": F.N_HS, "texture": cct.N_CCT, "depth": 9}
    hists = {}
    for f, m in sizes.items():  # references: normalised random histograms (V, S, P, M)
        h = rng.random((n_views, n_scales, n_parts, m)) ** 4
        hists[f] = (h / h.sum(axis=-1, keepdims=True)).astype(np.float32)
    model = SimpleNamespace(depth_extent_m=0.2, n_depth_bins=8, depth_floor_quantile=0.02,
                            depth_anchor="centre", depth_region=1.0,
                            foreground_mode=foreground or "floor",
                            query_foreground=bool(foreground), scales_px=[80.0, 40.0, 20.0],
                            **hists)
    refs = lk.references(model, features)
    new, _ = lk._best_distances(ff, model, refs, boxes, half, scale, features)
    old = _old_best_distances(ff, model, refs, boxes, half, scale, features)
    assert set(new) == set(features)
    for f in features:
        _assert_identical(new[f], old[f], f)
