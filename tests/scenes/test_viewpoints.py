"""The 20 base viewpoints: poses, heights, and a support surface in view of each."""

import cv2
import numpy as np
import pytest
from pfmf.scenes.placement import CameraView, in_view, visible_supports
from pfmf.scenes.room import ROOM_SIZE_M, living_room, supports_of
from pfmf.scenes.viewpoints import VIEWPOINT_NAMES, VIEWPOINTS, get_viewpoint, look_at
from pfmf.sim.rig import RigConfig, T_rig_cam, camera_K

from pfmf.errors import UnknownNameError

RIG = RigConfig()
SUPPORTS = supports_of(living_room())


def left_ccd(v) -> CameraView:
    return CameraView(camera_K(RIG, "ccd_left"), RIG.ccd.width, RIG.ccd.height,
                      v.T_world_rig @ T_rig_cam(RIG, "ccd_left"))


def test_twenty_unique_viewpoints():
    assert len(VIEWPOINTS) == 20
    assert len(set(VIEWPOINT_NAMES)) == 20


@pytest.mark.parametrize("v", VIEWPOINTS, ids=VIEWPOINT_NAMES)
def test_pose_is_a_head_height_rotation_inside_the_room(v):
    T = v.T_world_rig
    R = T[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert 1.0 <= T[2, 3] <= 1.4
    assert abs(T[0, 3]) < ROOM_SIZE_M[0] / 2 and abs(T[1, 3]) < ROOM_SIZE_M[1] / 2
    # image x is horizontal (no roll), image y points downwards, the view looks down
    assert abs(R[2, 0]) < 1e-9
    assert R[2, 1] < 0 and R[2, 2] < 0


@pytest.mark.parametrize("v", VIEWPOINTS, ids=VIEWPOINT_NAMES)
def test_a_support_surface_is_in_view_at_working_distance(v):
    cam = left_ccd(v)
    vis = visible_supports(SUPPORTS, cam, depth_range=(0.6, 3.5))
    assert vis, f"{v.name} sees no support surface"
    assert max(len(p) for p in vis.values()) >= 8  # a real patch, not one grid corner


def test_projection_matches_opencv():
    v = VIEWPOINTS[3]
    cam = left_ccd(v)
    pts = np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 1], (50, 3))
    T_cam_world = np.linalg.inv(cam.T_world_cam)
    rvec, _ = cv2.Rodrigues(T_cam_world[:3, :3])
    uv_cv, _ = cv2.projectPoints(pts, rvec, T_cam_world[:3, 3], cam.K, None)
    from pfmf.scenes.placement import project
    uv, z = project(pts, cam)
    ok = z > 0
    np.testing.assert_allclose(uv[ok], uv_cv.reshape(-1, 2)[ok], atol=1e-6)


def test_in_view_rejects_points_behind_and_outside():
    cam = left_ccd(VIEWPOINTS[0])
    c = cam.T_world_cam
    ahead = c[:3, 3] + 2.0 * c[:3, 2]
    behind = c[:3, 3] - 2.0 * c[:3, 2]
    side = c[:3, 3] + 2.0 * c[:3, 0] + 0.1 * c[:3, 2]
    near = c[:3, 3] + 0.3 * c[:3, 2]
    assert in_view(np.array([ahead, behind, side, near]), cam).tolist() == [True, False, False, False]


def test_look_at_axes():
    T = look_at((0, 0, 1), (0, 2, 1))
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=1e-12)   # x right (east)
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # y down
    np.testing.assert_allclose(T[:3, 2], [0, 1, 0], atol=1e-12)   # z forward (north)


def test_get_viewpoint_by_name_index_and_error():
    assert get_viewpoint(VIEWPOINT_NAMES[5]) is VIEWPOINTS[5]
    assert get_viewpoint(5) is VIEWPOINTS[5]
    with pytest.raises(UnknownNameError, match="table_from_east"):
        get_viewpoint("kitchen")
    with pytest.raises(UnknownNameError):
        get_viewpoint(20)
