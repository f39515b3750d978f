"""Ego-motion: the pure-rotation homography against projecting 3D points with the
intrinsics before and after a known turn, and the tracker's camera-motion hook."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from pfmf.detector.config import preset
from pfmf.detector.ego_motion import apply_homography, check_homography, rotation_homography
from pfmf.detector.track import Tracker
from test_detect import K, iou  # noqa: F401  (the synthetic frames' intrinsics)
from test_detect import models as models  # noqa: F401  (module fixture)
from test_track import sequence

from pfmf.errors import InputError

K_RIG = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


def _rot(axis, deg):
    return cv2.Rodrigues(np.asarray(axis, float) * math.radians(deg))[0]


def _project(points_world, R_world_cam, centre):
    """Pixels of world points seen by a camera at ``centre`` with camera-to-world rotation
    ``R_world_cam`` (OpenCV's projectPoints, the independent computation)."""
    R_cam_world = R_world_cam.T
    rvec = cv2.Rodrigues(R_cam_world)[0]
    tvec = -R_cam_world @ centre
    px, _ = cv2.projectPoints(np.asarray(points_world, float), rvec, tvec, K_RIG, None)
    return px.reshape(-1, 2)


@pytest.mark.parametrize("pan, tilt", [(4.0, 0.0), (-7.5, 2.0), (0.0, -3.0), (12.0, 6.0)])
def test_homography_matches_projection_before_and_after_a_turn(pan, tilt):
    # a camera looking along world +y (x right, z up), panned about world z, tilted about
    # its own x axis, its centre fixed: the turn of a pan-tilt head at its optical centre
    R0 = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # columns: cam x, y, z in world
    R1 = _rot([0, 0, 1], pan) @ R0 @ _rot([1, 0, 0], -tilt)
    c = np.array([0.6, -1.3, 1.2])
    rng = np.random.default_rng(3)
    # points in front of the camera at 0.5 to 6 m, spread over the image
    rays = np.linalg.solve(K_RIG, np.c_[rng.uniform(40, 600, 30), rng.uniform(40, 440, 30),
                                        np.ones(30)].T).T
    pts = c + (R0 @ (rays * rng.uniform(0.5, 6.0, (30, 1))).T).T
    before, after = _project(pts, R0, c), _project(pts, R1, c)
    H = rotation_homography(K_RIG, R0, R1)
    np.testing.assert_allclose(apply_homography(H, before), after, atol=1e-6)
    # in the tracker's convention (pixel i covers [i, i + 1)) the same shift, half a pixel on
    np.testing.assert_allclose(apply_homography(H, before + 0.5, offset=0.5), after + 0.5,
                               atol=1e-6)
    # a (4, 4) pose is taken as its rotation
    T0, T1 = np.eye(4), np.eye(4)
    T0[:3, :3], T1[:3, :3], T1[:3, 3] = R0, R1, (5, 6, 7)
    np.testing.assert_allclose(rotation_homography(K_RIG, T0, T1), H)


def test_a_small_pan_shifts_the_centre_by_f_tan():
    R0 = np.eye(3)
    R1 = _rot([0, 1, 0], 3.0)  # about the camera's own y (down) axis: the image moves left
    H = rotation_homography(K_RIG, R0, R1)
    u = apply_homography(H, [[319.5, 239.5]])[0]
    assert u[0] == pytest.approx(319.5 - 525.0 * math.tan(math.radians(3.0)), abs=1e-9)
    assert u[1] == pytest.approx(239.5, abs=1e-9)


def test_no_turn_is_the_identity_and_bad_input_is_refused():
    np.testing.assert_allclose(rotation_homography(K_RIG, np.eye(3), np.eye(3)), np.eye(3),
                               atol=1e-12)
    for bad in (np.eye(2), np.full((3, 3), np.nan), np.zeros((3, 3))):
        with pytest.raises(InputError, match="homography"):
            check_homography(bad)


def _shift(dx, dy=0.0):
    return np.array([[1.0, 0, dx], [0, 1.0, dy], [0, 0, 1.0]])


def test_tracker_without_the_hook_is_unchanged(models):
    frames, boxes = sequence(7, 6)

    def run(**kw):
        tr = Tracker(models["stripes"], boxes[0], config=preset("proposed"),
                     rng=np.random.default_rng(2), width=640, height=480)
        return [tr.step(f, **kw) for f in frames]

    a, b = run(), run(camera_motion=None)
    for ra, rb in zip(a, b, strict=True):
        assert ra.box_xywh == rb.box_xywh and ra.score == rb.score
        np.testing.assert_array_equal(ra.particles_xy, rb.particles_xy)
        np.testing.assert_array_equal(ra.likelihoods, rb.likelihoods)


@pytest.mark.parametrize("method", ["proposed", "colour_only"])
def test_told_camera_motion_the_prior_keeps_the_targets_own_motion(models, method):
    # the object jumps 40 px right per frame because "the camera" turned; told so, the
    # tracker follows it and its velocity prior stays near the target's own motion (0)
    frames, boxes = sequence(8, 8, step=(40, 0), start=(140, 220))
    tr = Tracker(models["stripes"], boxes[0], config=preset(method),
                 rng=np.random.default_rng(0), width=640, height=480)
    for i, (fr, box) in enumerate(zip(frames, boxes, strict=True)):
        r = tr.step(fr, camera_motion=None if i == 0 else _shift(40.0))
        assert not r.lost and iou(r.box_xywh, box) >= 0.5, (i, r.box_xywh, box)
    assert np.hypot(*tr.state.velocity_px) < 6.0
    # not told, the same motion is read as the target's
    tr = Tracker(models["stripes"], boxes[0], config=preset(method),
                 rng=np.random.default_rng(0), width=640, height=480)
    for fr in frames:
        tr.step(fr)
    assert tr.state.velocity_px[0] > 20.0
