"""The pure functions behind rerun recordings, with no recording written: particle
subsampling and styling, colour maps, boxes from detections and segmentations, the
synthetic frame, grey stretching, and the room's primitives and quaternions."""

from __future__ import annotations

import types

import cv2
import numpy as np
import pytest
from pfmf.experiments.recording.observer import (
    VERDICT_RGB,
    boxes_and_labels,
    boxes_from_segmentation,
    candidate_boxes,
    colourise_map,
    likelihood_style,
    stretched_grey,
    subsample_indices,
)
from pfmf.experiments.recording.synthetic import synthetic_frame, target_box
from pfmf.experiments.recording.world import quat_mul, quat_rotate, world_primitives

# ----------------------------------------------------------------------------- pure helpers


@pytest.mark.parametrize("n, k", [(0, 5), (10, None), (10, 10), (10, 3), (1000, 7), (7, 1)])
def test_subsample_indices(n, k):
    idx = subsample_indices(n, k)
    m = n if k is None else min(n, k)
    assert len(idx) == m and len(np.unique(idx)) == m
    assert np.all(np.diff(idx) > 0) and (m == 0 or (idx[0] == 0 and idx[-1] < n))
    if m:  # one index per stride (systematic sampling): brute force over the strides
        bins = np.floor(idx / (n / m)).astype(int)
        np.testing.assert_array_equal(bins, np.arange(m))


def test_likelihood_style_matches_opencv_viridis_and_is_monotone():
    lk = np.array([0.2, 0.0, 1.0, 0.5])
    radii, rgb = likelihood_style(lk, radius_px=(1.0, 5.0))
    np.testing.assert_allclose(radii, [1.8, 1.0, 5.0, 3.0], rtol=1e-6)
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_VIRIDIS)
    expect = lut[np.round(np.array([0.2, 0.0, 1.0, 0.5]) * 255).astype(int), 0, ::-1]
    np.testing.assert_array_equal(rgb, expect)
    # scale invariance: likelihoods are relative
    r2, c2 = likelihood_style(lk * 1e-9 + 3.0)
    r1, c1 = likelihood_style(lk)
    np.testing.assert_allclose(r1, r2, rtol=1e-5)
    np.testing.assert_array_equal(c1, c2)


def test_likelihood_style_constant_and_empty():
    radii, rgb = likelihood_style(np.full(5, 0.3))
    assert np.all(radii == radii[0]) and np.all(rgb == rgb[0])
    r0, c0 = likelihood_style(np.zeros(0))
    assert r0.shape == (0,) and c0.shape == (0, 3)


def test_colourise_map_equals_opencv():
    rng = np.random.default_rng(0)
    m = rng.random((30, 40)).astype(np.float32)
    m[0, 0] = np.nan
    out = colourise_map(m)
    u8 = np.round(np.nan_to_num(m) * 255).astype(np.uint8)
    np.testing.assert_array_equal(out, cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS))


@pytest.mark.parametrize("seed", range(5))
def test_boxes_from_segmentation_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    seg = np.zeros((60, 80), np.int32)
    for inst in range(1, 6):
        x, y = rng.integers(0, 70), rng.integers(0, 50)
        seg[y:y + rng.integers(1, 10), x:x + rng.integers(1, 10)] = inst
    instances = {i: f"obj{i}" for i in range(1, 8)}  # 6 and 7 are not visible
    boxes, labels = boxes_from_segmentation(seg, instances)
    expect = {}
    for i in range(1, 8):
        ys, xs = np.nonzero(seg == i)
        if len(xs):
            expect[f"obj{i}"] = (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                                 ys.max() - ys.min() + 1)
    assert labels == list(expect)
    np.testing.assert_array_equal(boxes, np.array(list(expect.values()), float).reshape(-1, 4))


def test_boxes_and_labels_accepts_detection_likes():
    det = types.SimpleNamespace(object="mug", box_xywh=(1, 2, 3, 4), score=0.5)
    boxes, labels = boxes_and_labels([det, (5, 6, 7, 8), {"box": (0, 0, 1, 1)}], "cand")
    np.testing.assert_array_equal(boxes, [[1, 2, 3, 4], [5, 6, 7, 8], [0, 0, 1, 1]])
    assert labels == ["mug 0.50", "cand", "cand"]


def test_candidate_boxes_say_what_became_of_each():
    from dataclasses import replace

    from pfmf.detector.candidates import VERDICTS, Candidate

    base = Candidate(region_xywh=(0, 0, 4, 4), centre_xy=(2.0, 2.0), box_xywh=(1, 2, 3, 4),
                     score=0.25, peak=1.0, distances={})
    cands = [replace(base, verdict=v) for v in VERDICTS] + [(5, 6, 7, 8)]
    boxes, labels, colours = candidate_boxes(cands)
    assert labels == [f"candidate 0.25 {v}" for v in VERDICTS] + ["candidate"]
    assert [tuple(c) for c in colours] == [VERDICT_RGB[v] for v in VERDICTS] + [
        VERDICT_RGB["below threshold"]]
    assert colours.dtype == np.uint8 and boxes.shape == (len(VERDICTS) + 1, 4)
    assert len({VERDICT_RGB[v] for v in ("kept", "rival", "room", "below threshold")}) == 4
    assert candidate_boxes([])[2].shape == (0, 3)


def test_synthetic_frame_is_consistent():
    f = synthetic_frame(np.random.default_rng(0))
    x, y, w, h = target_box(f)
    assert np.allclose(f.depth[int(y + h / 2), int(x + w / 2)], 1.3)
    # TOF points reproject into the TOF image at their own depth
    Kt = f.cameras["tof"].K
    uv = (Kt @ (f.points_tof / f.points_tof[:, 2:3]).T).T[:, :2]
    np.testing.assert_allclose(f.tof_depth[uv[:, 1].astype(int), uv[:, 0].astype(int)],
                               f.points_tof[:, 2], rtol=1e-5)


def test_stretched_grey_by_hand():
    g = np.array([[2.0, 4.0], [6.0, 10.0]])
    np.testing.assert_array_equal(stretched_grey(g), [[0, 64], [128, 255]])
    np.testing.assert_array_equal(stretched_grey(np.full((2, 3), 7.0)), np.full((2, 3), 128))
    assert stretched_grey(g).dtype == np.uint8


# ----------------------------------------------------------------------------- the room


def _rotz(deg: float) -> tuple[float, float, float, float]:
    h = np.radians(deg) / 2
    return (float(np.cos(h)), 0.0, 0.0, float(np.sin(h)))


def test_room_primitives_compose_body_and_geom_poses():
    from pfmf.scenes.description import BodyDesc, GeomDesc, MaterialDesc, TextureAsset, WorldDesc

    tex = TextureAsset("t", np.full((4, 4, 3), 128, np.uint8))
    desc = WorldDesc(
        name="tiny",
        bodies=(
            BodyDesc("b", geoms=(
                GeomDesc("g_box", "box", size=(0.1, 0.2, 0.3), pos=(1.0, 0.0, 0.0),
                         quat=_rotz(90), material="m"),
                GeomDesc("g_cyl", "cylinder", size=(0.05, 0.4), pos=(0.0, 0.0, 1.0)),
                GeomDesc("g_ball", "sphere", size=(0.2,), pos=(0.0, 1.0, 0.0)),
                GeomDesc("g_wall", "box", size=(2.0, 0.02, 1.3)),
                GeomDesc("g_mesh", "mesh", mesh="x"),  # not drawn
            ), pos=(0.5, 0.5, 0.0), quat=_rotz(90)),
            BodyDesc("free", geoms=(GeomDesc("obj", "box", size=(0.1, 0.1, 0.1)),), free=True),
        ),
        lamps=(), textures=(tex,), materials=(MaterialDesc("m", rgba=(1.0, 0.5, 1.0, 1.0),
                                                           texture="t"),))
    prims = world_primitives(desc)
    boxes = prims["boxes"]
    assert boxes["names"] == ["g_box", "g_wall"]  # free bodies and meshes are left out
    # body turned 90 deg about z: its +x axis points along world +y
    np.testing.assert_allclose(boxes["centres"][0], [0.5, 1.5, 0.0], atol=1e-12)
    # geom turned another 90 deg: 180 deg about z in all, xyzw = (0, 0, 1, 0)
    np.testing.assert_allclose(np.abs(boxes["quats_xyzw"][0]), [0, 0, 1, 0], atol=1e-12)
    np.testing.assert_array_equal(boxes["rgba"][0], [128, 64, 128, 255])
    assert list(boxes["shell"]) == [False, True]
    np.testing.assert_allclose(prims["ellipsoids"]["centres"][0], [-0.5, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(prims["ellipsoids"]["sizes"][0], [0.2, 0.2, 0.2])
    np.testing.assert_allclose(prims["cylinders"]["sizes"][0], [0.05, 0.4])


def test_quaternion_helpers_match_rotation_matrices():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = (q / np.linalg.norm(q) for q in rng.normal(size=(2, 4)))
        v = rng.normal(size=3)
        np.testing.assert_allclose(quat_rotate(quat_mul(a, b), v),
                                   quat_rotate(a, quat_rotate(b, v)), atol=1e-12)
        # against the axis-angle rotation matrix (Rodrigues) of a
        angle = 2 * np.arccos(np.clip(a[0], -1, 1))
        axis = a[1:] / np.linalg.norm(a[1:])
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        np.testing.assert_allclose(quat_rotate(a, v), R @ v, atol=1e-12)


def test_candidate_labels_carry_the_verifiers_probability():
    from pfmf.detector.candidates import Candidate

    c = Candidate((0, 0, 4, 4), (2.0, 2.0), (0, 0, 4, 4), 0.25, 0.5, {}, verdict="not verified",
                  verifier_score=0.031)
    _, labels, colours = candidate_boxes([c])
    assert labels == ["candidate 0.25 not verified verifier 0.03"]
    assert tuple(colours[0]) == VERDICT_RGB["not verified"]
