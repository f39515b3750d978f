"""White-patch colour constancy against numpy, a brute force and the invariance it exists for."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pfmf.detector import white_balance as wb
from pfmf.detector.config import PRESETS, preset, with_overrides
from pfmf.detector.frame_input import colour_key, prepare_colour
from pfmf.scenes.conditions import CAST_COLOURS

from pfmf.errors import InputError

SEEDS = [0, 1, 2]
PERCENTILES = [50.0, 90.0, 99.0, 99.9, 100.0]


def _scene_like(seed: int, shape=(120, 160)) -> np.ndarray:
    """A smooth random BGR image with a few white highlights (white points at 255)."""
    rng = np.random.default_rng(seed)
    img = rng.integers(20, 230, (shape[0] // 8, shape[1] // 8, 3), np.uint8)
    img = cv2.resize(img, shape[::-1], interpolation=cv2.INTER_LINEAR)
    img[rng.integers(0, shape[0], 40), rng.integers(0, shape[1], 40)] = 255
    img[:6, :6] = 255
    return img


@pytest.mark.parametrize("shape", [(97, 131), (96, 128), (480, 640), (1, 7), (2, 2)])
def test_subsampled_is_every_other_pixel(shape):
    img = np.random.default_rng(shape[0]).integers(0, 256, (*shape, 3), np.uint8)
    want = img[::wb.SUBSAMPLE, ::wb.SUBSAMPLE]
    got = wb.subsampled(img)
    assert got.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("percentile", PERCENTILES)
@pytest.mark.parametrize("shape", [(97, 131), (96, 128)])
def test_white_points_are_numpys_inverted_cdf_percentile(seed, percentile, shape):
    img = np.random.default_rng(seed).integers(0, 256, (*shape, 3), np.uint8)
    sub = img[::wb.SUBSAMPLE, ::wb.SUBSAMPLE].reshape(-1, 3)
    want = np.percentile(sub, percentile, axis=0, method="inverted_cdf")
    np.testing.assert_array_equal(wb.white_points(img, percentile), want)


@pytest.mark.parametrize("seed", SEEDS)
def test_apply_gains_is_a_rounded_clipped_product(seed):
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (40, 50, 3), np.uint8)
    g = rng.uniform(1, 6, 3)
    want = np.clip(np.rint(img.astype(np.float64) * g), 0, 255).astype(np.uint8)
    np.testing.assert_array_equal(wb.apply_gains(img, g), want)


@pytest.mark.parametrize("cast", sorted(CAST_COLOURS))
@pytest.mark.parametrize("seed", SEEDS)
def test_white_patch_undoes_a_diagonal_cast(cast, seed):
    """A scene under every preset cast (BGR gains = the cast's RGB reversed, at least 1/4
    so that 8 bits keep some levels) comes back within the rounding of its darkest channel."""
    img = _scene_like(seed)
    k = np.maximum(np.asarray(CAST_COLOURS[cast], np.float64)[::-1], 0.25)
    cast_img = np.clip(np.rint(img * k), 0, 255).astype(np.uint8)
    back = wb.white_patch(cast_img).astype(np.int64)
    err = np.abs(back - img.astype(np.int64))
    # rounding in the cast (0.5 level) is magnified by 1 / k, plus the output's own rounding
    np.testing.assert_array_less(err.reshape(-1, 3).max(axis=0), 0.5 / k + 1.01)
    assert wb.white_points(img).tolist() == [255.0, 255.0, 255.0]


@pytest.mark.parametrize("seed", SEEDS)
def test_white_patch_leaves_a_balanced_frame_and_stretches_a_dim_one(seed):
    img = _scene_like(seed)
    np.testing.assert_array_equal(wb.white_patch(img), img)
    dim = (img // 4).astype(np.uint8)  # white points 63
    np.testing.assert_array_equal(wb.gains(dim), np.full(3, 255 / 63))


def test_gains_are_capped_for_an_unlit_channel():
    img = np.zeros((20, 20, 3), np.uint8)
    img[..., 1] = 200
    np.testing.assert_array_equal(wb.gains(img, max_gain=10.0), [10.0, 255 / 200, 10.0])
    np.testing.assert_array_equal(wb.white_patch(img, max_gain=10.0)[..., 0], 0)


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.float32),
                                 np.zeros((4, 4, 4), np.uint8)])
def test_bad_images_are_refused(bad):
    with pytest.raises(InputError, match="uint8"):
        wb.white_patch(bad)


@pytest.mark.parametrize("kw", [{"percentile": 0.0}, {"percentile": 100.5},
                                {"max_gain": 0.5}])
def test_bad_parameters_are_refused(kw):
    with pytest.raises(InputError):
        wb.white_patch(np.zeros((4, 4, 3), np.uint8), **kw)


@pytest.mark.parametrize("field,value", [("white_point_percentile", 0.0),
                                         ("white_point_percentile", 101.0),
                                         ("white_balance_max_gain", 0.9),
                                         ("white_balance_ratio_from", 0.5),
                                         ("white_balance_ratio_from", 3.0)])
def test_config_refuses_bad_white_balance(field, value):
    with pytest.raises(InputError, match=field):
        with_overrides(preset("proposed"), {f"frame.{field}": value})


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_method_but_the_ablation_balances_the_same_way(name):
    """Colour only and the ablations share the proposed method's frame preparation, except
    ``no_white_balance``, which takes the frame as it comes."""
    img = _scene_like(0) // 3
    cfg = preset(name)
    if name == "no_white_balance":
        assert prepare_colour(img, cfg) is img
        assert colour_key(cfg) == (False, cfg.frame.colour_smooth_px)
    else:  # the last entry of the key is the colour smoothing (an ablation of its own)
        assert colour_key(cfg)[:-1] == colour_key(preset("proposed"))[:-1]
        cast = np.ascontiguousarray(np.rint(img * [0.2, 0.7, 1.0]).astype(np.uint8))
        np.testing.assert_array_equal(prepare_colour(cast, cfg), wb.white_patch(cast))


@pytest.mark.parametrize("smooth", [0.5, 1.0, 2.0])
def test_colour_smoothing_reaches_the_hs_bins_only(smooth):
    from pfmf.detector.features import hs_bin_index
    from pfmf.detector.windows.sampling import precompute

    img = _scene_like(1)
    depth = np.full(img.shape[:2], 1.5, np.float32)
    plain = precompute(img, depth, cct_smooth=1.5)
    smoothed = precompute(img, depth, cct_smooth=1.5, colour_smooth=smooth)
    np.testing.assert_array_equal(smoothed.hs_bins,
                                  hs_bin_index(cv2.GaussianBlur(img, (0, 0), smooth)))
    np.testing.assert_array_equal(smoothed.cct, plain.cct)
    assert (smoothed.hs_bins != plain.hs_bins).any()
    with pytest.raises(InputError, match="colour_smooth"):
        precompute(img, depth, colour_smooth=-1.0)


@pytest.mark.parametrize("name", ["proposed", "no_white_balance"])
def test_detect_on_query_features_equals_detect_on_the_frame(name):
    """Features shared the way Table 1 shares them (``query_features``) give the detections
    ``detect`` gets computing them itself, rivals included."""
    from types import SimpleNamespace

    from pfmf.detector.detect import detect
    from pfmf.detector.frame_input import query_features
    from pfmf.detector.model import build_object_model

    K = np.array([[525.0, 0, 79.5], [0, 525.0, 59.5], [0, 0, 1]])
    img = _scene_like(2) // 2
    img[40:80, 60:100] = (40, 90, 200)
    depth = np.full(img.shape[:2], 2.0, np.float32)
    depth[40:80, 60:100] = 1.2
    mask = np.zeros(img.shape[:2], bool)
    mask[40:80, 60:100] = True
    a = build_object_model("a", [(img, depth, mask, K, 1.2)])
    b = build_object_model("b", [(np.ascontiguousarray(img[..., ::-1]), depth, mask, K, 1.2)])
    frame = SimpleNamespace(colour=img, depth=depth, K=K)
    cfg = with_overrides(preset(name), {"particles.n_particles": 60})
    ffs = query_features(img, depth, [a, b], cfg)
    got = detect(frame, a, config=cfg, rng=np.random.default_rng(3), features=ffs[0],
                 rivals=[a, b], rival_features=ffs)[0]
    want = detect(frame, a, config=cfg, rng=np.random.default_rng(3), rivals=[a, b])[0]
    assert want and [(d.box_xywh, d.score) for d in got] == [(d.box_xywh, d.score) for d in want]


def _flat(bgr_values) -> np.ndarray:
    img = np.zeros((40, 40, 3), np.uint8)
    img[...] = np.asarray(bgr_values, np.uint8) // 2
    img[:10, :10] = bgr_values  # the white points
    return img


def test_a_mild_tint_gets_only_the_common_stretch():
    """White points B 150, G 200, R 250 differ by 1.67 < 2: no chromatic correction, every
    channel stretched by 255 / 250."""
    img = _flat((150, 200, 250))
    np.testing.assert_allclose(wb.gains(img), np.full(3, 255 / 250))
    assert wb.cast_strength(wb.white_points(img)) == 0.0


def test_the_correction_grows_with_the_log_of_the_white_point_ratio():
    """White points 63, 252, 252 (ratio 4) with the gate from 2 to 8: half-way in log, so
    the dim channel gets 4 ** 0.5 = 2 on top of the common 255 / 252."""
    img = _flat((63, 252, 252))
    assert wb.cast_strength(wb.white_points(img), ratio_from=2.0, ratio_full=8.0) == \
        pytest.approx(0.5)
    np.testing.assert_allclose(wb.gains(img, ratio_from=2.0, ratio_full=8.0),
                               np.array([2.0, 1.0, 1.0]) * 255 / 252)
    np.testing.assert_allclose(wb.gains(img), np.array([4.0, 1.0, 1.0]) * 255 / 252)
    np.testing.assert_allclose(wb.gains(img, ratio_from=4.5, ratio_full=5.0),
                               np.full(3, 255 / 252))


def _warm_without_white(seed: int) -> np.ndarray:
    """A scene lit by warm lamps with nothing white in it (white points B < G < R < 255),
    like the close-up of the sweep stage."""
    img = _scene_like(seed)
    img[img == 255] = 200
    return np.rint(img * np.array([0.55, 0.75, 1.0])).astype(np.uint8)


@pytest.mark.parametrize("cast", [(0.3, 0.6, 1.0), (1.0, 0.5, 0.35), (0.5, 0.5, 0.5)])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_tracker_brings_later_frames_to_its_first(cast, seed):
    """``tracker.white_balance`` "initial": a later frame under a cast (or dimmed) comes back
    to the first frame's balanced look, within the rounding the cast causes; balanced on its
    own ("frame"), the warm scene without white is recoloured instead."""
    from pfmf.detector.track import _prepared_crop

    first = _warm_without_white(seed)
    k = np.asarray(cast)
    later = np.clip(np.rint(first * k), 0, 255).astype(np.uint8)
    roi = (10, 20, 150, 110)
    cfg = preset("proposed")
    crop0, ref = _prepared_crop(first, roi, cfg, None)
    np.testing.assert_array_equal(crop0, wb.white_patch(first)[20:110, 10:150])
    wp0 = wb.white_points(first)
    np.testing.assert_allclose(ref, wp0 * wb.gains(first))
    crop1, ref1 = _prepared_crop(later, roi, cfg, ref)
    assert ref1 == ref
    err = np.abs(crop1.astype(np.int64) - crop0.astype(np.int64)).reshape(-1, 3).max(axis=0)
    # the cast's rounding of the pixels and of the white points (0.5 level each) magnified
    # by the gain 1 / k, plus the two outputs' own rounding
    np.testing.assert_array_less(err, 1.0 / k * 255 / wp0.max() + 1.5)
    own, _ = _prepared_crop(later, roi, with_overrides(cfg, {"tracker.white_balance": "frame"}),
                            None)
    if np.ptp(k) > 0:  # a cast: balanced on its own, the warm scene turns grey-white
        assert np.abs(own.astype(np.int64) - crop0.astype(np.int64)).mean() > 10


def _warm_stage_model(seed: int):
    """(K, a warm 160 x 120 frame without white, its flat 2 m depth, a model learnt from its
    40 x 40 centre box)."""
    from pfmf.detector.model import build_object_model

    K = np.array([[525.0, 0, 79.5], [0, 525.0, 59.5], [0, 0, 1]])
    img = _warm_without_white(seed)
    depth = np.full(img.shape[:2], 2.0, np.float32)
    mask = np.zeros(img.shape[:2], bool)
    mask[40:80, 60:100] = True
    return K, img, depth, build_object_model("a", [(img, depth, mask, K, 2.0)])


def test_the_tracker_keeps_its_reference_through_a_loss():
    """The first frame's white points stay the reference after the target is lost and
    re-detected (the light may have changed since)."""
    from types import SimpleNamespace

    from pfmf.detector.track import init_state, track_step

    K, img, depth, model = _warm_stage_model(0)
    # every frame a miss
    cfg = with_overrides(preset("proposed"), {"tracker.lost_after": 1, "tracker.lost_score": 1.0})
    state = init_state((60, 40, 40, 40), config=cfg, rng=np.random.default_rng(0),
                       width=160, height=120)
    rng = np.random.default_rng(1)
    state, _ = track_step(state, SimpleNamespace(colour=img, depth=depth, K=K), model,
                          config=cfg, rng=rng)
    ref = state.white_reference
    np.testing.assert_allclose(ref, wb.white_points(img) * wb.gains(img))
    assert state.lost
    for f in (0.5, 0.3):
        dim = np.rint(img * f).astype(np.uint8)
        state, _ = track_step(state, SimpleNamespace(colour=dim, depth=depth, K=K), model,
                              config=cfg, rng=rng)
        assert state.white_reference == ref


def test_gains_to_reference_hand_values():
    """Reference white points B 134, G 174, R 255 (a warm frame). A dimmed frame (5, 7, 9:
    ratios to the reference within 1.14) is only stretched, by 255 / 9; a frame whose
    ratios differ by 4x (gate 2 .. 2.5: fully) is brought to the reference channel by
    channel; one halfway in log between the gate's ends gets half the chromatic part."""
    ref = np.array([134.0, 174.0, 255.0])
    np.testing.assert_allclose(wb.gains_to_reference([5, 7, 9], ref), np.full(3, 255 / 9))
    wp = ref * np.array([0.25, 1.0, 1.0])
    np.testing.assert_allclose(wb.gains_to_reference(wp, ref), [4.0, 1.0, 1.0])
    half = ref * np.array([1.0 / np.sqrt(8.0), 1.0, 1.0])  # ratio sqrt(8): s = 0.5 on 2 .. 4
    np.testing.assert_allclose(wb.gains_to_reference(half, ref, ratio_from=2, ratio_full=4),
                               [8.0 ** 0.25, 1.0, 1.0])
    np.testing.assert_allclose(wb.gains_to_reference(ref * 2, ref), np.full(3, 0.5))


def test_a_black_frame_stays_black_and_an_empty_one_is_refused():
    black = np.zeros((30, 40, 3), np.uint8)
    np.testing.assert_array_equal(wb.gains(black), np.full(3, wb.DEFAULT_MAX_GAIN))
    np.testing.assert_array_equal(wb.white_patch(black), black)
    with pytest.raises(InputError, match="empty"):
        wb.white_points(np.zeros((0, 5, 3), np.uint8))


def test_shared_query_features_computes_once_per_colour_preparation():
    """Proposed and colour only prepare the frame alike and get the same features object;
    an ablation that does not balance gets its own, equal to ``query_features`` for it."""
    from pfmf.detector.frame_input import SharedQueryFeatures, query_features
    from pfmf.detector.model import build_object_model

    K = np.array([[525.0, 0, 79.5], [0, 525.0, 59.5], [0, 0, 1]])
    img = np.ascontiguousarray(np.rint(_scene_like(3) * [0.3, 0.7, 1.0]).astype(np.uint8))
    depth = np.full(img.shape[:2], 1.5, np.float32)
    mask = np.zeros(img.shape[:2], bool)
    mask[30:70, 50:90] = True
    models = [build_object_model(n, [(img, depth, mask, K, 1.5)]) for n in ("a", "b")]
    shared = SharedQueryFeatures(img, depth, models)
    p, c, raw = (preset(n) for n in ("proposed", "colour_only", "no_white_balance"))
    assert shared.features(p) is shared.features(c)
    assert shared.features(raw) is not shared.features(p)
    for cfg in (p, raw):
        want = query_features(img, depth, models, cfg)[1]
        np.testing.assert_array_equal(shared.of(cfg, "b").hs_bins, want.hs_bins)
    assert (shared.of(p, "a").hs_bins != shared.of(raw, "a").hs_bins).any()


def test_the_tracker_shows_its_frames_as_its_features_see_them():
    """``track.prepared_colour``: the first frame balanced on its own, as detection does;
    a later cast frame brought back towards the first (the crop path's gains, whole
    frame); with white balance off, the frame as it came."""
    from types import SimpleNamespace

    from pfmf.detector.frame_input import prepare_colour
    from pfmf.detector.track import init_state, prepared_colour, track_step

    K, img, depth, model = _warm_stage_model(3)
    for cfg in (preset("proposed"), preset("no_white_balance")):
        state = init_state((60, 40, 40, 40), config=cfg, rng=np.random.default_rng(0),
                           width=160, height=120)
        rng = np.random.default_rng(1)
        state, _ = track_step(state, SimpleNamespace(colour=img, depth=depth, K=K), model,
                              config=cfg, rng=rng)
        np.testing.assert_array_equal(prepared_colour(img, state, cfg),
                                      prepare_colour(img, cfg))
        cast = np.rint(img * np.array([0.15, 0.6, 1.0])).astype(np.uint8)
        state, _ = track_step(state, SimpleNamespace(colour=cast, depth=depth, K=K), model,
                              config=cfg, rng=rng)
        seen = prepared_colour(cast, state, cfg)
        if cfg.frame.white_balance:
            # as close to the first frame's balanced look as the cast's rounding allows
            err = np.abs(seen.astype(int) - prepare_colour(img, cfg).astype(int)).mean()
            assert err < 4 < np.abs(cast.astype(int) - img.astype(int)).mean()
        else:
            np.testing.assert_array_equal(seen, cast)
