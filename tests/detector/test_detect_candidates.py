"""Candidates and detections on synthetic frames (those of ``test_detect``): several
instances of one object, several objects in one scene, turned objects, absent objects,
per-object score thresholds, and rival models that fit a region better."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector import candidates, frame_input
from pfmf.detector import detect as dt
from pfmf.detector.config import preset, with_overrides
from test_detect import SIZES_M, K, best_iou, iou, make_frame
from test_detect import models as models  # noqa: F401  (module fixture)

from pfmf.errors import InputError


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
def test_several_instances_of_one_object(models, method):
    fr, boxes, _ = make_frame(np.random.default_rng(2), [("stripes", 170, 160, 1.2),
                                                         ("stripes", 470, 320, 0.9)])
    dets, _ = dt.detect(fr, models["stripes"], config=preset(method),
                        rng=np.random.default_rng(0))
    for _, box in boxes:
        assert best_iou(dets, box, "stripes") >= 0.5, (dets, boxes)


def test_several_objects_in_one_scene(models):
    fr, boxes, _ = make_frame(np.random.default_rng(3), [("stripes", 170, 300, 1.0),
                                                         ("checks", 460, 180, 1.3)])
    dets, traces = dt.detect_many(fr, models, config=preset("proposed"),
                                  rng=np.random.default_rng(0))
    assert set(traces) == set(SIZES_M)
    for name, box in boxes:
        assert best_iou(dets, box, name) >= 0.5, (name, dets)
    wrong = [d for d in dets if all(iou(d.box_xywh, b) < 0.3 for n, b in boxes if n == d.object)]
    assert not wrong


def test_a_turned_object_gets_a_turned_box(models):
    fr, boxes, _ = make_frame(np.random.default_rng(9), [("checks", 300, 240, 1.0, True)])
    box = boxes[0][1]
    got = {}
    for shapes in (True, False):
        cfg = with_overrides(preset("proposed"), {"candidates.box_shapes": shapes})
        _, tr = dt.detect(fr, models["checks"], config=cfg, rng=np.random.default_rng(0))
        got[shapes] = max(tr.candidates, key=lambda c: iou(c.box_xywh, box))
    assert got[True].box_xywh[3] > got[True].box_xywh[2]  # taller than wide, as placed
    assert iou(got[True].box_xywh, box) >= 0.5 > iou(got[False].box_xywh, box)


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
def test_absent_object_scores_below_a_present_one(models, method):
    fr, _, _ = make_frame(np.random.default_rng(10), [("stripes", 250, 220, 1.0)])
    cfg = preset(method)
    best = {}
    for name in SIZES_M:
        _, tr = dt.detect(fr, models[name], config=cfg, rng=np.random.default_rng(0))
        best[name] = max((c.score for c in tr.candidates), default=0.0)
    assert best["stripes"] >= cfg.candidates.min_score
    # (the absent checks' best box lies on the stripes, whose dome depth and edges it shares;
    # the census smoothing of the models, sigma 1.5, narrows the gap from 0.17 to 0.14 here)
    assert best["stripes"] > best["checks"] + 0.12


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
def test_an_object_threshold_drops_only_that_objects_weaker_detections(models, method):
    fr, boxes, _ = make_frame(np.random.default_rng(2), [("stripes", 170, 160, 1.2),
                                                         ("stripes", 470, 320, 0.9)])
    cfg = preset(method)
    dets, _ = dt.detect(fr, models["stripes"], config=cfg, rng=np.random.default_rng(0))
    scores = sorted(d.score for d in dets)
    assert len(scores) >= 2 and scores[0] < scores[-1]
    cut = (scores[0] + scores[-1]) / 2
    raised, _ = dt.detect(fr, models["stripes"], rng=np.random.default_rng(0),
                          config=with_overrides(cfg, {"calibration.object_min_scores":
                                                      (("stripes", cut),)}))
    assert [d.score for d in raised] == [d.score for d in dets if d.score >= cut]
    other, _ = dt.detect(fr, models["stripes"], rng=np.random.default_rng(0),
                         config=with_overrides(cfg, {"calibration.object_min_scores":
                                                     (("checks", 0.99),)}))
    assert [(d.box_xywh, d.score) for d in other] == [(d.box_xywh, d.score) for d in dets]


def _run_with_rivals(models, fr, name, rivals, config):
    return dt.detect(fr, models[name], config=config, rng=np.random.default_rng(0),
                     rivals=rivals)[0]


def test_a_rival_that_fits_better_removes_the_detection(models):
    """Only the stripes in the frame: with the margin at 0 and every candidate kept, the
    absent checks' detection on the stripes (whose dome depth and edges it shares) goes once
    the stripes model is a rival, which fits there better; the stripes keep theirs against
    the checks as a rival."""
    fr, boxes, _ = make_frame(np.random.default_rng(10), [("stripes", 250, 220, 1.0)])
    box = boxes[0][1]
    cfg = with_overrides(preset("proposed"), {"candidates.min_score": 0.0,
                                              "candidates.rival_margin": 0.0})
    alone = _run_with_rivals(models, fr, "checks", None, cfg)
    assert any(iou(d.box_xywh, box) > 0.3 for d in alone)  # the absent object "found"
    checked = _run_with_rivals(models, fr, "checks", [models["stripes"], models["checks"]],
                               cfg)  # the queried model itself is skipped among the rivals
    assert not any(iou(d.box_xywh, box) > 0.3 for d in checked), checked
    kept = _run_with_rivals(models, fr, "stripes", [models["checks"]], cfg)
    assert best_iou(kept, box, "stripes") >= 0.5


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
def test_no_margin_or_one_no_fit_reaches_changes_nothing(models, method):
    fr, _, _ = make_frame(np.random.default_rng(10), [("stripes", 250, 220, 1.0)])
    cfg = with_overrides(preset(method), {"candidates.min_score": 0.0})
    alone = _run_with_rivals(models, fr, "checks", None, cfg)
    assert alone
    for loose in (with_overrides(cfg, {"candidates.rival_margin": 1e9}),
                  with_overrides(cfg, {"candidates.rival_margin": None})):
        assert _run_with_rivals(models, fr, "checks", [models["stripes"]], loose) == alone


def test_fits_at_is_the_log_of_the_detection_score(models):
    """The rival check's fit: the weight-normalised eq. 3 exponent, i.e. the log of
    ``detection_score`` of the same distances (each model with its own window)."""
    from pfmf.detector import likelihood as lk

    fr, _, _ = make_frame(np.random.default_rng(4), [("stripes", 250, 220, 1.0)])
    cfg = preset("proposed")
    xy = np.array([[250.0, 220.0], [100.0, 400.0], [500.0, 120.0]])
    weights = {"colour": 0.4, "texture": 1.0, "depth": 0.7}
    pairs = [(m, frame_input.frame_features(fr.colour, fr.depth, m)) for m in models.values()]
    fits = dt.fits_at(pairs, fr.depth, K, xy, weights, cfg)
    assert fits.shape == (len(models), 3)
    for (m, ff), row in zip(pairs, fits, strict=True):
        ev = lk.evaluate(ff, fr.depth, K, m, lk.references(m, cfg.likelihood.features), xy, cfg)
        want = np.log(candidates.detection_score(ev.distances, weights, cfg.likelihood.lambdas))
        np.testing.assert_allclose(row, want, rtol=1e-9, atol=1e-12)
    with pytest.raises(InputError, match="rival_margin"):
        with_overrides(cfg, {"candidates.rival_margin": -0.1})
