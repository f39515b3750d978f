"""Depth proposals against a ray-cast room: boxes standing on a floor, seen by a camera of
known pose; each box's true image box is the pixels where it is the nearest surface."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector.candidates import iou_matrix
from pfmf.detector.proposals import ProposalSettings, camera_points, depth_proposals

from pfmf.errors import InputError

W, H = 640, 480
K = np.array([[580.0, 0, 319.5], [0, 580.0, 239.5], [0, 0, 1]])


def camera_pose(height: float = 1.2, tilt_deg: float = 25.0) -> np.ndarray:
    """A camera at ``height`` above the floor (world z up) looking along +y, tilted down."""
    t = np.radians(tilt_deg)
    right, forward = np.array([1.0, 0, 0]), np.array([0, np.cos(t), -np.sin(t)])
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, :3] = np.stack([right, down, forward], axis=1)
    T[:3, 3] = (0, 0, height)
    return T


def ray_cast(T, boxes, *, rng=None, wall_y: float | None = 4.0):
    """(planar depth (H, W), per-pixel index of the nearest box, -1 floor or wall) of
    axis-aligned ``boxes`` [(x0, y0, x1, y1, top)] standing on the floor z = 0, and a wall at
    y = ``wall_y``; with ``rng``, 3 mm depth noise and 2 % holes."""
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    d = rays @ T[:3, :3].T  # world direction per unit of planar depth
    c = T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        best = np.where(d[..., 2] < 0, -c[2] / d[..., 2], np.inf)
        if wall_y is not None:
            best = np.minimum(best, np.where(d[..., 1] > 0, (wall_y - c[1]) / d[..., 1], np.inf))
        which = np.full(best.shape, -1)
        for i, (x0, y0, x1, y1, top) in enumerate(boxes):
            lo, hi = np.array([x0, y0, 0.0]), np.array([x1, y1, top])
            t1, t2 = (lo - c) / d, (hi - c) / d
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (near <= far) & (near > 0) & (near < best)
            best = np.where(hit, near, best)
            which = np.where(hit, i, which)
    depth = np.where(np.isfinite(best), best, np.nan).astype(np.float32)
    if rng is not None:
        depth += rng.normal(0, 0.003, depth.shape).astype(np.float32)
        depth[rng.random(depth.shape) < 0.02] = np.nan
    return depth, which


def true_box(which, i):
    ys, xs = np.nonzero(which == i)
    return (xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)


# (centre x, centre y on the floor, width, depth, height) in metres: a can, a bottle, a
# flat box, a large box; near, at the middle distance and far
STANDING = [(-0.3, 1.6, 0.07, 0.07, 0.12), (0.2, 2.2, 0.06, 0.06, 0.25),
            (0.0, 1.8, 0.25, 0.15, 0.06), (0.4, 2.8, 0.3, 0.3, 0.3),
            (-0.5, 3.2, 0.12, 0.12, 0.15)]


def _box(cx, cy, w, d, h):
    return (cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2, h)


@pytest.mark.parametrize("obj", STANDING, ids=lambda o: f"{o[2]}x{o[3]}x{o[4]}@{o[1]}")
@pytest.mark.parametrize("with_pose", [True, False])
def test_an_object_on_the_floor_is_proposed(obj, with_pose):
    T = camera_pose()
    depth, which = ray_cast(T, [_box(*obj)], rng=np.random.default_rng(1))
    props = depth_proposals(depth, K, T if with_pose else None)
    assert len(props)
    best = iou_matrix(props, np.array([true_box(which, 0)], float)).max()
    assert best >= 0.6, (best, props.tolist(), true_box(which, 0))


def test_objects_side_by_side_are_proposed_apart():
    T = camera_pose()
    objs = [_box(-0.35, 2.0, 0.1, 0.1, 0.15), _box(0.0, 2.0, 0.1, 0.1, 0.2),
            _box(0.35, 2.0, 0.15, 0.1, 0.1)]
    depth, which = ray_cast(T, objs, rng=np.random.default_rng(2))
    props = depth_proposals(depth, K, T)
    truth = np.array([true_box(which, i) for i in range(3)], float)
    assert (iou_matrix(props, truth).max(axis=0) >= 0.6).all()


@pytest.mark.parametrize("with_pose", [True, False])
def test_an_empty_room_has_no_object_sized_proposal(with_pose):
    T = camera_pose()
    depth, _ = ray_cast(T, [], rng=np.random.default_rng(3))
    props = depth_proposals(depth, K, T if with_pose else None)
    assert len(props) == 0, props.tolist()


def test_furniture_larger_than_any_object_is_not_proposed():
    T = camera_pose()
    depth, _ = ray_cast(T, [_box(0.0, 2.4, 1.2, 0.6, 0.45)], rng=np.random.default_rng(4))
    props = depth_proposals(depth, K, T)
    assert not ((props[:, 2] * props[:, 3]) > 0.5 * 1.2 * K[0, 0] / 2.4 * 0.45 * K[1, 1] / 2.4
                ).any()


def test_proposals_scale_with_the_image_and_ignore_invalid_depth():
    T = camera_pose()
    depth, which = ray_cast(T, [_box(0.1, 1.9, 0.1, 0.1, 0.2)])
    props = depth_proposals(depth, K, T)
    assert (props[:, 0] >= 0).all() and (props[:, 0] + props[:, 2] <= W).all()
    assert (props[:, 1] >= 0).all() and (props[:, 1] + props[:, 3] <= H).all()
    assert len(depth_proposals(np.full((H, W), np.nan, np.float32), K, T)) == 0


def test_camera_points_invert_the_projection():
    depth = np.full((4, 6), 2.0, np.float32)
    Ks = np.array([[10.0, 0, 2.5], [0, 10.0, 1.5], [0, 0, 1]])
    p = camera_points(depth, Ks)
    np.testing.assert_allclose(p[0, 0], [(0 - 2.5) * 0.2, (0 - 1.5) * 0.2, 2.0], rtol=1e-6)
    assert np.isnan(camera_points(np.zeros((2, 2), np.float32), Ks)).all()


def test_bad_settings_and_pose_are_refused():
    with pytest.raises(InputError):
        ProposalSettings(size_m=(0.5, 0.1))
    with pytest.raises(InputError, match="pose"):
        depth_proposals(np.ones((H, W), np.float32), K, np.eye(3))
