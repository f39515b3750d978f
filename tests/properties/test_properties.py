"""Property tests (hypothesis) on the features and the filter.

Histograms of a non-empty selection sum to 1 (an empty selection gives the all-zero
histogram, whose distance to anything is 1: never NaN); distances lie in [0, 1]; adaptive
weights of enabled features lie in (0, 1]; particles stay inside the image.
"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pfmf.detector import cct
from pfmf.detector import features as F
from pfmf.detector import particle_filter as pf
from pfmf.detector.likelihood import adaptive_weights, likelihood
from pfmf.detector.windows.histograms import window_histograms
from pfmf.detector.windows.sampling import precompute

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

shapes = st.tuples(st.integers(3, 24), st.integers(3, 24))


@st.composite
def bgr_and_mask(draw):
    h, w = draw(shapes)
    img = draw(arrays(np.uint8, (h, w, 3)))
    mask = draw(arrays(np.bool_, (h, w)))
    return img, mask


@st.composite
def depth_and_mask(draw):
    h, w = draw(shapes)
    vals = st.one_of(st.floats(0.5, 5.0, width=32), st.just(float("nan")),
                     st.just(float("inf")))
    depth = draw(arrays(np.float32, (h, w), elements=vals))
    mask = draw(arrays(np.bool_, (h, w)))
    return depth, mask


def _sums_to_one_or_empty(hist, n_selected):
    assert np.all(np.isfinite(hist)) and np.all(hist >= 0)
    if n_selected:
        assert abs(float(hist.sum()) - 1.0) < 1e-5  # float32 rows
    else:
        assert hist.sum() == 0.0


@SETTINGS
@given(bgr_and_mask())
def test_hs_histogram_sums_to_one(data):
    img, mask = data
    _sums_to_one_or_empty(F.hs_histogram(img, mask), mask.sum())
    _sums_to_one_or_empty(F.hs_histogram(img), img.shape[0] * img.shape[1])


@SETTINGS
@given(bgr_and_mask(), st.floats(1.0, 3.0), st.floats(0.0, 20.0))
def test_cct_histogram_sums_to_one(data, radius, threshold):
    img, mask = data
    gray = img[..., 0]
    hist = cct.cct_histogram(gray, mask, radius=radius, threshold=threshold)
    assert hist.shape == (cct.N_CCT,)
    _sums_to_one_or_empty(hist, mask.sum())


@SETTINGS
@given(depth_and_mask(), st.integers(1, 32))
def test_hod_window_sums_to_one_or_is_empty(data, n_bins):
    depth, mask = data
    hist = F.hod_window(np.where(np.isinf(depth), np.nan, depth).astype(np.float32),
                        extent_m=0.2, n_bins=n_bins, mask=mask)
    finite = np.isfinite(depth) & mask
    _sums_to_one_or_empty(hist, finite.sum())


@SETTINGS
@given(st.integers(2, 40).flatmap(lambda m: st.tuples(
    arrays(np.float64, m, elements=st.floats(0, 1e3)),
    arrays(np.float64, m, elements=st.floats(0, 1e3)))))
def test_bhattacharyya_in_unit_interval_and_symmetric(pair):
    a, b = pair
    d = F.bhattacharyya(a, b)
    assert 0.0 <= d <= 1.0
    assert abs(d - F.bhattacharyya(b, a)) < 1e-12
    if a.sum() > 0:
        assert F.bhattacharyya(a, a) < 1e-6


@SETTINGS
@given(st.integers(1, 8), st.integers(1, 5), st.integers(2, 30), st.integers(0, 2**32 - 1))
def test_bhattacharyya_matrix_in_unit_interval_equals_pairs(n, k, m, seed):
    rng = np.random.default_rng(seed)
    a = rng.random((n, m)) * (rng.random((n, m)) > 0.5)
    b = rng.random((k, m))
    a = np.divide(a, a.sum(1, keepdims=True), out=np.zeros_like(a),
                  where=a.sum(1, keepdims=True) > 0)
    b /= b.sum(1, keepdims=True)
    d = F.bhattacharyya_matrix(a, b)
    assert d.shape == (n, k) and np.all((d >= 0) & (d <= 1))
    for i in range(n):
        for j in range(k):
            assert abs(d[i, j] - F.bhattacharyya(a[i], b[j])) < 1e-6


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.integers(1, 60))
def test_window_histograms_rows_sum_to_one(seed, w, h):
    rng = np.random.default_rng(seed)
    colour = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 3.0, (48, 64)).astype(np.float32)
    depth[rng.random((48, 64)) < 0.3] = np.nan
    ff = precompute(colour, depth, cct_radius=2.0, cct_threshold=6.0)
    boxes = np.column_stack([rng.integers(-10, 70, 5), rng.integers(-10, 50, 5),
                             np.full(5, w), np.full(5, h)])
    wh = window_histograms(ff, boxes, depth_extent_m=0.3, n_depth_bins=8)
    for hist, n in ((wh.colour, wh.n_samples), (wh.texture, wh.n_samples)):
        for row, count in zip(hist, n, strict=True):
            _sums_to_one_or_empty(row, count)
    for row, ok in zip(wh.depth, wh.depth_valid, strict=True):
        _sums_to_one_or_empty(row, ok)


@SETTINGS
@given(st.dictionaries(st.sampled_from(["colour", "texture", "depth"]),
                       arrays(np.float64, st.integers(1, 30), elements=st.floats(0, 1)),
                       min_size=1),
       st.floats(0.1, 100.0))
def test_adaptive_weights_in_unit_interval(distances, lam):
    lambdas = {"colour": lam, "texture": lam, "depth": lam}
    w = adaptive_weights(distances, lambdas)
    for f in distances:
        assert 0.0 < w[f] <= 1.0
    n = len(next(iter(distances.values())))
    if all(len(d) == n for d in distances.values()):
        p = likelihood(distances, w, lambdas)
        assert np.all((p > 0) & (p <= 1.0))


@SETTINGS
@given(st.integers(1, 200), st.integers(1, 640), st.integers(1, 480),
       st.floats(0.0, 1e4), st.integers(0, 2**32 - 1))
def test_particles_stay_inside_the_image(n, width, height, sigma, seed):
    rng = np.random.default_rng(seed)
    xy = pf.init_uniform(rng, n, width=width, height=height)
    for _ in range(3):
        xy = pf.diffuse(rng, xy, sigma_px=sigma, width=width, height=height)
        assert xy.shape == (n, 2)
        assert np.all(xy >= 0) and np.all(xy[:, 0] <= width - 1) and np.all(xy[:, 1] <= height - 1)


@SETTINGS
@given(arrays(np.float64, st.integers(1, 100), elements=st.floats(0, 1e6)),
       st.floats(0, 1, exclude_max=True), st.sampled_from(["systematic", "residual"]),
       st.integers(0, 2**32 - 1))
def test_resampling_indices_valid_and_proportional(weights, u0, scheme, seed):
    n = weights.size
    idx = (pf.systematic_indices(weights, u0) if scheme == "systematic"
           else pf.residual_indices(weights, np.random.default_rng(seed).random(n)))
    assert idx.shape == (n,) and idx.min() >= 0 and idx.max() < n
    w = pf.normalise(weights)
    copies = np.bincount(idx, minlength=n)
    # both schemes keep at least floor(N w_i) copies; systematic at most ceil(N w_i)
    assert np.all(copies >= np.floor(n * w - 1e-9))
    if scheme == "systematic":
        assert np.all(copies <= np.ceil(n * w + 1e-9))
    assert 1.0 <= pf.effective_sample_size(weights) <= n + 1e-9
