"""The detection kinds of studies/false_detections.py on hand-made boxes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[2] / "studies" / "false_detections.py"
_spec = importlib.util.spec_from_file_location("false_detections", _PATH)
fd = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fd)


def _d(box, score):
    return {"box": list(box), "score": score}


def test_kinds_follow_the_table1_matching_by_hand():
    own = np.array([[0, 0, 10, 10], [100, 100, 10, 10]], float)
    difficult = np.array([False, True])
    other = np.array([[50, 50, 20, 20]], float)
    dets = [_d((1, 0, 10, 10), 0.7),      # IoU 0.82 with own 0: true
            _d((0, 1, 10, 10), 0.6),      # same box again, own 0 taken: a poor second box
            _d((100, 100, 10, 10), 0.55),  # the difficult instance
            _d((52, 50, 20, 20), 0.52),   # on the other object
            _d((300, 300, 10, 10), 0.51)]  # nowhere
    assert fd.classify(dets, own, difficult, other) == [
        "true", "own, poor box", "difficult", "on another object",
        "background, object present"]
    # the same boxes for an object the scene does not hold
    assert fd.classify(dets[3:], np.zeros((0, 4)), np.zeros(0, bool), other) == [
        "on another object", "background, object absent"]


def test_greedy_by_score_not_by_order():
    own = np.array([[0, 0, 10, 10]], float)
    dets = [_d((0, 2, 10, 10), 0.51), _d((0, 0, 10, 10), 0.9)]  # the better one comes second
    assert fd.classify(dets, own, np.array([False]), np.zeros((0, 4))) == [
        "own, poor box", "true"]
