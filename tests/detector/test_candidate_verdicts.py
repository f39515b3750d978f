"""What became of each candidate (``Candidate.verdict``), recomputed here from the trace: the
kept ones are exactly the detections, in order; below the threshold exactly those scoring
under it; an overlap covers a better candidate above the threshold; the rival and room
checks name the candidates they drop; the cap names the survivors beyond it. On the
synthetic frames of ``test_detect``."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector import detect as dt
from pfmf.detector.candidates import VERDICTS
from pfmf.detector.config import preset, with_overrides
from test_detect import SIZES_M, iou, make_frame
from test_detect import models as models  # noqa: F401  (module fixture)
from test_room_bank_check import _bank_at


def _check_consistent(dets, trace, config, name):
    cands = trace.candidates
    assert cands and all(c.verdict in VERDICTS for c in cands)
    kept = [c for c in cands if c.verdict == "kept"]
    assert sorted((c.box_xywh, c.score) for c in kept) == sorted(
        (d.box_xywh, d.score) for d in dets)
    floor = config.min_score_for(name)
    assert [c.verdict == "below threshold" for c in cands] == [c.score < floor for c in cands]
    above = [c for c in cands if c.verdict != "below threshold"]
    for c in above:
        if c.verdict == "overlap":
            assert any(o is not c and o.score >= c.score and o.verdict != "overlap"
                       and iou(o.box_xywh, c.box_xywh) > config.candidates.nms_iou for o in above)
    capped = [c for c in cands if c.verdict == "over the cap"]
    assert not capped or len(kept) == config.candidates.max_detections
    assert all(c.score <= min(k.score for k in kept) for c in capped)


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
@pytest.mark.parametrize("name", list(SIZES_M))
def test_verdicts_follow_the_steps(models, name, method):
    fr, boxes, _ = make_frame(np.random.default_rng(3), [(name, 260, 230, 1.1)])
    m = models[name]
    every = with_overrides(preset(method), {"candidates.min_score": 0.0})
    dets, trace = dt.detect(fr, m, config=every, rng=np.random.default_rng(0))
    _check_consistent(dets, trace, every, name)
    # a threshold between the candidates' scores: those below it say so
    scores = sorted(c.score for c in trace.candidates)
    mid = with_overrides(preset(method), {"candidates.min_score": float(np.median(scores)) + 1e-9})
    dets, trace = dt.detect(fr, m, config=mid, rng=np.random.default_rng(0))
    _check_consistent(dets, trace, mid, name)
    assert any(c.verdict == "below threshold" for c in trace.candidates)
    # one detection at most: the other survivors are over the cap
    one = with_overrides(every, {"candidates.max_detections": 1})
    dets, trace = dt.detect(fr, m, config=one, rng=np.random.default_rng(0))
    _check_consistent(dets, trace, one, name)
    assert len(dets) == 1
    # the room bank holding the best candidate's own window: that candidate is the room's
    best = max(trace.candidates, key=lambda c: iou(c.box_xywh, boxes[0][1]))
    room = _bank_at(fr, m, [best.centre_xy], every)
    dets, trace = dt.detect(fr, m, config=every, rng=np.random.default_rng(0), room=room)
    _check_consistent(dets, trace, every, name)
    assert next(c for c in trace.candidates if c.centre_xy == best.centre_xy).verdict == "room"


def test_a_rival_names_the_candidate_it_takes(models):
    """The absent checks' candidate on the stripes (``test_detect_candidates``) is the
    rival's; without rivals it is kept."""
    fr, boxes, _ = make_frame(np.random.default_rng(10), [("stripes", 250, 220, 1.0)])
    box = boxes[0][1]
    cfg = with_overrides(preset("proposed"), {"candidates.min_score": 0.0,
                                              "candidates.rival_margin": 0.0})
    for rivals, want in ((None, "kept"), ([models["stripes"]], "rival")):
        dets, trace = dt.detect(fr, models["checks"], config=cfg,
                                rng=np.random.default_rng(0), rivals=rivals)
        _check_consistent(dets, trace, cfg, "checks")
        on = [c for c in trace.candidates if iou(c.box_xywh, box) > 0.3
              and c.verdict not in ("overlap", "below threshold")]
        assert on and all(c.verdict == want for c in on)
