"""The target kinds of studies/target_verdicts.py on hand-made boxes."""

from __future__ import annotations

import importlib.util
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "studies" / "target_verdicts.py"
_spec = importlib.util.spec_from_file_location("target_verdicts", _PATH)
tv = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tv)


def _c(box, score, verdict):
    return {"box": list(box), "score": score, "verdict": verdict}


def test_a_kept_candidate_on_the_box_wins_over_better_dropped_ones():
    boxes = np.array([[0, 0, 10, 10]], float)
    cands = [_c((0, 0, 10, 10), 0.9, "rival"), _c((1, 0, 10, 10), 0.6, "kept")]
    assert tv.classify_targets(boxes, cands) == ["kept"]


@pytest.mark.parametrize("verdict", tv.DROPS)
def test_the_best_scoring_candidate_on_the_box_names_the_step(verdict):
    boxes = np.array([[0, 0, 10, 10]], float)
    cands = [_c((0, 1, 10, 10), 0.45, "below threshold"), _c((1, 0, 10, 10), 0.7, verdict),
             _c((50, 50, 10, 10), 0.95, "kept")]  # kept, but elsewhere
    assert tv.classify_targets(boxes, cands) == [verdict]


def test_box_off_and_not_found_by_the_best_overlap():
    boxes = np.array([[0, 0, 10, 10], [100, 100, 10, 10], [200, 200, 10, 10]], float)
    # IoU of (0, 0, 10, 20) with the first box: 100 / 200 = 0.5 -> on it
    # IoU of (100, 100, 10, 30) with the second: 100 / 300 = 0.33 -> off
    # IoU of (200, 200, 10, 50) with the third: 100 / 500 = 0.2 -> not found
    cands = [_c((0, 0, 10, 20), 0.6, "kept"), _c((100, 100, 10, 30), 0.6, "kept"),
             _c((200, 200, 10, 50), 0.6, "kept")]
    assert tv.classify_targets(boxes, cands) == ["kept", "box off", "not found"]
    assert tv.classify_targets(boxes, []) == ["not found"] * 3
    assert tv.classify_targets(np.zeros((0, 4)), cands) == []


def test_false_kept_counts_kept_candidates_on_no_true_box():
    boxes = np.array([[0, 0, 10, 10]], float)
    cands = [_c((0, 0, 10, 10), 0.9, "kept"), _c((40, 40, 10, 10), 0.8, "kept"),
             _c((80, 80, 10, 10), 0.7, "room")]
    assert tv.false_kept(boxes, cands) == 1
    assert tv.false_kept(np.zeros((0, 4)), cands) == 2
    assert tv.false_kept(boxes, cands[2:]) == 0


def test_tally_leaves_difficult_boxes_out_both_ways():
    gt = {("normal", "000"): {"ball": (np.array([[0, 0, 10, 10], [50, 50, 10, 10]], float),
                                       np.array([False, True]))}}
    recs = [{"condition": "normal", "scene": "000", "method": "proposed", "object": "ball",
             "candidates": [_c((50, 50, 10, 10), 0.9, "kept"), _c((0, 0, 10, 10), 0.4,
                                                                  "below threshold")]},
            {"condition": "normal", "scene": "000", "method": "proposed", "object": "cup",
             "candidates": [_c((20, 20, 10, 10), 0.6, "kept")]}]
    got = tv.tally(recs, gt)[("normal", "proposed")]
    # the difficult instance is no target, and the box kept on it is no false detection
    assert got == Counter({"below threshold": 1, "false kept": 1,
                           "false kept, object absent": 1})
    md = tv.markdown(tv.tally(recs, gt), "proposed")
    assert "| normal | 1 | 0 | 1 |" in md
