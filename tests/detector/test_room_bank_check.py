"""The room as one more rival (``detector.room``): the bank's fit against OpenCV's
Bhattacharyya distance, and the detector dropping a candidate its object's room bank fits
better than its model, on the synthetic frames of ``test_detect``."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pfmf.detector import detect as dt
from pfmf.detector import frame_input
from pfmf.detector.cct import N_CCT
from pfmf.detector.config import FEATURES, preset, with_overrides
from pfmf.detector.features import N_HS
from pfmf.detector.room import RoomBank, room_fits, stack_banks, window_readings
from test_detect import SIZES_M, K, best_iou, iou, make_frame
from test_detect import models as models  # noqa: F401  (module fixture)

from pfmf.errors import InputError

WIDTHS = {"colour": N_HS, "texture": N_CCT, "depth": 9}


def _hists(rng, n, features, *, sparse=0.7):
    out = {}
    for f in features:
        h = rng.random((n, WIDTHS[f])) * (rng.random((n, WIDTHS[f])) > sparse)
        h[:, 0] += 1e-3  # no empty row
        out[f] = (h / h.sum(axis=1, keepdims=True)).astype(np.float32)
    return out


@pytest.mark.parametrize("method", ["proposed", "colour_only", "texture_only"])
@pytest.mark.parametrize("weights", [{"colour": 1.0, "texture": 1.0, "depth": 1.0},
                                     {"colour": 0.05, "texture": 0.6, "depth": 1.0}])
def test_room_fit_is_the_best_window_by_opencv_bhattacharyya(method, weights):
    cfg = preset(method)
    rng = np.random.default_rng(1)
    wins = _hists(rng, 5, FEATURES)
    bank = RoomBank("obj", _hists(rng, 7, FEATURES), np.array([f"normal/{i:03d}"
                                                                for i in range(7)]))
    got = room_fits(wins, bank, weights, cfg)
    wsum = sum(weights[f] for f in cfg.likelihood.features)
    for n in range(5):
        fits = []
        for b in range(7):
            e = sum(weights[f] * cfg.likelihood.lambdas[f] * cv2.compareHist(
                wins[f][n], bank.histograms[f][b], cv2.HISTCMP_BHATTACHARYYA) ** 2
                for f in cfg.likelihood.features)
            fits.append(-e / wsum)
        assert got[n] == pytest.approx(max(fits), abs=1e-5)


def test_an_empty_bank_fits_nothing_and_a_bank_is_checked():
    rng = np.random.default_rng(2)
    wins = _hists(rng, 3, FEATURES)
    bank = RoomBank("obj", _hists(rng, 2, FEATURES), np.array(["normal/000", "normal/001"]))
    left = bank.without("000")
    assert len(left) == 1 and left.sources.tolist() == ["normal/001"]
    np.testing.assert_array_equal(left.histograms["texture"], bank.histograms["texture"][1:])
    assert len(bank.without("002")) == 2
    # one scene rendered in two lights: its windows go together
    lit = RoomBank("obj", _hists(rng, 3, ("colour",)),
                   np.array(["normal/001", "dark/001", "dark/010"]))
    assert lit.without("001").sources.tolist() == ["dark/010"]
    empty = left.without("001")
    assert len(empty) == 0
    assert np.all(room_fits(wins, empty, dict.fromkeys(FEATURES, 1.0), preset("proposed"))
                  == -np.inf)
    with pytest.raises(InputError, match="valid features: colour, texture, depth"):
        RoomBank("obj", {"shape": np.zeros((2, 3))}, np.array(["a", "b"]))
    with pytest.raises(InputError, match=r"colour must be \(2, M\)"):
        RoomBank("obj", {"colour": np.zeros((3, N_HS))}, np.array(["a", "b"]))
    colour_bank = RoomBank("obj", {"colour": bank.histograms["colour"]}, bank.sources)
    with pytest.raises(InputError, match="no texture windows"):
        room_fits(wins, colour_bank, dict.fromkeys(FEATURES, 1.0), preset("proposed"))
    with pytest.raises(InputError, match="room_margin"):
        with_overrides(preset("proposed"), {"candidates.room_margin": -0.1})
    assert stack_banks("obj", [("normal/000", {"colour": np.zeros((0, N_HS))})],
                       ("colour",)) is None


def _bank_at(fr, model, xy, cfg, source="normal/900"):
    ff = frame_input.query_features(fr.colour, fr.depth, [model], cfg)[0]
    _, hists = window_readings(ff, fr.depth, K, model, np.asarray(xy, float), cfg)
    return stack_banks(model.name, [(source, hists)], cfg.likelihood.features)


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
@pytest.mark.parametrize("name", list(SIZES_M))
def test_a_room_window_that_fits_better_removes_the_detection(models, name, method):
    """A bank holding the detection's own window (fit 0: distance 0) removes it; a bank of
    background windows of a frame without the object leaves it; no margin, or an empty
    bank, changes nothing."""
    fr, boxes, _ = make_frame(np.random.default_rng(3), [(name, 260, 230, 1.1)])
    box = boxes[0][1]
    cfg = with_overrides(preset(method), {"candidates.min_score": 0.0})
    m = models[name]

    def run(config, room):
        return dt.detect(fr, m, config=config, rng=np.random.default_rng(0), room=room)

    alone, trace = run(cfg, None)
    assert best_iou(alone, box, name) >= 0.5
    hit = next(c for c in trace.candidates if c.box_xywh == max(
        alone, key=lambda d: iou(d.box_xywh, box)).box_xywh)
    own = _bank_at(fr, m, [hit.centre_xy], cfg)
    checked, _ = run(cfg, own)
    assert best_iou(checked, box, name) < 0.5, checked
    assert run(with_overrides(cfg, {"candidates.room_margin": None}), own)[0] == alone
    assert run(cfg, own.without("900"))[0] == alone
    # the room: windows of a frame without the object, on a grid over it
    empty, _, _ = make_frame(np.random.default_rng(4), [])
    grid = np.stack(np.meshgrid(np.arange(60, 640, 80), np.arange(60, 480, 80)), -1)
    room = _bank_at(empty, m, grid.reshape(-1, 2), cfg)
    assert len(room) == grid.shape[0] * grid.shape[1]
    kept, _ = run(cfg, room)
    assert best_iou(kept, box, name) >= 0.5


def test_detect_many_checks_each_object_against_its_own_bank(models):
    fr, boxes, _ = make_frame(np.random.default_rng(5), [("stripes", 180, 200, 1.1),
                                                         ("checks", 470, 300, 1.0)])
    cfg = with_overrides(preset("proposed"), {"candidates.min_score": 0.0})
    ms = list(models.values())
    dets, traces = dt.detect_many(fr, ms, config=cfg, rng=np.random.default_rng(0))
    truth = dict(boxes)
    for n in truth:
        assert best_iou(dets, truth[n], n) >= 0.5
    cand = max(traces["checks"].candidates, key=lambda c: iou(c.box_xywh, truth["checks"]))
    rooms = {"checks": _bank_at(fr, models["checks"], [cand.centre_xy], cfg)}
    after, _ = dt.detect_many(fr, ms, config=cfg, rng=np.random.default_rng(0), rooms=rooms)
    assert best_iou(after, truth["checks"], "checks") < 0.5
    assert best_iou(after, truth["stripes"], "stripes") >= 0.5
