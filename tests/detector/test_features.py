"""Feature functions against independent references (OpenCV, brute force, invariances)."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest
from pfmf.detector import cct
from pfmf.detector import features as F

from pfmf.errors import InputError

SEEDS = [0, 1, 2]
RADII = [1.0, 1.5, 2.0, 3.0]
THRESHOLDS = [0.0, 3.0, 10.0]


def _image(seed: int, shape=(48, 64)) -> np.ndarray:
    """A smooth-plus-noise BGR image: texture at several scales, flat patches too."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (shape[0] // 4, shape[1] // 4, 3), np.uint8)
    img = cv2.resize(img, shape[::-1], interpolation=cv2.INTER_LINEAR)
    img = np.clip(img + rng.normal(0, 6, img.shape), 0, 255).astype(np.uint8)
    img[:8, :8] = 77  # a flat patch
    return img


# ----------------------------------------------------------------------------- colour
def test_hs_bins_match_calchist_for_every_hue_and_saturation():
    h, s = np.meshgrid(np.arange(180), np.arange(256), indexing="ij")
    hsv = np.stack([h, s, np.full_like(h, 200)], axis=-1).astype(np.uint8)
    ref = cv2.calcHist([hsv], [0, 1], None, [32, 10], [0, 180, 0, 256]).ravel()
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    back = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)  # what hs_bin_index will see
    ref_back = cv2.calcHist([back], [0, 1], None, [32, 10], [0, 180, 0, 256]).ravel()
    got = np.bincount(F.hs_bin_index(bgr).ravel(), minlength=F.N_HS)
    np.testing.assert_array_equal(got, ref_back)
    assert ref.sum() == got.sum()


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("masked", [False, True])
def test_hs_histogram_equals_normalised_calchist(seed, masked):
    img = _image(seed)
    mask = None
    if masked:
        mask = np.random.default_rng(seed + 10).random(img.shape[:2]) < 0.3
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    m8 = None if mask is None else mask.astype(np.uint8)
    ref = cv2.calcHist([hsv], [0, 1], m8, [32, 10], [0, 180, 0, 256]).ravel().astype(np.float64)
    ref /= ref.sum()
    got = F.hs_histogram(img, mask)
    assert got.shape == (320,) and got.dtype == np.float64
    np.testing.assert_allclose(got, ref, atol=1e-12)


def test_hs_bin_layout_is_h_major():
    bgr = cv2.cvtColor(np.array([[[90, 128, 255]]], np.uint8), cv2.COLOR_HSV2BGR)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[0, 0]
    assert F.hs_bin_index(bgr)[0, 0] == (int(hsv[0]) * 32 // 180) * 10 + int(hsv[1]) * 10 // 256


# ----------------------------------------------------------------------------- texture
def test_class_table_has_834_classes_covering_all_codes():
    table = cct.cct_class_table()
    assert table.shape == (6561,) and table.dtype == np.int16
    assert set(np.unique(table).tolist()) == set(range(834))
    # brute force with digit strings: a class is the set of cyclic rotations of a code
    def digits(c):
        return tuple((c // 3**p) % 3 for p in range(8))

    def code(d):
        return sum(v * 3**p for p, v in enumerate(d))

    smallest = {}
    for c in range(6561):
        d = digits(c)
        smallest[c] = min(code(d[k:] + d[:k]) for k in range(8))
    reps = sorted(set(smallest.values()))
    assert len(reps) == 834
    expected = np.array([reps.index(smallest[c]) for c in range(6561)])
    np.testing.assert_array_equal(table, expected)


def _brute_cct(gray: np.ndarray, radius: float, threshold: float, weights,
               relative: float = 0.0) -> np.ndarray:
    """Per-pixel loop: bilinear neighbours (weights 'exact' or the quantised taps); the
    threshold plus ``relative`` times the mean of the (2 ceil(R) + 1)^2 box (replicated)."""
    g = gray.astype(np.float64)
    H, W = g.shape
    out = np.zeros((H, W), np.int64)
    offs = cct.cct_offsets(radius)
    half = int(np.ceil(radius))
    for y, x in itertools.product(range(H), range(W)):
        code = 0
        rows = np.clip(np.arange(y - half, y + half + 1), 0, H - 1)
        cols = np.clip(np.arange(x - half, x + half + 1), 0, W - 1)
        t = threshold + relative * g[np.ix_(rows, cols)].mean()
        for p, (dx, dy) in enumerate(offs):
            if weights == "exact":
                x0, y0 = np.floor(x + dx), np.floor(y + dy)
                fx, fy = x + dx - x0, y + dy - y0
                taps = [(x0, y0, (1 - fx) * (1 - fy)), (x0 + 1, y0, fx * (1 - fy)),
                        (x0, y0 + 1, (1 - fx) * fy), (x0 + 1, y0 + 1, fx * fy)]
            else:
                taps = [(x + ix, y + iy, w) for ix, iy, w in cct._bilinear_taps(dx, dy)]
            d = sum(w * (g[int(np.clip(ty, 0, H - 1)), int(np.clip(tx, 0, W - 1))] - g[y, x])
                    for tx, ty, w in taps)
            code += (1 if d < -t else 2 if d > t else 0) * 3**p
        out[y, x] = code
    return out


@pytest.mark.parametrize("radius", RADII)
@pytest.mark.parametrize("threshold", [0.0, 5.0])
@pytest.mark.parametrize("relative", [0.0, 0.02])
def test_cct_raw_codes_equal_a_per_pixel_loop(radius, threshold, relative):
    gray = cv2.cvtColor(_image(3, (20, 24)), cv2.COLOR_BGR2GRAY)
    got = cct.cct_raw_codes(gray, radius=radius, threshold=threshold, relative=relative)
    brute = _brute_cct(gray, radius, threshold, "quantised", relative)
    if relative == 0:
        np.testing.assert_array_equal(got, brute)
    else:  # float32 box mean against float64: a digit may flip where |d| is at T
        assert (got == brute).mean() > 0.99
    exact = _brute_cct(gray, radius, threshold, "exact", relative)
    # the 1/256 weight rounding moves a digit only where |d| is within ~1 grey level of T
    assert (got == exact).mean() > 0.9


def _gauss_blur_reference(g: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian (taps to 4 sigma, normalised), replicated borders, in numpy."""
    half = int(np.ceil(4 * sigma))
    taps = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    taps /= taps.sum()
    out = g.astype(np.float64)
    for axis in (0, 1):
        idx = np.clip(np.arange(out.shape[axis])[:, None] + np.arange(-half, half + 1)[None],
                      0, out.shape[axis] - 1)
        out = (np.take(out, idx, axis=axis) * (taps if axis == 1 else taps[:, None])
               ).sum(axis=axis + 1)
    return out


@pytest.mark.parametrize("sigma", [0.8, 1.5, 2.5])
@pytest.mark.parametrize("relative", [0.0, 0.02])
def test_smoothed_cct_equals_a_per_pixel_loop_on_a_numpy_blur(sigma, relative):
    gray = cv2.cvtColor(_image(5, (20, 24)), cv2.COLOR_BGR2GRAY)
    got = cct.cct_raw_codes(gray, radius=2.0, threshold=1.0, relative=relative, smooth=sigma)
    brute = _brute_cct(_gauss_blur_reference(gray, sigma), 2.0, 1.0, "quantised", relative)
    # float32 OpenCV blur against float64: a digit may flip where |d| is at T
    assert (got == brute).mean() > 0.97
    assert not np.array_equal(got, cct.cct_raw_codes(gray, radius=2.0, threshold=1.0,
                                                     relative=relative))


@pytest.mark.parametrize("seed", SEEDS)
def test_smoothing_keeps_texture_through_a_dark_noisy_exposure(seed):
    # the same scene at 5 % of the light, gain back x20 with shot-like noise and 8-bit
    # quantisation: unsmoothed codes follow the noise, smoothed ones the texture
    rng = np.random.default_rng(seed)
    gray = cv2.cvtColor(_image(seed, (96, 128)), cv2.COLOR_BGR2GRAY).astype(np.float64)
    gray = cv2.GaussianBlur(gray, (0, 0), 1.0)
    dark = np.clip(np.rint(gray * 0.05 + rng.normal(0, 0.6, gray.shape)), 0, 255)
    dark = np.clip(dark * 20, 0, 255).astype(np.uint8)
    bright = np.clip(np.rint(gray), 0, 255).astype(np.uint8)

    def dist(smooth):
        kw = dict(radius=2.0, threshold=0.0, relative=0.015, smooth=smooth)
        return F.bhattacharyya(cct.cct_histogram(bright, **kw), cct.cct_histogram(dark, **kw))

    raw, smooth = dist(0.0), dist(cct.DEFAULT_CCT_SMOOTH)
    assert smooth < raw - 0.1, (raw, smooth)


def test_cct_smoothing_out_of_range_is_refused():
    gray = np.zeros((8, 8), np.uint8)
    for bad in (-1.0, float("nan"), 9.0, "x"):
        with pytest.raises(InputError, match="smoothing"):
            cct.cct_raw_codes(gray, smooth=bad)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("radius", RADII)
@pytest.mark.parametrize("threshold", THRESHOLDS)
def test_cct_histogram_invariant_under_rot90(seed, radius, threshold):
    gray = cv2.cvtColor(_image(seed), cv2.COLOR_BGR2GRAY)
    ref = cct.cct_histogram(gray, radius=radius, threshold=threshold)
    cls = cct.cct_codes(gray, radius=radius, threshold=threshold)
    for k in (1, 2, 3):
        rot = np.ascontiguousarray(np.rot90(gray, k))
        np.testing.assert_array_equal(cct.cct_histogram(rot, radius=radius, threshold=threshold),
                                      ref)
        # per pixel too: the class of a pixel moves with it
        np.testing.assert_array_equal(cct.cct_codes(rot, radius=radius, threshold=threshold),
                                      np.rot90(cls, k))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("offset", [-40, 1, 55])
def test_cct_histogram_invariant_under_added_constant(seed, offset):
    gray = cv2.cvtColor(_image(seed), cv2.COLOR_BGR2GRAY)
    gray = (gray.astype(np.int64) * 150 // 255 + 50).astype(np.uint8)  # room for the offset
    brighter = (gray.astype(np.int64) + offset).astype(np.uint8)
    for r, t in [(1.0, 0.0), (2.0, 6.0), (3.0, 10.0)]:  # the absolute threshold alone
        np.testing.assert_array_equal(
            cct.cct_histogram(brighter, radius=r, threshold=t, relative=0.0),
            cct.cct_histogram(gray, radius=r, threshold=t, relative=0.0))


@pytest.mark.parametrize("seed", SEEDS)
def test_relative_cct_threshold_follows_dimming(seed):
    # a threshold relative to the local mean alone: doubling every intensity doubles d and
    # T exactly (float32 sums of 8-bit values), so the codes stay the same
    gray = (cv2.cvtColor(_image(seed), cv2.COLOR_BGR2GRAY) // 2).astype(np.uint8)
    bright = (gray.astype(np.int64) * 2).astype(np.uint8)
    for r in (1.0, 2.0, 3.0):
        np.testing.assert_array_equal(
            cct.cct_raw_codes(bright, radius=r, threshold=0.0, relative=0.02),
            cct.cct_raw_codes(gray, radius=r, threshold=0.0, relative=0.02))
    # an absolute threshold does not survive it
    assert not np.array_equal(cct.cct_raw_codes(bright, radius=2.0, threshold=3.0, relative=0.0),
                              cct.cct_raw_codes(gray, radius=2.0, threshold=3.0, relative=0.0))


def test_cct_flat_and_black_images_are_class_zero():
    for img in (np.zeros((10, 12), np.uint8), np.full((10, 12), 200, np.uint8)):
        for t in (0.0, 4.0):
            h = cct.cct_histogram(img, radius=1.5, threshold=t)
            assert h[0] == 1.0 and h.sum() == 1.0


def test_cct_masked_histogram_counts_masked_pixels_of_full_image_codes():
    gray = cv2.cvtColor(_image(5), cv2.COLOR_BGR2GRAY)
    mask = np.zeros(gray.shape, bool)
    mask[10:30, 5:40] = True
    cls = cct.cct_codes(gray, radius=2.0, threshold=4.0)
    ref = np.bincount(cls[10:30, 5:40].ravel(), minlength=834) / mask.sum()
    np.testing.assert_allclose(cct.cct_histogram(gray, mask, radius=2.0, threshold=4.0), ref)


# ----------------------------------------------------------------------------- depth
def _object_depth(z0: float, shape=(40, 50)) -> tuple[np.ndarray, np.ndarray]:
    """A dome on a wall, depths in whole 1/1024 m (exact in float32 under +0.25 m)."""
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    r2 = ((xx - 25) / 18.0) ** 2 + ((yy - 20) / 15.0) ** 2
    mask = r2 < 1
    z = np.where(mask, z0 - 0.08 * np.sqrt(np.clip(1 - r2, 0, 1)), z0 + 0.7)
    z = np.round(z * 1024) / 1024
    z[3, 4] = np.nan
    return z.astype(np.float32), mask


@pytest.mark.parametrize("shift", [0.25, 0.5, 1.0, 2.25])
def test_hod_unchanged_by_moving_along_optical_axis(shift):
    z, mask = _object_depth(0.75)
    zs = z + np.float32(shift)
    lo, hi = float(np.nanmin(z[mask])), float(np.nanmax(z[mask]))
    np.testing.assert_array_equal(
        F.hod(zs, mask, z_min=lo + shift, z_max=hi + shift, n_bins=12),
        F.hod(z, mask, z_min=lo, z_max=hi, n_bins=12),
    )
    np.testing.assert_array_equal(F.hod_window(zs, extent_m=0.1, n_bins=16),
                                  F.hod_window(z, extent_m=0.1, n_bins=16))
    z_bar, k = F.depth_range(z, mask)
    zb2, k2 = F.depth_range(zs, mask)
    assert zb2 == pytest.approx(z_bar + shift) and k2 == pytest.approx(k, abs=1e-6)


def test_hod_equals_brute_force_binning():
    z, mask = _object_depth(1.0)
    zmin, zmax, n = 0.93, 1.0, 10
    ref = np.zeros(n)
    for v in z[mask]:
        if np.isfinite(v):
            ref[min(max(int(np.floor(n * (float(v) - zmin) / (zmax - zmin))), 0), n - 1)] += 1
    np.testing.assert_allclose(F.hod(z, mask, z_min=zmin, z_max=zmax, n_bins=n), ref / ref.sum())


def test_hod_window_beyond_bin_separates_wall_from_object_before_wall():
    z, mask = _object_depth(1.0)
    wall = np.full_like(z, 1.7)
    h_obj = F.hod_window(z, extent_m=0.1, n_bins=8, floor_quantile=0.0)
    h_wall = F.hod_window(wall, extent_m=0.1, n_bins=8)
    assert h_obj.shape == (9,)
    valid = np.isfinite(z)
    assert h_obj[8] == pytest.approx((valid & ~mask).sum() / valid.sum())
    assert h_wall[8] == 0 and h_wall[0] == 1
    assert F.bhattacharyya(h_obj, h_wall) > 0.5
    without = F.hod_window(z, extent_m=0.1, n_bins=8, beyond_bin=False, floor_quantile=0.0)
    np.testing.assert_allclose(without, h_obj[:8] / h_obj[:8].sum())


def test_hod_window_floor_ignores_a_few_samples_in_front():
    z, mask = _object_depth(1.0)
    ref = F.hod_window(z, extent_m=0.1, n_bins=8)
    spiky = z.copy()
    spiky[20, 20:23] = 0.5  # three flying samples 0.4 m in front of the object
    got = F.hod_window(spiky, extent_m=0.1, n_bins=8)
    assert F.bhattacharyya(got, ref) < 0.05
    naive = F.hod_window(spiky, extent_m=0.1, n_bins=8, floor_quantile=0.0)
    assert naive[-1] > 0.99  # the minimum follows the spike: all but 3 samples "beyond"
    valid = np.sort(z[np.isfinite(z)])
    assert F.depth_floor(valid, 0.0) == valid[0]
    assert F.depth_floor(valid, 0.02) == valid[int(0.02 * valid.size)]


# ----------------------------------------------------------------------------- distance
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", [8, 320, 834])
def test_bhattacharyya_equals_comparehist(seed, n):
    rng = np.random.default_rng(seed)
    a, b = rng.random(n) ** 3, rng.random(n) ** 3
    a[: n // 4] = 0
    ref = cv2.compareHist(a.astype(np.float32), b.astype(np.float32), cv2.HISTCMP_BHATTACHARYYA)
    assert F.bhattacharyya(a, b) == pytest.approx(ref, abs=1e-5)
    assert F.bhattacharyya(a / a.sum(), b / b.sum()) == pytest.approx(ref, abs=1e-5)
    assert F.bhattacharyya(a, a) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_bhattacharyya_matrix_equals_one_pair_function(dtype):
    rng = np.random.default_rng(4)
    A = rng.random((7, 40)) ** 2
    B = rng.random((5, 40)) ** 2
    A[2] = 0  # an empty histogram
    A = (A / np.maximum(A.sum(1, keepdims=True), 1e-300)).astype(dtype)
    B = (B / B.sum(1, keepdims=True)).astype(dtype)
    D = F.bhattacharyya_matrix(A, B)
    ref = np.array([[F.bhattacharyya(a, b) for b in B] for a in A])
    np.testing.assert_allclose(D, ref, atol=1e-3 if dtype == np.float32 else 1e-12)
    assert np.all(D[2] == 1.0)


# ----------------------------------------------------------------------------- bad input
def test_degenerate_inputs_give_zero_histograms_never_nan():
    img = np.zeros((6, 7, 3), np.uint8)
    empty = np.zeros((6, 7), bool)
    assert F.hs_histogram(img)[0] == 1.0  # all black: H = S = 0
    assert not F.hs_histogram(img, empty).any()
    assert not cct.cct_histogram(img[..., 0], empty).any()
    nan = np.full((6, 7), np.nan, np.float32)
    assert not F.hod(nan, z_min=0.5, z_max=1.0).any()
    assert not F.hod_window(nan, extent_m=0.2).any()
    assert F.bhattacharyya(np.zeros(5), np.ones(5)) == 1.0
    for h in (F.hs_histogram(img, empty), F.hod_window(nan, extent_m=0.2)):
        assert np.isfinite(h).all()
    with pytest.raises(InputError, match="no valid depth"):
        F.depth_range(nan)


@pytest.mark.parametrize(
    "call",
    [
        lambda: F.hs_histogram(np.zeros((4, 4, 3), np.float32)),
        lambda: F.hs_histogram(np.zeros((4, 4), np.uint8)),
        lambda: F.hs_histogram(np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5), bool)),
        lambda: cct.cct_codes(np.zeros((4, 4, 3), np.uint8)),
        lambda: cct.cct_codes(np.zeros((4, 4), np.int32)),
        lambda: cct.cct_codes(np.zeros((4, 4), np.uint8), radius=0.0),
        lambda: cct.cct_codes(np.zeros((4, 4), np.uint8), threshold=-1.0),
        lambda: F.hod(np.zeros((4, 4), np.uint16), z_min=0, z_max=1),
        lambda: F.hod(np.zeros((4, 4), np.float32), z_min=1, z_max=1),
        lambda: F.hod_window(np.zeros((4, 4), np.float32), extent_m=0.0),
        lambda: F.hod_window(np.zeros((4, 4), np.float32), extent_m=0.1, n_bins=0),
        lambda: F.hod_window(np.zeros((4, 4), np.float32), extent_m=0.1, floor_quantile=0.7),
        lambda: F.bhattacharyya(np.ones(3), np.ones(4)),
        lambda: F.bhattacharyya(-np.ones(3), np.ones(3)),
        lambda: F.bhattacharyya_matrix(np.ones((2, 3)), np.ones((2, 4))),
    ],
)
def test_wrong_dtype_or_shape_raises_input_error(call):
    with pytest.raises(InputError):
        call()
