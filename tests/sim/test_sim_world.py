"""The MuJoCo world compiler: instance map, lamps, rig cameras (axes and intrinsics),
run-time poses, quality presets, MJCF export."""

import mujoco
import numpy as np
import pytest
from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints, look_at
from pfmf.sim.rig import CAMERA_NAMES, RigConfig, camera_K, camera_size
from pfmf.sim.world import CV_TO_MJ, build_world, cv_to_mj_quat
from simtest_helpers import project

from pfmf.errors import InputError, UnknownNameError


def test_instances_and_lamps(calib):
    desc = calib.desc
    m = calib.model
    assert calib.geom_instance.shape == (m.ngeom,) and calib.geom_instance.dtype == np.int32
    for b in desc.bodies:
        for g in b.geoms:
            assert calib.geom_instance[m.geom(g.name).id] == b.instance
    assert calib.instances == {b.instance: b.object_name for b in desc.bodies if b.instance}
    assert set(calib.lamp_ids) == {lp.name for lp in desc.lamps}
    for name, i in calib.lamp_ids.items():
        assert m.light(i).name == name
    assert {m.camera(i).name for i in range(m.ncam)} == set(CAMERA_NAMES)


def test_materials_nir_albedo(calib):
    nir = {mat.name: mat.nir_albedo for mat in calib.desc.materials}
    for b in calib.desc.bodies:
        for g in b.geoms:
            assert calib.geom_nir_albedo[calib.model.geom(g.name).id] == pytest.approx(
                nir[g.material])


@pytest.mark.parametrize("R", [np.eye(3), look_at((0, 0, 0), (1, 2, -0.5))[:3, :3]])
def test_cv_to_mj_quat(R):
    q = cv_to_mj_quat(R)
    M = np.zeros(9)
    mujoco.mju_quat2Mat(M, q)
    np.testing.assert_allclose(M.reshape(3, 3), R @ CV_TO_MJ, atol=1e-12)


@pytest.mark.parametrize("camera", CAMERA_NAMES)
@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.25, -0.15), (-0.3, 0.1)])
def test_camera_projection_matches_K(camera, offset):
    """A small sphere lands where the OpenCV pinhole K and T_world_cam put it (checks the
    axes conversion, the intrinsics of every camera, including the TOF's non-square
    pixels, and the half-pixel convention)."""
    from pfmf.scenes.description import BodyDesc, GeomDesc, LampDesc, WorldDesc

    rig = RigConfig()
    T = look_at((0.0, -2.0, 1.0), (0.0, 0.0, 1.0))
    ball = np.array([offset[0] * 2.0, 0.0, 1.0 - offset[1] * 2.0])
    desc = WorldDesc("probe", bodies=(BodyDesc("ball", (GeomDesc("ball_g", "sphere",
                                                                  size=(0.03,)),),
                                               pos=tuple(ball), instance=1),),
                     lamps=(LampDesc("l", pos=(0, -2, 3)),))
    world = build_world(desc, rig=rig, T_world_rig=T)
    w, h = camera_size(rig, camera)
    r = mujoco.Renderer(world.model, h, w)
    r.update_scene(world.data, camera=camera)
    r.enable_segmentation_rendering()
    seg = r.render()[:, :, 0]
    r.close()
    vs, us = np.nonzero(seg == world.model.geom("ball_g").id)
    assert len(us) > 10
    uv = project(camera_K(rig, camera), np.linalg.inv(world.T_world_cam(camera)), ball)
    np.testing.assert_allclose([us.mean(), vs.mean()], uv, atol=0.35)


def test_set_rig_pose_moves_cameras_without_recompiling(calib):
    m = calib.model
    T1 = calibration_viewpoints()[1][1]
    calib.set_rig_pose(T1)
    assert calib.model is m
    for name in CAMERA_NAMES:
        T = calib.T_world_cam(name)
        cid = m.camera(name).id
        np.testing.assert_allclose(calib.data.cam_xpos[cid], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(calib.data.cam_xmat[cid].reshape(3, 3),
                                   T[:3, :3] @ CV_TO_MJ, atol=1e-9)
    # mj_forward recomputes the same camera poses from the model
    mujoco.mj_forward(m, calib.data)
    np.testing.assert_allclose(calib.data.cam_xpos[m.camera("tof").id], T1[:3, 3], atol=1e-9)
    left = calib.T_world_cam("ccd_left")
    right = calib.T_world_cam("ccd_right")
    assert np.linalg.norm(left[:3, 3] - right[:3, 3]) == pytest.approx(0.1)
    calib.set_rig_pose(calibration_viewpoints()[0][1])


def test_rig_pose_validation(calib):
    with pytest.raises(InputError, match="4, 4"):
        calib.set_rig_pose(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(InputError, match="rotation"):
        calib.set_rig_pose(bad)


def test_body_poses_round_trip(calib):
    poses = calib.body_poses()
    assert set(poses) == {b.name for b in calib.desc.bodies if b.free}
    q = np.array([np.cos(0.3), 0, 0, np.sin(0.3)])
    calib.set_body_pose("calib_red_box", (0.1, 0.5, 0.9), q * 3.0)
    p2, q2 = calib.body_poses()["calib_red_box"]
    np.testing.assert_allclose(p2, (0.1, 0.5, 0.9))
    np.testing.assert_allclose(q2, q)
    np.testing.assert_allclose(calib.data.xpos[calib.model.body("calib_red_box").id],
                               (0.1, 0.5, 0.9))
    calib.set_body_pose("calib_red_box", *poses["calib_red_box"])
    with pytest.raises(UnknownNameError, match="calib_green_sphere"):
        calib.set_body_pose("calib_room", (0, 0, 0), (1, 0, 0, 0))


def test_quality_presets():
    desc = calibration_room()
    T = calibration_viewpoints()[0][1]
    fast = build_world(desc, rig=RigConfig(), T_world_rig=T, quality="fast")
    good = build_world(desc, rig=RigConfig(), T_world_rig=T, quality="quality")
    assert not fast.model.light_castshadow.any() and fast.model.vis.quality.offsamples == 0
    assert good.model.light_castshadow.sum() == 2 and good.model.vis.quality.offsamples == 4
    assert good.model.vis.quality.shadowsize == 1024
    with pytest.raises(UnknownNameError, match="fast, quality"):
        build_world(desc, rig=RigConfig(), T_world_rig=T, quality="ultra")


def test_unknown_references_are_named():
    from dataclasses import replace

    desc = calibration_room()
    room = desc.bodies[0]
    broken = replace(room, geoms=(replace(room.geoms[0], material="nope"),) + room.geoms[1:])
    with pytest.raises(UnknownNameError, match="calib_floor"):
        build_world(replace(desc, bodies=(broken,) + desc.bodies[1:]), rig=RigConfig(),
                    T_world_rig=np.eye(4))


def test_texture_orientation(calib):
    """Texture row 0 is the top of the image and v = 1 the top of a mesh (OBJ convention):
    the checkerboard's red marker square shows at its top left."""
    from pfmf.scenes.calibration_room import BOARD_SQUARE_M

    calib.set_rig_pose(calibration_viewpoints()[3][1])
    K = camera_K(calib.rig, "ccd_left")
    Tcw = np.linalg.inv(calib.T_world_cam("ccd_left"))
    board = np.array([0.0, 2.2 - 0.005, 1.3])
    marker = board + np.array([-3.5 * BOARD_SQUARE_M, 0.0, 2.5 * BOARD_SQUARE_M])
    other = board + np.array([3.5 * BOARD_SQUARE_M, 0.0, -2.5 * BOARD_SQUARE_M])
    r = mujoco.Renderer(calib.model, 480, 640)
    r.update_scene(calib.data, camera="ccd_left")
    img = r.render().astype(int)
    r.close()
    calib.set_rig_pose(calibration_viewpoints()[0][1])
    u, v = np.rint(project(K, Tcw, marker)).astype(int)
    red = img[v - 1:v + 2, u - 1:u + 2].reshape(-1, 3).mean(0)
    assert red[0] > 2 * red[1] and red[0] > 2 * red[2], red
    u, v = np.rint(project(K, Tcw, other)).astype(int)
    px = img[v - 1:v + 2, u - 1:u + 2].reshape(-1, 3).mean(0)
    assert abs(px[0] - px[1]) < 25, px  # a grey square in the opposite corner


def _render(model, data, camera="ccd_left"):
    r = mujoco.Renderer(model, 480, 640)
    r.update_scene(data, camera=camera)
    img = r.render()
    r.close()
    return img


def _reload_check(world, tmp_path):
    world.set_body_pose(world.free_bodies[0], (0.2, 0.4, 1.0), (0.9, 0.1, 0.2, 0.3)) \
        if world.free_bodies else None
    path = world.write_xml(tmp_path)
    m2 = mujoco.MjModel.from_xml_path(str(path))
    d2 = mujoco.MjData(m2)
    mujoco.mj_forward(m2, d2)
    assert m2.ngeom == world.model.ngeom and m2.ntex == world.model.ntex
    np.testing.assert_array_equal(m2.tex_data, world.model.tex_data)
    for n in CAMERA_NAMES:
        np.testing.assert_allclose(d2.cam_xpos[m2.camera(n).id],
                                   world.data.cam_xpos[world.model.camera(n).id], atol=1e-6)
    for b in world.free_bodies:
        np.testing.assert_allclose(d2.xpos[m2.body(b).id],
                                   world.data.xpos[world.model.body(b).id], atol=1e-6)
    a = _render(world.model, world.data).astype(int)
    b = _render(m2, d2).astype(int)
    # MJCF keeps 6 significant digits: at most a few edge pixels may flip
    assert np.mean(np.abs(a - b).max(axis=2) > 2) < 1e-4
    # the string form reloads with its textures as assets
    m3 = mujoco.MjModel.from_xml_string(world.to_xml(), world.texture_files())
    assert m3.ngeom == world.model.ngeom


def test_scene_xml_reloads_and_renders_the_same(calib, tmp_path):
    from pfmf.scenes.lighting import preset
    from pfmf.sim import lighting

    lighting.apply(calib.model, preset("different_colour", calib.desc.lamps))
    _reload_check(calib, tmp_path)
    lighting.apply(calib.model, preset("normal", calib.desc.lamps))


@pytest.mark.slow
def test_living_room_xml_reloads_and_renders_the_same(tmp_path):
    from pfmf.scenes.room import living_room
    from pfmf.scenes.viewpoints import VIEWPOINTS

    world = build_world(living_room(), rig=RigConfig(), T_world_rig=VIEWPOINTS[4].T_world_rig)
    _reload_check(world, tmp_path)
