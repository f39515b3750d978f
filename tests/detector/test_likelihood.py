"""Likelihood and eq. 5 weights: hand-computed cases, brute force and invariances."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector import likelihood as lk
from pfmf.detector.config import DetectorConfig, with_overrides

LAM = {"colour": 8.0, "texture": 8.0, "depth": 8.0}


def test_eq5_hand_cases():
    d = {"colour": np.array([0.5, 0.6]),     # best lambda D^2 = 8 * 0.25 = 2  -> w = 1/2
         "texture": np.array([0.1, 0.9]),    # best 0.08 <= 1                  -> w = 1
         "depth": np.array([0.25, 0.3])}     # best 0.5                        -> w = 1
    w = lk.adaptive_weights(d, LAM)
    assert w == pytest.approx({"colour": 0.5, "texture": 1.0, "depth": 1.0})
    d = {"colour": np.array([1.0, 1.0])}     # dark: best lambda D^2 = 8       -> w = 1/8
    w = lk.adaptive_weights(d, {"colour": 8.0})
    assert w == pytest.approx({"colour": 0.125, "texture": 0.0, "depth": 0.0})


def test_eq5_large_best_distance_gives_small_weight():
    rng = np.random.default_rng(0)
    good = rng.uniform(0.05, 0.3, 50)
    bad = rng.uniform(0.8, 1.0, 50)
    w = lk.adaptive_weights({"colour": bad, "depth": good}, LAM)
    assert w["colour"] == pytest.approx(1.0 / (8.0 * bad.min() ** 2))
    assert w["colour"] < 0.2 and w["depth"] == 1.0


def test_eq5_fixed_weights_and_zero_distance():
    d = {"colour": np.array([0.9]), "depth": np.array([0.0])}
    assert lk.adaptive_weights(d, LAM, adaptive=False) == {"colour": 1.0, "texture": 0.0,
                                                            "depth": 1.0}
    assert lk.adaptive_weights(d, LAM)["depth"] == 1.0  # 1 / 0 -> capped at 1


def test_eq3_hand_case():
    d = {"colour": np.array([0.5]), "depth": np.array([0.25])}
    w = {"colour": 0.5, "texture": 0.0, "depth": 1.0}
    expected = np.exp(-(0.5 * 8 * 0.25 + 1.0 * 8 * 0.0625))
    assert lk.likelihood(d, w, LAM)[0] == pytest.approx(expected)


def test_a_feature_every_particle_matches_equally_cannot_change_the_ranking():
    rng = np.random.default_rng(1)
    d = {"colour": rng.uniform(0, 1, 200), "depth": rng.uniform(0, 1, 200)}
    with_flat = dict(d, texture=np.full(200, 0.7))
    p0 = lk.likelihood(d, lk.adaptive_weights(d, LAM), LAM)
    p1 = lk.likelihood(with_flat, lk.adaptive_weights(with_flat, LAM), LAM)
    np.testing.assert_array_equal(np.argsort(p0), np.argsort(p1))
    np.testing.assert_allclose(p0 / p0.sum(), p1 / p1.sum())  # cancels after normalising


def test_eq5_is_recomputed_from_the_current_particles():
    a = lk.adaptive_weights({"colour": np.array([0.9, 0.8])}, LAM)
    b = lk.adaptive_weights({"colour": np.array([0.9, 0.1])}, LAM)
    assert a["colour"] < 1.0 and b["colour"] == 1.0


def _brute_depth_at(depth, xy, r):
    h, w = depth.shape
    out = []
    for x, y in xy:
        ix, iy = int(np.clip(round(x), 0, w - 1)), int(np.clip(round(y), 0, h - 1))
        if np.isfinite(depth[iy, ix]):
            out.append(depth[iy, ix])
            continue
        best, best_d = np.nan, np.inf
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                jx, jy = np.clip(ix + dx, 0, w - 1), np.clip(iy + dy, 0, h - 1)
                dist = dx * dx + dy * dy
                if np.isfinite(depth[jy, jx]) and dist < best_d:
                    best, best_d = depth[jy, jx], dist
        out.append(best)
    return np.array(out)


@pytest.mark.parametrize("hole_fraction", [0.0, 0.5, 0.9, 1.0])
def test_depth_at_nearest_valid_matches_brute_force(hole_fraction):
    rng = np.random.default_rng(2)
    # a smooth surface, so equally near valid pixels (ties) carry nearly equal depths
    yy, xx = np.mgrid[0:40, 0:50]
    depth = (1.0 + 0.01 * xx + 0.02 * yy).astype(np.float32)
    depth[rng.random(depth.shape) < hole_fraction] = np.nan
    xy = rng.uniform(-2, 52, (300, 2))
    got = lk.depth_at(depth, xy, radius_px=3)
    want = _brute_depth_at(depth, xy, 3)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    np.testing.assert_allclose(got[ok], want[ok], atol=0.02 * 3)  # ties within one ring


def test_depth_at_hand_case():
    depth = np.full((9, 9), np.nan, np.float32)
    depth[4, 6] = 2.0   # 2 px right of the centre
    depth[0, 0] = 9.0   # far corner
    assert lk.depth_at(depth, np.array([[4.0, 4.0]]), radius_px=3)[0] == pytest.approx(2.0)
    assert np.isnan(lk.depth_at(depth, np.array([[4.0, 4.0]]), radius_px=1)[0])


def test_window_size_from_depth_hand_case():
    K = np.array([[500.0, 0, 320], [0, 400.0, 240], [0, 0, 1]])
    z = np.array([1.0, 2.0, np.nan, 0.01])
    wh = lk.window_size_px(z, K=K, size_m=np.array([0.2, 0.1]), fallback_px=np.array([30, 40]),
                           min_px=10, max_px=300)
    np.testing.assert_allclose(wh, [[100, 40], [50, 20], [30, 40], [300, 300]])


def test_nearest_scale_matches_brute_force():
    scales = np.array([20.0, 40.0, 80.0, 160.0])
    sizes = np.random.default_rng(3).uniform(5, 400, 500)
    got = lk.nearest_scale(sizes, scales)
    want = [int(np.argmin([abs(np.log(s / c)) for c in scales])) for s in sizes]
    np.testing.assert_array_equal(got, want)


def test_boxes_at_are_centred_and_inside_the_image():
    xy = np.array([[50.0, 40.0], [0.0, 0.0], [99.0, 79.0]])
    wh = np.array([[20.0, 10.0], [30.0, 30.0], [30.0, 30.0]])
    b = lk.boxes_at(xy, wh, width=100, height=80)
    np.testing.assert_array_equal(b[0], [40, 35, 20, 10])
    assert (b[:, :2] >= 0).all() and (b[:, 0] + b[:, 2] <= 100).all()
    assert (b[:, 1] + b[:, 3] <= 80).all() and (b[:, 2:] >= 1).all()


def test_config_lambdas_feed_the_likelihood():
    c = with_overrides(DetectorConfig(), {"likelihood.lambda_colour": 2.0,
                                          "likelihood.lambda_texture": 3.0,
                                          "likelihood.lambda_depth": 4.0})
    assert c.likelihood.lambdas == {"colour": 2.0, "texture": 3.0, "depth": 4.0}


def test_relative_score_hand_case_and_range():
    d = {"colour": np.array([0.2, 0.8, 1.0]), "depth": np.array([0.1, 0.1, 0.1])}
    bg = {"colour": 0.8, "depth": 0.1}
    w = {"colour": 0.5, "texture": 0.0, "depth": 1.0}
    got = lk.relative_score(d, bg, w)
    # colour gap 0.6, 0, -0.2 weighted 0.5 against depth's 0 weighted 1
    np.testing.assert_allclose(got, (1 + np.array([0.3, 0.0, -0.1]) / 1.5) / 2)
    assert np.all((got >= 0) & (got <= 1))


def test_relative_score_a_feature_matching_everywhere_adds_nothing():
    d = {"colour": np.array([0.3, 0.6])}
    bg = {"colour": 0.7}
    w = {"colour": 1.0, "texture": 0.0, "depth": 0.0}
    alone = lk.relative_score(d, bg, w)
    # depth at the background level everywhere: the ranking stays, the scale halves the gap
    both = lk.relative_score({**d, "depth": np.array([0.2, 0.2])}, {**bg, "depth": 0.2},
                             {**w, "depth": 1.0})
    assert np.argmax(both) == np.argmax(alone) == 0
    np.testing.assert_allclose(both - 0.5, (alone - 0.5) / 2)
    # the score does not depend on the weights' overall scale
    np.testing.assert_allclose(lk.relative_score(d, bg, {**w, "colour": 0.1}), alone)


def test_relative_score_follows_a_background_that_moves_with_the_light():
    # the same gap below the frame's background scores the same in lit and dark frames
    lit = lk.relative_score({"colour": np.array([0.3])}, {"colour": 0.7},
                            {"colour": 1.0, "texture": 0.0, "depth": 0.0})
    dark = lk.relative_score({"colour": np.array([0.55])}, {"colour": 0.95},
                             {"colour": 1.0, "texture": 0.0, "depth": 0.0})
    np.testing.assert_allclose(lit, dark)


def test_config_rejects_a_bad_background_quantile():
    from pfmf.errors import InputError

    with pytest.raises(InputError, match="score_background_quantile"):
        with_overrides(DetectorConfig(), {"candidates.score_background_quantile": 1.5})
    with pytest.raises(InputError, match="score_relative_weight"):
        with_overrides(DetectorConfig(), {"candidates.score_relative_weight": -0.1})
    absolute = with_overrides(DetectorConfig(), {"candidates.score_background_quantile": None})
    assert absolute.candidates.score_background_quantile is None


def test_layout_boxes_hand_case():
    """The 2 x 2 grid parts of a 40 x 20 window centred at (50, 30): its quarters."""
    from pfmf.detector.reference_windows import part_boxes_unit

    unit = part_boxes_unit((2, 2))[1:]
    b = lk.layout_boxes(np.array([[50.0, 30.0]]), np.array([[40.0, 20.0]]), unit,
                        width=200, height=100)
    np.testing.assert_array_equal(b, [[30, 20, 20, 10], [50, 20, 20, 10], [30, 30, 20, 10],
                                      [50, 30, 20, 10]])
    # at the border the parts are laid out on the unclipped window, then clipped
    b = lk.layout_boxes(np.array([[5.0, 30.0]]), np.array([[40.0, 20.0]]), unit,
                        width=200, height=100)
    np.testing.assert_array_equal(b[[1, 3]], [[5, 20, 20, 10], [5, 30, 20, 10]])
    assert (b[[0, 2], 0] == 0).all()


def test_layout_distances_match_a_brute_force_over_views():
    """Per view: the root mean square of the whole's and each part's Bhattacharyya distance
    to the same part of that view (OpenCV's compareHist); the smallest over views."""
    import cv2

    rng = np.random.default_rng(3)
    V, K, M, n = 3, 4, 16, 5

    def hists(*shape):
        h = rng.random((*shape, M)) ** 3
        return (h / h.sum(-1, keepdims=True)).astype(np.float32)

    ref = hists(V, 1 + K)  # (V, parts incl. whole, M)
    win_whole, win_parts = hists(n), hists(n, K)
    refs = lk.References(whole={"colour": np.sqrt(ref[None, :, 0])},
                         parts={"colour": np.sqrt(ref[None, :, 1:].reshape(1, V * K, M))},
                         scales_px=np.array([50.0]))
    got = lk._layout_distances(np.sqrt(win_whole), np.sqrt(win_parts), refs, "colour", 0)

    def bd(a, b):
        return cv2.compareHist(a, b, cv2.HISTCMP_BHATTACHARYYA)

    want = [min(np.sqrt(np.mean([bd(win_whole[i], ref[v, 0])**2]
                                + [bd(win_parts[i, j], ref[v, 1 + j])**2 for j in range(K)]))
                for v in range(V)) for i in range(n)]
    np.testing.assert_allclose(got, want, atol=2e-3)


def test_layout_matching_needs_the_parts_in_place():
    """A window whose quarters are the reference's quarters in another arrangement matches
    as well as the original with ``best`` part matching (same whole histogram) but worse
    with ``layout``."""
    from pfmf.detector.config import PART_MATCHING
    from pfmf.detector.model import build_object_model
    from pfmf.detector.windows.sampling import precompute

    H, W, f = 120, 160, 200.0
    K = np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1]])
    colours = [(0, 0, 255), (0, 255, 0), (255, 0, 0), (0, 255, 255)]

    def image(order):
        img = np.full((H, W, 3), 128, np.uint8)
        q = [(slice(30, 60), slice(40, 80)), (slice(30, 60), slice(80, 120)),
             (slice(60, 90), slice(40, 80)), (slice(60, 90), slice(80, 120))]
        for k, sl in zip(order, q, strict=True):
            img[sl] = colours[k]
        return img

    depth = np.full((H, W), 1.0, np.float32)
    mask = np.zeros((H, W), bool)
    mask[30:90, 40:120] = True
    model = build_object_model("quads", [(image([0, 1, 2, 3]), depth, mask, K, 1.0)])
    xy = np.array([[79.5, 59.5]])
    out = {}
    for order in ([0, 1, 2, 3], [3, 2, 1, 0]):
        img = image(order)
        ff = precompute(img, depth)
        for mode in PART_MATCHING:
            cfg = with_overrides(DetectorConfig(), {"likelihood.features": ("colour",),
                                                    "windows.part_matching": mode})
            ev = lk.evaluate(ff, depth, K, model, lk.references(model, cfg.likelihood.features), xy,
                             cfg)
            out[tuple(order), mode] = float(ev.distances["colour"][0])
    assert out[(3, 2, 1, 0), "best"] == pytest.approx(out[(0, 1, 2, 3), "best"], abs=0.02)
    assert out[(3, 2, 1, 0), "layout"] > out[(0, 1, 2, 3), "layout"] + 0.3


@pytest.mark.parametrize("parts", [(False, "best"), (True, "best"), (True, "layout")])
def test_evaluation_histograms_are_the_whole_windows(parts):
    """``Evaluation.histograms`` (what the tracker reuses) equals ``window_histograms`` of
    the evaluation's own boxes, computed separately, whatever part windows came with them;
    the fixed-scale search leaves it None."""
    from pfmf.detector.model import build_object_model
    from pfmf.detector.windows.histograms import window_histograms
    from pfmf.detector.windows.sampling import precompute

    rng = np.random.default_rng(3)
    H, W, f = 120, 160, 200.0
    K = np.array([[f, 0, W / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1]])
    img = rng.integers(0, 255, (H, W, 3)).astype(np.uint8)
    depth = (1.0 + 0.05 * rng.random((H, W))).astype(np.float32)
    mask = np.zeros((H, W), bool)
    mask[30:90, 40:120] = True
    model = build_object_model("noise", [(img, depth, mask, K, 1.0)])
    use_parts, mode = parts
    cfg = with_overrides(DetectorConfig(), {"windows.use_parts": use_parts,
                                            "windows.part_matching": mode})
    ff = precompute(img, depth)
    xy = rng.uniform([20, 20], [W - 20, H - 20], (15, 2))
    ev = lk.evaluate(ff, depth, K, model, lk.references(model, cfg.likelihood.features), xy, cfg)
    want = window_histograms(ff, ev.boxes_xywh, **lk.window_rules(model),
                             features=cfg.likelihood.features)
    for feat in cfg.likelihood.features:
        np.testing.assert_array_equal(getattr(ev.histograms, feat), getattr(want, feat))
    fixed = lk.evaluate(ff, depth, K, model, lk.references(model, cfg.likelihood.features), xy,
                        with_overrides(cfg, {"windows.depth_window": False}))
    assert fixed.histograms is None
