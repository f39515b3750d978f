"""Peer trackers on a synthetic sequence: a textured red patch moving over grey noise."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.experiments import metrics, peers

from pfmf.errors import InputError, UnknownNameError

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


_REPEAT = """
import sys
sys.path.insert(0, {here!r})
from test_peers import FACTORIES, _sequence
frames, boxes = _sequence()
tr = FACTORIES[{name!r}]()
tr.init(frames[0], boxes[0])
print([tr.update(f) for f in frames[1:]])
"""


def _fresh_runs(name, n):
    """Box lists of ``n`` runs, each in a fresh process (MIL's sampling state is
    process-wide, so only a fresh process repeats exactly)."""
    import ast
    import subprocess
    import sys
    from pathlib import Path

    code = _REPEAT.format(here=str(Path(__file__).parent), name=name)
    return [ast.literal_eval(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                            text=True, check=True).stdout) for _ in range(n)]


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_peer_tracks_a_moving_patch_and_repeats(name):
    a, b = _fresh_runs(name, 2)
    assert a == b
    _, boxes = _sequence()
    ious = [metrics.iou(box, gt) for box, gt in zip(a, boxes[1:], strict=True)]
    assert metrics.success_rate(ious) >= 0.8, ious


def test_camshift_reports_lost_in_black_frame():
    frames, boxes = _sequence(2)
    tr = peers.CamShiftPeer()
    tr.init(frames[0], boxes[0])
    assert tr.update(np.zeros_like(frames[0])) is None
    assert tr.update(frames[1]) is not None  # picks the target up again


def test_camshift_moves_its_window_with_the_camera():
    # a jump of 60 px between frames: with the window moved by the camera's motion
    # CamShift stays on the patch; the window is kept inside the image
    frames, boxes = _sequence(2)
    img = np.roll(frames[1], 60, axis=1)
    gt = (boxes[1][0] + 60, *boxes[1][1:])
    tr = peers.CamShiftPeer()
    tr.init(frames[0], boxes[0])
    tr.note_camera_motion(np.array([[1.0, 0, 60.0], [0, 1.0, 0], [0, 0, 1.0]]))
    assert metrics.iou(tr.update(img), gt) >= 0.5
    tr.note_camera_motion(np.array([[1.0, 0, 500.0], [0, 1.0, 0], [0, 0, 1.0]]))
    x, y, w, h = tr._window
    assert 0 <= x and x + w <= 160 and (w, h) == tr._window[2:]
    assert not hasattr(peers.OpenCVTrackerPeer("mil", lambda: None), "note_camera_motion")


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
