"""The box-tightness figures of studies/tracker_sweeps.py on hand-made boxes."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[2] / "studies" / "tracker_sweeps.py"
_spec = importlib.util.spec_from_file_location("tracker_sweeps", _PATH)
ts = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ts)


def test_a_shifted_box_loses_by_its_centre_only():
    # (0, 0, 10, 10) against (5, 0, 10, 10): overlap 50 of 150; moved onto the true centre
    # it is the true box; the true size at its own centre is itself
    t = ts.tightness([(0, 0, 10, 10)], [(5, 0, 10, 10)])
    assert t["frames"] == 1
    assert t["iou"] == pytest.approx(1 / 3) and t["size"] == pytest.approx(1.0)
    assert t["centre"] == pytest.approx(1 / 3)


def test_a_wide_box_loses_by_its_size_and_centre():
    # (0, 0, 20, 10) against (0, 0, 10, 10): IoU 100 / 200; at the true centre (5, 5) it is
    # (-5, 0, 20, 10): 100 / 200; the true size at its centre (10, 5) is (5, 0, 10, 10): 1/3
    t = ts.tightness([(0, 0, 20, 10)], [(0, 0, 10, 10)])
    assert t["iou"] == pytest.approx(0.5) and t["size"] == pytest.approx(0.5)
    assert t["centre"] == pytest.approx(1 / 3)


def test_only_frames_where_the_box_overlaps_count():
    boxes = [(0, 0, 10, 10), None, (100, 100, 10, 10), (0, 0, 10, 10)]
    gts = [(0, 0, 10, 10), (0, 0, 10, 10), (0, 0, 10, 10), None]
    t = ts.tightness(boxes, gts)
    assert t == {"iou": 1.0, "size": 1.0, "centre": 1.0, "frames": 1}
    empty = ts.tightness([None], [(0, 0, 10, 10)])
    assert empty["frames"] == 0 and math.isnan(empty["iou"])
