"""Which calibration detections become room windows (``experiments.calibration.room_banks``):
worked out by hand on made-up records and ground truth."""

from __future__ import annotations

import numpy as np
from pfmf.experiments.calibration.room_banks import room_windows


def _rec(scene, obj, *boxes, method="proposed"):
    return {"condition": "normal", "scene": scene, "method": method, "object": obj,
            "detections": [{"box": list(b), "score": 0.4} for b in boxes]}


def test_room_windows_are_absent_objects_off_every_true_box():
    truth = {("normal", "000"): {"cup": (np.array([[100.0, 100, 40, 40]]), np.array([False])),
                                 "car": (np.array([[300.0, 200, 60, 30]]), np.array([True]))},
             ("normal", "001"): {}}
    records = [
        # the cup is in scene 000: none of its detections is a room window
        _rec("000", "cup", (10, 10, 20, 20)),
        # the box: on the cup (IoU 1296 / 1904), on the difficult car (IoU 600 / 1800),
        # off both, and beside the cup (below)
        _rec("000", "box", (104, 104, 40, 40), (300, 200, 20, 30), (500, 400, 20, 10),
             (130, 130, 20, 20)),
        _rec("001", "box", (0, 0, 10, 10), method="colour_only"),
        _rec("001", "tea"),  # nothing detected
    ]
    got = room_windows(records, truth)
    assert set(got) == {("normal", "000"), ("normal", "001")}
    # (130, 130, 20, 20) overlaps the cup on 10 x 10: IoU 100 / (1600 + 400 - 100) < 0.1
    assert got[("normal", "000")] == [("proposed", "box", ((510.0, 405.0), (140.0, 140.0)))]
    assert got[("normal", "001")] == [("colour_only", "box", ((5.0, 5.0),))]
