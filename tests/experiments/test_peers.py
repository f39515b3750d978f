"""Peer trackers on a synthetic sequence: a textured red patch moving over grey noise."""

from __future__ import annotations

import numpy as np
import pytest

from detector.errors import InputError, UnknownNameError
from experiments import metrics, peers

FACTORIES, NOTICES = peers.available_peers()


def _sequence(n=15, seed=0):
    rng = np.random.default_rng(seed)
    grey = rng.integers(90, 140, (120, 160, 1))
    bg = np.clip(grey + rng.integers(-6, 7, (120, 160, 3)), 0, 255).astype(np.uint8)
    patch = np.zeros((24, 30, 3), np.uint8)
    patch[..., 2] = 200
    patch[::4, :, 1] = 120  # stripes: texture for MIL/CSRT
    patch[:, ::5, 0] = 80
    frames, boxes = [], []
    for t in range(n):
        x, y = 30 + 3 * t, 40 + t
        img = bg.copy()
        img[y:y + 24, x:x + 30] = patch
        frames.append(img)
        boxes.append((x, y, 30, 24))
    return frames, boxes


def test_mil_and_camshift_are_always_there():
    assert {"camshift", "mil"} <= set(FACTORIES)
    for name in ("csrt", "kcf"):
        assert (name in FACTORIES) != any(name in n for n in NOTICES)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_peer_tracks_a_moving_patch(name):
    frames, boxes = _sequence()
    tr = FACTORIES[name]()
    tr.init(frames[0], boxes[0])
    ious = [metrics.iou(tr.update(f), b) for f, b in zip(frames[1:], boxes[1:], strict=True)]
    assert metrics.success_rate(ious) >= 0.8, ious


def test_camshift_reports_lost_in_black_frame():
    frames, boxes = _sequence(2)
    tr = peers.CamShiftPeer()
    tr.init(frames[0], boxes[0])
    assert tr.update(np.zeros_like(frames[0])) is None
    assert tr.update(frames[1]) is not None  # picks the target up again


def test_frame_objects_are_accepted():
    class F:
        def __init__(self, c):
            self.colour = c

    frames, boxes = _sequence(2)
    tr = peers.CamShiftPeer()
    tr.init(F(frames[0]), boxes[0])
    assert tr.update(F(frames[1])) is not None


def test_bad_input():
    frames, boxes = _sequence(1)
    with pytest.raises(InputError, match="uint8"):
        peers.CamShiftPeer().init(frames[0].astype(np.float32), boxes[0])
    with pytest.raises(InputError, match="w, h > 0"):
        peers.CamShiftPeer().init(frames[0], (0, 0, 0, 5))
    with pytest.raises(InputError, match="before init"):
        peers.CamShiftPeer().update(frames[0])
    with pytest.raises(UnknownNameError, match="camshift"):
        peers.available_peers(("meanshift",))
