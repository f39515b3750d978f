"""The robot carrying the rig: joints, limits and actuator dynamics of the neck and the
base, its own body out of its cameras' view, camera poses from MuJoCo, and its MJCF."""

import math

import mujoco
import numpy as np
import pytest
from pfmf.scenes.room import living_room
from pfmf.scenes.viewpoints import VIEWPOINTS, get_viewpoint
from pfmf.sim.rig import CAMERA_NAMES, RigConfig, SensorRig, T_rig_cam, camera_size
from pfmf.sim.robot import (
    BODY_NAMES,
    JOINT_NAMES,
    RobotConfig,
    RobotWorld,
    T_tilt_rig,
    build_robot_world,
    robot_at_viewpoint,
)
from pfmf.sim.world import CV_TO_MJ

from pfmf.errors import InputError, UnknownNameError

RATE = math.radians(100.0)
ACCEL = math.radians(600.0)
PAN = (math.radians(-159.0), math.radians(159.0))
TILT = (math.radians(-47.0), math.radians(31.0))


@pytest.fixture(scope="module")
def robot():
    """The living room with the robot standing on open floor (floor_centre)."""
    cfg = robot_at_viewpoint(get_viewpoint("floor_centre").T_world_rig)
    return build_robot_world(living_room(), rig=RigConfig(noise=False), robot=cfg)


def _trace(world, n_steps):
    """(n, 2) neck angles and rates after each of ``n_steps`` physics steps."""
    dt = world.model.opt.timestep
    q, v = [], []
    for _ in range(n_steps):
        world.step(dt)
        s = world.neck_state()
        q.append((s.pan_rad, s.tilt_rad))
        v.append((s.pan_rate_rad_s, s.tilt_rate_rad_s))
    return np.array(q), np.array(v)


def test_structure_limits_and_start_state(robot):
    m = robot.model
    assert isinstance(robot, RobotWorld)
    for name in JOINT_NAMES:
        a = m.actuator(f"{name}_vel")
        assert m.actuator_trnid[a.id, 0] == m.joint(name).id
        assert m.actuator_ctrllimited[a.id] and m.actuator_forcelimited[a.id]
    np.testing.assert_allclose(m.joint("robot_pan").range, PAN)
    np.testing.assert_allclose(m.joint("robot_tilt").range, TILT)
    lo, hi = robot.neck_limits()
    np.testing.assert_allclose(lo, (PAN[0], TILT[0]))
    np.testing.assert_allclose(hi, (PAN[1], TILT[1]))
    for name in ("robot_pan", "robot_tilt"):
        np.testing.assert_allclose(m.actuator(f"{name}_vel").ctrlrange, (-RATE, RATE))
    # the rig cameras ride the tilt link, the robot's geoms are background (instance 0)
    tilt = m.body("robot_tilt").id
    for name in CAMERA_NAMES:
        assert m.cam_bodyid[m.camera(name).id] == tilt
    assert robot.robot_geoms.any() and not robot.geom_instance[robot.robot_geoms].any()
    # it starts where robot_at_viewpoint put it, looking the viewpoint's way
    cfg = robot.robot
    b = robot.base_state()
    assert (b.x_m, b.y_m) == pytest.approx(cfg.base_xy)
    assert math.degrees(b.yaw_rad) == pytest.approx(cfg.base_yaw_deg)
    z_vp = get_viewpoint("floor_centre").T_world_rig[:3, 2]
    z = robot.T_world_rig[:3, 2]
    assert math.degrees(math.acos(np.clip(z @ z_vp, -1, 1))) < 0.01
    # the optical centre at tilt 0 is at the configured height
    robot.set_state(pan=0.0, tilt=0.0)
    assert robot.T_world_rig[2, 3] == pytest.approx(cfg.lens_height_m, abs=1e-9)
    # standing on open floor: no contact involving the robot
    mujoco.mj_forward(m, robot.data)
    geoms = robot.data.contact.geom[: robot.data.ncon]
    assert not robot.robot_geoms[geoms].any()


def test_link_masses_are_balanced_on_their_axes(robot):
    """Counterbalanced links: gravity puts no torque on a still neck, so a zero rate
    command holds the pose."""
    robot.set_state(pan=0.5, tilt=-0.6)
    robot.stop()
    robot.step(1.0)
    s = robot.neck_state()
    assert (s.pan_rad, s.tilt_rad) == pytest.approx((0.5, -0.6), abs=1e-6)


def test_rate_command_takes_effect_with_dynamics(robot):
    robot.set_state(pan=0.0, tilt=0.0)
    robot.command_neck(10.0, -10.0)  # beyond the limit: clipped to 100 deg/s
    n = 175  # 0.35 s: the tilt is still far from its stop
    q, v = _trace(robot, n)
    dt = robot.model.opt.timestep
    # no teleport: after one step the neck has barely started
    assert np.all(np.abs(q[0]) <= ACCEL * dt * dt * 1.01)
    acc = np.abs(np.diff(v, axis=0)) / dt
    assert acc.max() <= ACCEL * 1.02
    assert np.abs(v).max() <= RATE * 1.001
    # at the rate within 0.25 s (0.17 s at the acceleration limit, then the servo's tail)
    k = int(0.25 / dt)
    np.testing.assert_allclose(v[k:], np.tile([RATE, -RATE], (n - k, 1)), rtol=0.01)


def test_target_command_reaches_and_holds(robot):
    robot.set_state(pan=0.0, tilt=0.0)
    target = (math.radians(60.0), math.radians(-25.0))
    robot.command_neck_target(*target)
    q, v = _trace(robot, 600)  # 1.2 s
    assert np.abs(v).max() <= RATE * 1.001
    overshoot = np.max((q - target) * np.sign(target), axis=0)
    assert np.all(overshoot < math.radians(0.05))
    np.testing.assert_allclose(q[-1], target, atol=math.radians(0.05))
    robot.step(1.0)
    s = robot.neck_state()
    assert (s.pan_rad, s.tilt_rad) == pytest.approx(target, abs=math.radians(0.05))
    # a target beyond a stop is clipped to it
    robot.command_neck_target(10.0, -10.0)
    robot.step(4.0)
    s = robot.neck_state()
    assert (s.pan_rad, s.tilt_rad) == pytest.approx((PAN[1], TILT[0]), abs=math.radians(0.05))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_neck_brakes_before_its_stops(robot, sign):
    robot.set_state(pan=0.0, tilt=0.0)
    robot.command_neck(sign * RATE, sign * RATE)
    q, _ = _trace(robot, 2000)  # 4 s: long enough to reach both stops
    tol = math.radians(0.02)
    assert q[:, 0].min() >= PAN[0] - tol and q[:, 0].max() <= PAN[1] + tol
    assert q[:, 1].min() >= TILT[0] - tol and q[:, 1].max() <= TILT[1] + tol
    end = (PAN[1], TILT[1]) if sign > 0 else (PAN[0], TILT[0])
    np.testing.assert_allclose(q[-1], end, atol=math.radians(0.05))


def test_base_commands_in_robot_and_world_frames(robot):
    x0, y0 = 0.5, -1.2  # open floor between the coffee table and the TV stand
    robot.set_state(base_xy=(x0, y0), base_yaw=math.pi / 2, pan=0.0, tilt=0.0)
    robot.command_base(forward=0.3)  # robot frame: along the heading, world +y
    robot.step(1.0)
    b = robot.base_state()
    assert b.x_m == pytest.approx(x0, abs=1e-3)
    assert b.vy_m_s == pytest.approx(0.3, rel=0.01)
    assert 0.2 < b.y_m - y0 < 0.3  # ramps up at 1 m/s^2, then 0.3 m/s
    robot.command_base(9.0, 0.0, 9.0, frame="world")  # clipped to 0.5 m/s and 90 deg/s
    robot.step(1.0)
    b = robot.base_state()
    assert b.vx_m_s == pytest.approx(0.5, rel=0.01)
    assert b.vy_m_s == pytest.approx(0.0, abs=1e-3)
    assert b.yaw_rate_rad_s == pytest.approx(math.pi / 2, rel=0.01)
    robot.stop()
    robot.step(1.0)
    b = robot.base_state()
    assert abs(b.vx_m_s) < 1e-3 and abs(b.yaw_rate_rad_s) < 1e-3
    # the rig moved with the base and the neck follows it
    T = robot.link_poses()
    assert set(T) == set(BODY_NAMES)
    np.testing.assert_allclose(T["robot_tilt"][:2, 3], (b.x_m, b.y_m), atol=1e-9)


def test_cameras_follow_the_joints_and_match_mujoco(robot, tmp_path):
    """T_world_cam is MuJoCo's camera pose in OpenCV axes; the Frame records it; a depth
    pixel back-projected with it lands where a ray cast through MuJoCo hits."""
    from pfmf.sim.io import read_frame, write_frame

    robot.set_state(base_xy=(1.4, 0.9), base_yaw=-2.4, pan=0.3, tilt=-0.2)
    robot.command_neck(0.8, -0.5)
    robot.command_base(0.2, 0.1, 0.3)
    robot.step()
    T_tilt = robot.link_poses()["robot_tilt"]
    with SensorRig(robot) as sensor:
        frame = sensor.capture(np.random.default_rng(0))
        depth = sensor.render_depth("ccd_left")
    d = robot.data
    for name in CAMERA_NAMES:
        c = robot.model.camera(name).id
        T = robot.T_world_cam(name)
        np.testing.assert_allclose(T[:3, :3], d.cam_xmat[c].reshape(3, 3) @ CV_TO_MJ, atol=1e-12)
        np.testing.assert_allclose(T[:3, 3], d.cam_xpos[c], atol=1e-12)
        np.testing.assert_allclose(T, T_tilt @ T_tilt_rig() @ T_rig_cam(robot.rig, name),
                                   atol=1e-9)
        np.testing.assert_allclose(frame.cameras[name].T_world_cam, T, atol=1e-12)
    np.testing.assert_allclose(robot.T_world_rig, robot.T_world_cam("tof"), atol=1e-12)
    write_frame(tmp_path / "f", frame, robot)
    back = read_frame(tmp_path / "f")
    for name in CAMERA_NAMES:
        np.testing.assert_allclose(back.cameras[name].T_world_cam, robot.T_world_cam(name),
                                   atol=1e-12)
    T = robot.T_world_cam("ccd_left")
    K = sensor.K["ccd_left"]
    hit = np.zeros(1, np.int32)
    checked = 0
    for u, v in [(320, 240), (100, 60), (560, 420), (80, 400)]:
        z = depth[v, u]
        if not np.isfinite(z):
            continue
        ray = T[:3, :3] @ np.array([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], 1.0])
        p = T[:3, 3] + z * ray
        dist = mujoco.mj_ray(robot.model, d, T[:3, 3], ray / np.linalg.norm(ray),
                             np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, hit)
        assert T[:3, 3] + dist * ray / np.linalg.norm(ray) == pytest.approx(p, abs=0.01)
        checked += 1
    assert checked >= 3


POSES = [(p, t) for p in (-159.0, -100.0, -30.0, 0.0, 45.0, 110.0, 159.0)
         for t in (-47.0, -20.0, 0.0, 31.0)]


def test_own_body_never_fills_the_view(robot):
    """Across the pan and tilt range, the robot's own geoms cover under 0.5 % of any head
    camera's image (the housing sits behind the lenses, the base below the view)."""
    renderers = {n: mujoco.Renderer(robot.model, *camera_size(robot.rig, n)[::-1])
                 for n in CAMERA_NAMES}
    worst = 0.0
    try:
        for r in renderers.values():
            r.enable_segmentation_rendering()
        for pan, tilt in POSES:
            robot.set_state(pan=math.radians(pan), tilt=math.radians(tilt))
            for name, r in renderers.items():
                r.update_scene(robot.data, camera=name)
                seg = r.render()
                geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] >= 0)
                own = np.zeros(seg.shape[:2], bool)
                own[geom] = robot.robot_geoms[seg[..., 0][geom]]
                worst = max(worst, own.mean())
                assert own.mean() < 0.005, (name, pan, tilt, own.mean())
    finally:
        for r in renderers.values():
            r.close()
    assert worst < 0.005


def test_robot_is_visible_to_a_third_person_camera(robot):
    robot.set_state(pan=0.0, tilt=0.0)
    b = robot.base_state()
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (b.x_m, b.y_m, 0.7)
    cam.distance, cam.azimuth, cam.elevation = 2.6, math.degrees(b.yaw_rad) + 140, -20.0
    with mujoco.Renderer(robot.model, 240, 320) as r:
        r.enable_segmentation_rendering()
        r.update_scene(robot.data, camera=cam)
        seg = r.render()
    geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 0] >= 0)
    own = np.zeros(seg.shape[:2], bool)
    own[geom] = robot.robot_geoms[seg[..., 0][geom]]
    assert own.mean() > 0.02
    for name in ("robot_shell", "robot_mast", "robot_housing"):
        assert np.any(seg[..., 0][geom] == robot.model.geom(name).id), name


def test_scene_xml_holds_the_robot_at_its_state(robot, tmp_path):
    robot.set_state(base_xy=(1.3, 0.8), base_yaw=-2.0, pan=-0.4, tilt=0.25)
    robot.command_neck(0.5, -0.3)
    robot.step()
    robot.stop()
    robot.step(0.5)
    path = robot.write_xml(tmp_path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    w = robot.model
    for name in JOINT_NAMES:  # the file starts at the world's joint state
        j = m.joint(name).id
        assert m.qpos0[m.jnt_qposadr[j]] == pytest.approx(
            robot.data.qpos[w.jnt_qposadr[w.joint(name).id]], abs=2e-5)
    for name in CAMERA_NAMES:
        c = m.camera(name).id
        np.testing.assert_allclose(d.cam_xpos[c], robot.data.cam_xpos[w.camera(name).id],
                                   atol=2e-5)
        np.testing.assert_allclose(d.cam_xmat[c], robot.data.cam_xmat[w.camera(name).id],
                                   atol=2e-5)
    for f in ("jnt_range", "actuator_ctrlrange", "actuator_forcerange", "actuator_gainprm",
              "actuator_biasprm", "dof_armature", "body_mass"):
        np.testing.assert_allclose(getattr(m, f), getattr(w, f), rtol=1e-5, atol=1e-6,
                                   err_msg=f)


def test_bad_input_is_named(robot):
    with pytest.raises(InputError, match="rides the robot's head"):
        robot.set_rig_pose(np.eye(4))
    with pytest.raises(InputError, match="outside its range"):
        RobotConfig(tilt_deg=-60.0)
    with pytest.raises(InputError, match="positive"):
        RobotConfig(neck_rate_deg_s=0.0)
    with pytest.raises(InputError, match="outside the stops"):
        robot.set_state(pan=3.0)
    with pytest.raises(InputError, match="finite"):
        robot.command_neck(float("nan"), 0.0)
    with pytest.raises(UnknownNameError, match="robot"):
        robot.command_base(0.1, frame="map")
    with pytest.raises(UnknownNameError, match="ccd_left"):
        robot.T_world_cam("thermal")


@pytest.mark.parametrize("view", [v.name for v in VIEWPOINTS[::5]])
def test_robot_at_viewpoint_looks_the_viewpoints_way(view):
    T_vp = get_viewpoint(view).T_world_rig
    cfg = robot_at_viewpoint(T_vp)
    world = build_robot_world(living_room(), rig=RigConfig(), robot=cfg)
    T = world.T_world_rig
    np.testing.assert_allclose(T[:2, 3], T_vp[:2, 3], atol=1e-9)
    assert math.degrees(math.acos(np.clip(T[:3, 2] @ T_vp[:3, 2], -1, 1))) < 0.01
