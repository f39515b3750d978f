"""The extended method's decision: the paper's candidates, vetoed and rescued by the
verifier's probability, recomputed here from the paper's own trace; the depth proposals the
verifier names the object in; and the paper's methods untouched by it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from pfmf.detector import detect as dt
from pfmf.detector.candidates import nms
from pfmf.detector.config import PRESETS, preset, with_overrides
from pfmf.detector.extended import PASSED, detect_extended
from test_detect import SIZES_M, make_frame
from test_detect import models as models  # noqa: F401  (module fixture)

from pfmf.errors import InputError


class FixedVerifier:
    """A verifier whose probability for a box is a fixed function of the box."""

    def __init__(self, p_of_box):
        self.p_of_box = p_of_box
        self.boxes = None

    def score(self, descriptors, object_name):
        return np.array([self.p_of_box(b) for b in self.boxes], float)


def _run(models, name, p_of_box, *, veto=0.05, rescue=0.9, weight=0.5, dark=False):  # noqa: F811
    fr, _, _ = make_frame(np.random.default_rng(3), [(name, 260, 230, 1.1)], dark=dark)
    cfg = with_overrides(preset("extended"), {"verifier.veto": veto, "verifier.rescue": rescue,
                                              "verifier.filter_weight": weight,
                                              "verifier.proposals": False})
    rivals = list(models.values())
    paper, trace = dt.detect(fr, models[name], config=cfg, rng=np.random.default_rng(9),
                             rivals=rivals)
    ver = FixedVerifier(p_of_box)
    ver.boxes = [c.box_xywh for c in trace.candidates]
    dets, etrace = detect_extended(fr, models[name], ver, config=cfg,
                                   rng=np.random.default_rng(9), rivals=rivals)
    return paper, trace, dets, etrace, cfg


@pytest.mark.parametrize("name", list(SIZES_M))
@pytest.mark.parametrize("dark", [False, True])
def test_a_sure_verifier_keeps_every_candidate_and_a_doubting_one_none(models, name, dark):  # noqa: F811
    _, trace, dets, etrace, cfg = _run(models, name, lambda b: 1.0, dark=dark)
    boxes = np.array([c.box_xywh for c in trace.candidates])
    scores = np.sqrt([c.score for c in trace.candidates])  # p = 1: sqrt(p s) = sqrt(s)
    keep = nms(boxes, scores, iou=cfg.candidates.nms_iou)[:cfg.candidates.max_detections]
    assert [d.box_xywh for d in dets] == [tuple(boxes[i]) for i in keep]
    np.testing.assert_allclose([d.score for d in dets], scores[keep])
    _, _, none, etrace0, _ = _run(models, name, lambda b: 0.0, dark=dark)
    assert none == [] and all(c.verdict in ("not verified", "below threshold", "rival", "room")
                              for c in etrace0.candidates)


@pytest.mark.parametrize("name", list(SIZES_M))
def test_veto_and_rescue_follow_the_papers_verdicts(models, name):  # noqa: F811
    """With p = 0.5 a candidate is kept exactly when the paper's decision passed it; with
    rescue 0.4 every candidate is a contender whatever the paper said."""
    paper, trace, dets, etrace, cfg = _run(models, name, lambda b: 0.5)
    passed = [c for c in trace.candidates if c.verdict in PASSED]
    kept = [c.box_xywh for c in passed]
    assert {d.box_xywh for d in dets} <= set(kept)
    assert sorted(d.box_xywh for d in dets) == sorted(d.box_xywh for d in paper)
    assert all(c.verifier_score == 0.5 for c in etrace.candidates)
    _, trace2, dets2, _, _ = _run(models, name, lambda b: 0.5, rescue=0.4)
    boxes = np.array([c.box_xywh for c in trace2.candidates])
    scores = np.sqrt([0.5 * c.score for c in trace2.candidates])
    keep = nms(boxes, scores, iou=cfg.candidates.nms_iou)[:cfg.candidates.max_detections]
    assert [d.box_xywh for d in dets2] == [tuple(boxes[i]) for i in keep]


def test_the_paper_methods_do_not_verify():
    for name, cfg in PRESETS.items():
        assert cfg.verifier.enabled == name.startswith("extended"), name
    # its detection is proposed's with the verifier; the tracker section is its own
    stripped = with_overrides(preset("extended"), {"verifier.enabled": False})
    assert stripped.tracker != preset("proposed").tracker
    assert replace(stripped, tracker=preset("proposed").tracker) == preset("proposed")


def test_extended_needs_its_verifier_enabled(models):  # noqa: F811
    fr, _, _ = make_frame(np.random.default_rng(3), [("stripes", 260, 230, 1.1)])
    with pytest.raises(InputError, match="verifier.enabled"):
        detect_extended(fr, models["stripes"], FixedVerifier(lambda b: 1.0),
                        config=preset("proposed"), rng=np.random.default_rng(0))


@pytest.mark.parametrize("field,value", [("verifier.veto", 1.5), ("verifier.rescue", -0.1),
                                         ("verifier.filter_weight", 2.0),
                                         ("verifier.proposal_min_p", 1.1),
                                         ("verifier.name", "a/b")])
def test_bad_verifier_settings_are_refused(field, value):
    with pytest.raises(InputError, match=field.split(".")[1]):
        with_overrides(preset("extended"), {field: value})


class LookupVerifier:
    """A verifier of classes ``(object, "other", background)`` that knows the descriptors
    of given boxes: each gets its (p_object, p_other); any other descriptor ``default``."""

    def __init__(self, name, table, default):
        self.classes = (name, "other", "background")
        self.table = table  # [(descriptor row, (p_object, p_other))]
        self.default = default

    def probabilities(self, descriptors):
        rows = []
        for d in np.asarray(descriptors):
            hit = [p for row, p in self.table if np.array_equal(row, d)]
            rows.append(hit[0] if hit else self.default)
        out = np.array([[a, b, 1.0 - a - b] for a, b in rows], float)
        return out

    def score(self, descriptors, object_name):
        return self.probabilities(descriptors)[:, self.classes.index(object_name)]


def _with_proposals(models, name, probs, *, filter_p=0.0):  # noqa: F811
    """The extended query with proposals on: the proposals get ``probs(box, true box)``,
    the filter's candidates p = ``filter_p``."""
    from pfmf.detector.extended import frame_evidence
    from pfmf.detector.verifier import describe
    fr, boxes, _ = make_frame(np.random.default_rng(3), [(name, 260, 230, 1.1)])
    truth = boxes[0][1]
    cfg = with_overrides(preset("extended"), {"verifier.rescue": 0.95})
    evidence = frame_evidence(fr, cfg)
    assert len(evidence.proposals), "the object before the wall is proposed"
    table = [(row, probs(b, truth)) for row, b in
             zip(describe(evidence.cues, evidence.proposals), evidence.proposals, strict=True)]
    ver = LookupVerifier(name, table, (filter_p, 0.0))
    _, trace = dt.detect(fr, models[name], config=cfg, rng=np.random.default_rng(9),
                         rivals=list(models.values()))
    dets, etrace = detect_extended(fr, models[name], ver, config=cfg,
                                   rng=np.random.default_rng(9), rivals=list(models.values()),
                                   evidence=evidence)
    return dets, etrace, evidence, truth, [c.box_xywh for c in trace.candidates], cfg


def _iou(a, b):
    from pfmf.detector.candidates import iou_matrix
    return float(iou_matrix(np.array([a], float), np.array([b], float))[0, 0])


@pytest.mark.parametrize("name", list(SIZES_M))
def test_a_proposal_the_verifier_names_is_a_detection(models, name):  # noqa: F811
    """Filter candidates all doubted (p = 0): the detections are proposals named the object
    at p >= proposal_min_p (those on the object), scored sqrt(p min_score)."""
    dets, etrace, evidence, truth, _, cfg = _with_proposals(
        models, name, lambda b, t: (0.8, 0.1) if _iou(b, t) >= 0.5 else (0.1, 0.1))
    assert dets, "the proposal on the object is kept"
    for d in dets:
        assert _iou(d.box_xywh, truth) >= 0.5
        assert d.score == pytest.approx(np.sqrt(0.8 * cfg.min_score_for(name)))
    depth = [c for c in etrace.candidates if c.source == "depth"]
    assert len(depth) == len(evidence.proposals)
    assert all(c.score == 0.0 and c.verifier_score in (0.8, 0.1) for c in depth)


@pytest.mark.parametrize("probs", [(0.65, 0.1), (0.45, 0.5), (0.95, 0.0)],
                         ids=["below min p", "another class first", "sure"])
def test_a_proposal_needs_the_object_first_at_min_p(models, probs):  # noqa: F811
    name = list(SIZES_M)[0]
    dets, etrace, *_ = _with_proposals(models, name, lambda b, t: probs)
    assert bool(dets) == (probs[0] >= 0.7 and probs[0] > probs[1])
    assert all(c.source == "depth" for c in etrace.candidates if c.verdict == "kept")


def test_a_proposal_over_a_kept_filter_detection_adds_nothing(models):  # noqa: F811
    """Every filter candidate sure (p = 1, rescued) and every proposal named: no proposal
    overlapping a filter candidate kept is a detection."""
    name = list(SIZES_M)[0]
    dets, etrace, _, _, _, cfg = _with_proposals(models, name, lambda b, t: (0.8, 0.0),
                                                 filter_p=1.0)
    kept_filter = [c.box_xywh for c in etrace.candidates
                   if c.source == "filter" and c.verdict in ("kept", "over the cap", "overlap")]
    assert kept_filter
    for d in dets:
        if d.box_xywh not in kept_filter:
            assert max(_iou(d.box_xywh, b) for b in kept_filter) < cfg.candidates.nms_iou
