"""The tracker's grey template: the correlation against a brute force, its invariance to the
light's gain and offset, the running template by hand, and the template in the tracker."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pfmf.detector import template as tm
from pfmf.detector.config import preset, with_overrides
from test_detect import iou
from test_detect import models as models  # noqa: F401  (module fixture)
from test_track import sequence, tracked

from pfmf.errors import InputError


def _image(seed=0, shape=(60, 80)):
    rng = np.random.default_rng(seed)
    img = rng.uniform(0, 255, size=shape).astype(np.float32)
    return tm.grey(np.repeat(img.astype(np.uint8)[:, :, None], 3, axis=2))


def _ncc_brute(img, tmpl, cx, cy):
    """Pearson correlation of ``tmpl`` with the window of ``img`` centred at (cx, cy)."""
    th, tw = tmpl.shape
    x0, y0 = int(round(cx - tw / 2)), int(round(cy - th / 2))
    win = img[y0:y0 + th, x0:x0 + tw].astype(np.float64).ravel()
    t = tmpl.astype(np.float64).ravel()
    return float(np.corrcoef(win, t)[0, 1])


def test_correlation_matches_a_brute_force():
    img = _image(1)
    tmpl = img[20:36, 30:54].copy()  # 24 x 16, centred at (42, 28)
    xy = np.array([[42.0, 28.0], [40.0, 30.0], [25.0, 15.0], [60.0, 45.0]])
    got = tm.correlation_at(img, tmpl, xy)
    want = [_ncc_brute(img, tmpl, x, y) for x, y in xy]
    np.testing.assert_allclose(got, want, atol=1e-4)
    assert got[0] == pytest.approx(1.0, abs=1e-5) and got[1:].max() < 0.5


@pytest.mark.parametrize("gain, offset", [(0.05, 0.0), (0.05, 3.0), (3.0, -40.0)])
def test_correlation_ignores_the_light_level(gain, offset):
    """The coefficient of a template taken in normal light, on the same image scaled by a
    gain and shifted (a dim frame), is unchanged."""
    img = _image(2)
    tmpl = img[10:40, 20:50].copy()
    xy = np.array([[35.0, 25.0], [30.0, 30.0], [50.0, 40.0]])
    np.testing.assert_allclose(tm.correlation_at(img * gain + offset, tmpl, xy),
                               tm.correlation_at(img, tmpl, xy), atol=2e-4)


@pytest.mark.parametrize("shape", [(80, 60), (130, 100), (45, 90)])
def test_large_templates_are_correlated_at_a_reduced_scale(shape):
    """A template longer than MAX_SIDE_PX: the coefficients, read off the shrunk map,
    follow the full-size brute force, and the best of a dense set of positions lies within
    a shrunk pixel of the template's own place."""
    th, tw = shape
    rng = np.random.default_rng(th)
    base = rng.uniform(0, 255, size=(th // 8 + 20, tw // 8 + 30)).astype(np.float32)
    img = cv2.resize(base, None, fx=8, fy=8, interpolation=cv2.INTER_CUBIC)  # smooth
    img = img[: th + 90, : tw + 110].copy()
    y0, x0 = 37, 51
    tmpl = img[y0:y0 + th, x0:x0 + tw].copy()
    cx, cy = x0 + tw / 2, y0 + th / 2
    xy = np.array([[cx, cy], [cx + 9, cy - 5], [cx - 20, cy + 14], [cx + 33, cy + 21]])
    got = tm.correlation_at(img, tmpl, xy)
    want = [_ncc_brute(img, tmpl, x, y) for x, y in xy]
    np.testing.assert_allclose(got, want, atol=0.1)  # grids of the shrunk map and the
    # template need not align: a shrunk pixel of misregistration costs the peak up to 0.1
    gx, gy = np.meshgrid(np.arange(cx - 30, cx + 31), np.arange(cy - 30, cy + 31))
    dense = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.float64)
    best = dense[np.argmax(tm.correlation_at(img, tmpl, dense))]
    step = max(th, tw) / tm.MAX_SIDE_PX
    assert np.abs(best - [cx, cy]).max() <= step + 1


def test_positions_outside_take_the_nearest_inside():
    img = _image(3)
    tmpl = img[0:20, 0:20].copy()
    got = tm.correlation_at(img, tmpl, np.array([[-30.0, -30.0], [10.0, 10.0]]))
    assert got[0] == pytest.approx(got[1]) and got[1] == pytest.approx(1.0, abs=1e-5)


def test_no_term_for_flat_small_or_oversized_templates():
    img = _image(4)
    xy = np.array([[30.0, 30.0]])
    assert tm.correlation_at(img, np.full((10, 10), 7.0, np.float32), xy) is None
    assert tm.correlation_at(img, img[:3, :3].copy(), xy) is None
    assert tm.correlation_at(img, np.ones((70, 10), np.float32) * np.arange(10), xy) is None


def test_patch_inside_only():
    img = _image(5)
    np.testing.assert_array_equal(tm.patch(img, (5, 6, 10, 12)), img[6:18, 5:15])
    assert tm.patch(img, (-1, 0, 10, 10)) is None
    assert tm.patch(img, (75, 0, 10, 10)) is None
    assert tm.patch(img, (0, 0, 3, 10)) is None


def test_blend_by_hand():
    old = np.full((4, 6), 10.0, np.float32)
    new = np.full((8, 12), 20.0, np.float32)
    out = tm.blend(old, new, 0.25)
    assert out.shape == (4, 6)  # the template keeps its first resolution
    np.testing.assert_allclose(out, 12.5)
    assert tm.blend(None, new, 0.25) is new and tm.blend(old, None, 0.25) is old
    assert tm.blend(old, new, 0.0) is old


def _grey(colour):
    """The frame's grey, smoothed at 1 px, by OpenCV directly."""
    g = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY).astype(np.float32)
    return cv2.GaussianBlur(g, (0, 0), 1.0)


@pytest.mark.parametrize("rate", [0.0, 0.3])  # 0: the default
def test_tracker_template_is_the_running_patch(models, rate):
    """The state's template after each frame is (1 - a) T + a P, P the grey under the frame's
    reported box, recomputed here from the whole frame and brought to T's size; T starts as
    the grey under the initial box in the first frame and keeps that size; a miss leaves it
    as it was (at rate 0 it stays the first frame's throughout)."""
    cfg = with_overrides(preset("proposed"), {"tracker.template_weight": 2.0,
                                              "tracker.template_rate": rate})
    frames, boxes = sequence(6, 6, step=(4, 1), absent=(3,))
    x, y, w, h = boxes[0]
    want = _grey(frames[0].colour)[y:y + h, x:x + w].astype(np.float64)
    for i, (fr, (state, r)) in enumerate(zip(frames, tracked(models["stripes"], cfg, frames,
                                                              boxes[0]), strict=True)):
        assert (r.score < cfg.tracker.lost_score) == (i == 3)
        if i != 3:
            assert iou(r.box_xywh, boxes[i]) >= 0.5
            bx, by, bw, bh = r.box_xywh
            now = _grey(fr.colour)[by:by + bh, bx:bx + bw]
            shrink = bw * bh > w * h
            now = cv2.resize(now, (w, h), interpolation=cv2.INTER_AREA if shrink
                             else cv2.INTER_LINEAR)
            want = (1 - rate) * want + rate * now
        assert state.template.shape == (h, w)
        np.testing.assert_allclose(state.template, want, atol=1e-3)


def test_template_off_keeps_none(models):
    off = with_overrides(preset("proposed"), {"tracker.template_weight": 0.0})
    frames, boxes = sequence(7, 3)
    for state, r in tracked(models["stripes"], off, frames, boxes[0]):
        assert state.template is None and r.template_ncc is None


def test_template_fit_is_reported(models):
    """Each step reports how well the template fits where the particles look (their
    posterior mean; they spread about the box, so below 1 even on the first frame, which the
    template is cut from): high while the target is followed, near 0 on the frame it is
    missing from (frame 4 is the step that finds it again)."""
    cfg = preset("proposed")
    frames, boxes = sequence(6, 6, step=(4, 1), absent=(3,))
    fits = [r.template_ncc for _, r in tracked(models["stripes"], cfg, frames, boxes[0])]
    assert all(isinstance(v, float) and -1.0 <= v <= 1.0 for v in fits)
    assert min(fits[i] for i in (0, 1, 2, 5)) > 0.8
    assert abs(fits[3]) < 0.3


@pytest.mark.parametrize("bad", [{"tracker.template_weight": -1.0},
                                 {"tracker.template_rate": 1.5},
                                 {"tracker.template_rate": -0.1}])
def test_template_options_are_checked(bad):
    with pytest.raises(InputError, match="template_"):
        with_overrides(preset("proposed"), bad)

