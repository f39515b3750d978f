"""Batched window histograms against per-window features on the same pixels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pfmf.detector import cct
from pfmf.detector import features as F
from pfmf.detector.windows import depth as window_depth
from pfmf.detector.windows import histograms as W
from pfmf.detector.windows import sampling as WS

from pfmf.errors import InputError

H_IMG, W_IMG = 120, 160
EXTENT = 0.15


def _frame(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (H_IMG // 8, W_IMG // 8, 3), np.uint8)
    img = cv2.resize(img, (W_IMG, H_IMG), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img + rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8)
    depth = rng.uniform(0.6, 2.5, (H_IMG // 10, W_IMG // 10)).astype(np.float32)
    depth = cv2.resize(depth, (W_IMG, H_IMG), interpolation=cv2.INTER_NEAREST)
    depth += rng.normal(0, 0.01, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.05] = np.nan
    depth[:30, :30] = np.nan  # a hole larger than some windows
    return img, depth


def _boxes(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed + 100)
    xy = rng.integers(-20, W_IMG, (40, 2))
    wh = rng.integers(1, 70, (40, 2))
    fixed = np.array([[0, 0, 20, 20],       # inside the depth hole: no valid depth
                      [-30, -30, 10, 10],   # fully outside
                      [150, 110, 40, 40],   # overhanging the corner
                      [10, 10, 7, 50],      # thinner than the sampling grid
                      [40, 30, 60, 60]])    # a typical particle window
    return np.vstack([fixed, np.c_[xy, wh]])


def _brute(ff, box, rc, rc_t, *, foreground="none", anchor="floor"):
    """Per-window features with the one-image functions: colour and depth of the pixels at
    rows x columns rc = (ys, xs), texture of rc_t; a foreground mode keeps colour and
    texture pixels in the window's depth range ("floor") or near its centre depth."""
    sl, sl_t = np.ix_(*rc), np.ix_(*rc_t)
    z = ff.depth_m[sl]
    depth = F.hod_window(z, extent_m=EXTENT, n_bins=16) if z.size else np.zeros(17)
    if anchor == "centre":  # range from half the extent before the central third's median
        ys, xs = rc
        x0, y0, w, h = box
        cy = (3 * (ys - y0) >= h) & (3 * (ys - y0) < 2 * h)
        cx = (3 * (xs - x0) >= w) & (3 * (xs - x0) < 2 * w)
        zc = z[np.ix_(cy, cx)]
        zc = np.sort(zc[np.isfinite(zc)])
        if zc.size:  # else the floor, as without a centre
            c = F.hod_counts(z, float(zc[(zc.size - 1) // 2]) - EXTENT / 2, EXTENT, 16,
                             beyond_bin=True)
            depth = c / c.sum()
    hs, cc, zt = ff.hs_bins[sl].ravel(), ff.cct[sl_t].ravel(), ff.depth_m[sl_t].ravel()
    n = hs.size
    if foreground != "none" and np.isfinite(z).any():
        x0, y0, w, h = box
        if foreground == "floor":
            lo = F.depth_floor(z[np.isfinite(z)])
            keep = ~np.isfinite(z.ravel()) | (F.hod_bin_index(z.ravel(), lo, EXTENT, 16) < 16)
            keep_t = ~np.isfinite(zt) | (F.hod_bin_index(zt, lo, EXTENT, 16) < 16)
        else:
            ys, xs = rc
            cy = (3 * (ys - y0) >= h) & (3 * (ys - y0) < 2 * h)
            cx = (3 * (xs - x0) >= w) & (3 * (xs - x0) < 2 * w)
            zc = z[np.ix_(cy, cx)]
            zc = np.sort(zc[np.isfinite(zc)])
            ref = zc[(zc.size - 1) // 2] if zc.size else np.nan
            keep = ~np.isfinite(z.ravel()) | ~np.isfinite(ref) | (np.abs(z.ravel() - ref) <= EXTENT)
            keep_t = ~np.isfinite(zt) | ~np.isfinite(ref) | (np.abs(zt - ref) <= EXTENT)
        hs, cc = hs[keep], cc[keep_t]
    colour = np.bincount(hs, minlength=320) / max(hs.size, 1)
    texture = np.bincount(cc, minlength=834) / max(cc.size, 1)
    return colour, texture, depth, n, bool(np.isfinite(z).any())


def _grid_rc(box, samples):
    xs, ys, xo, yo = WS.grid_samples(box[None], int(np.ceil(np.sqrt(samples))))
    return ys[0][yo[0]], xs[0][xo[0]]


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("stride", [None, 1, 2, 3])
@pytest.mark.parametrize("foreground", window_depth.FOREGROUND_MODES)
@pytest.mark.parametrize("texture_samples", [400, 1024])
@pytest.mark.parametrize("anchor", W.DEPTH_ANCHORS)
def test_window_histograms_equal_brute_force_on_same_pixels(seed, stride, foreground,
                                                            texture_samples, anchor):
    img, depth = _frame(seed)
    ff = WS.precompute(img, depth, cct_radius=2.0, cct_threshold=5.0)
    boxes = _boxes(seed)
    wh = W.window_histograms(ff, boxes, depth_extent_m=EXTENT, n_depth_bins=16, stride=stride,
                             foreground=foreground, texture_samples=texture_samples,
                             depth_anchor=anchor)
    clipped = WS.clip_boxes(boxes, ff.shape)
    np.testing.assert_array_equal(wh.boxes_xywh, clipped)
    for i, (x, y, w, h) in enumerate(clipped):
        if stride is None:
            rc = _grid_rc(clipped[i], W.DEFAULT_MIN_SAMPLES)
            rc_t = _grid_rc(clipped[i], texture_samples)
            if w and h:
                assert np.unique(rc[0]).size == min(h, 20)  # distinct rows
                assert rc[0].max() < y + h and rc[1].max() < x + w
        else:
            rc = rc_t = (np.arange(y, y + h, stride), np.arange(x, x + w, stride))
        colour, texture, dep, n, valid = _brute(ff, (x, y, w, h), rc, rc_t,
                                                foreground=foreground, anchor=anchor)
        assert wh.n_samples[i] == n
        assert wh.depth_valid[i] == valid
        np.testing.assert_allclose(wh.colour[i], colour, atol=1e-6)
        np.testing.assert_allclose(wh.texture[i], texture, atol=1e-6)
        np.testing.assert_allclose(wh.depth[i], dep, atol=1e-6)
    for arr in (wh.colour, wh.texture, wh.depth):
        assert np.isfinite(arr).all()
        sums = arr.sum(axis=1)
        assert np.all((np.abs(sums - 1) < 1e-5) | (sums == 0))


def test_foreground_drops_the_background_behind_the_object():
    img = np.zeros((60, 80, 3), np.uint8)
    img[..., 2] = 200  # red wall
    img[20:40, 30:50] = (200, 0, 0)  # a blue object in front
    depth = np.full((60, 80), 2.0, np.float32)
    depth[20:40, 30:50] = 1.0
    ff = WS.precompute(img, depth)
    box = np.array([[20, 10, 40, 40]])
    plain = W.window_histograms(ff, box, depth_extent_m=0.2, stride=1)
    obj = F.hs_histogram(img[20:40, 30:50])
    assert F.bhattacharyya(plain.colour[0], obj) > 0.5
    for mode in ("floor", "centre", True):
        fg = W.window_histograms(ff, box, depth_extent_m=0.2, stride=1, foreground=mode)
        assert F.bhattacharyya(fg.colour[0], obj) < 1e-3
        np.testing.assert_allclose(fg.depth, plain.depth)


def test_automatic_grid_keeps_enough_pixels():
    img, depth = _frame(2)
    ff = WS.precompute(img, depth)
    boxes = np.array([[10, 10, 60, 60], [0, 0, 160, 120], [5, 5, 25, 30], [5, 5, 12, 9]])
    wh = W.window_histograms(ff, boxes, depth_extent_m=0.1)
    np.testing.assert_array_equal(wh.n_samples, [400, 400, 20 * 20, 12 * 9])
    counts_t = WS._grid_cells(WS.clip_boxes(boxes, ff.shape), 1024, ff.shape)[3]
    np.testing.assert_array_equal(counts_t, [32 * 32, 32 * 32, 25 * 30, 12 * 9])


def test_precompute_matches_the_feature_functions():
    img, depth = _frame(3)
    ff = WS.precompute(img, depth, cct_radius=1.5, cct_threshold=3.0)
    np.testing.assert_array_equal(ff.hs_bins, F.hs_bin_index(img))
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(ff.cct, cct.cct_codes(gray, radius=1.5, threshold=3.0))
    np.testing.assert_array_equal(np.isnan(ff.depth_m), np.isnan(depth))
    assert ff.shape == (H_IMG, W_IMG) and ff.hs_bins.dtype == np.int16
    assert ff.cct.dtype == np.int16 and ff.depth_m.dtype == np.float32


def test_without_beyond_bin_matches_hod_window():
    img, depth = _frame(4)
    ff = WS.precompute(img, depth)
    boxes = np.array([[30, 30, 50, 40], [90, 60, 33, 21]])
    wh = W.window_histograms(ff, boxes, depth_extent_m=EXTENT, n_depth_bins=8, stride=1,
                             beyond_bin=False, depth_anchor="floor")
    assert wh.depth.shape == (2, 8)
    for i, (x, y, w, h) in enumerate(boxes):
        ref = F.hod_window(depth[y : y + h, x : x + w], extent_m=EXTENT, n_bins=8,
                           beyond_bin=False)
        np.testing.assert_allclose(wh.depth[i], ref, atol=1e-6)


def test_distances_by_matrix_product_equal_one_pair_function():
    img, depth = _frame(5)
    ff = WS.precompute(img, depth)
    rng = np.random.default_rng(0)
    boxes = np.c_[rng.integers(0, 100, (30, 2)), rng.integers(20, 60, (30, 2))]
    wh = W.window_histograms(ff, boxes, depth_extent_m=EXTENT)
    refs = wh.texture[:6].astype(np.float64)
    D = F.bhattacharyya_matrix(wh.texture, refs)
    ref = np.array([[F.bhattacharyya(a, b) for b in refs] for a in wh.texture])
    np.testing.assert_allclose(D, ref, atol=2e-3)
    np.testing.assert_allclose(np.diag(D[:6]), 0, atol=2e-3)


def test_empty_and_degenerate_windows_are_zero_not_nan():
    img = np.zeros((40, 50, 3), np.uint8)
    depth = np.full((40, 50), np.nan, np.float32)
    ff = WS.precompute(img, depth)
    wh = W.window_histograms(ff, np.array([[0, 0, 10, 10], [60, 60, 5, 5], [3, 3, 0, 4]]),
                             depth_extent_m=0.1)
    assert wh.colour[0, 0] == 1 and wh.texture[0, 0] == 1  # black: bin 0, class 0
    assert not wh.depth.any() and not wh.depth_valid.any()
    assert not wh.colour[1:].any() and list(wh.n_samples) == [100, 0, 0]
    none = W.window_histograms(ff, np.zeros((0, 4), np.int64), depth_extent_m=0.1)
    assert none.colour.shape == (0, 320) and none.depth.shape == (0, F.DEFAULT_N_DEPTH_BINS + 1)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(boxes_xywh=np.zeros((3, 3))),
        dict(boxes_xywh=np.array([[0, 0, np.nan, 4]])),
        dict(boxes_xywh=np.zeros((1, 4)), stride=0),
        dict(boxes_xywh=np.zeros((1, 4)), depth_extent_m=0.0),
        dict(boxes_xywh=np.zeros((1, 4)), n_depth_bins=0),
        dict(boxes_xywh=np.zeros((1, 4)), foreground="middle"),
    ],
)
def test_bad_window_arguments_raise_input_error(kwargs):
    img, depth = _frame(0)
    ff = WS.precompute(img, depth)
    kw = dict(depth_extent_m=0.1) | kwargs
    with pytest.raises(InputError):
        W.window_histograms(ff, **kw)


def test_precompute_rejects_mismatched_or_wrong_inputs():
    img, depth = _frame(0)
    with pytest.raises(InputError):
        WS.precompute(img, depth[:, :-1])
    with pytest.raises(InputError):
        WS.precompute(img.astype(np.float32), depth)
    with pytest.raises(InputError):
        WS.precompute(img, np.zeros(depth.shape, np.uint16))
