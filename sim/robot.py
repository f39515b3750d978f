"""A mobile robot carrying the sensor rig: a base on planar joints with a pan-tilt neck, the
rig's three cameras on the tilt link, every joint driven by a MuJoCo actuator.

Kinematic chain (MuJoCo bodies, all named ``robot_*``): ``robot_carriage`` slides along
world x and y (joints ``robot_x``, ``robot_y``: the base centre's world coordinates,
metres) -> ``robot_base`` turns about world z (``robot_yaw``: heading of the robot's
forward axis from world +x, counter-clockwise, radians) -> ``robot_pan`` turns about the
mast (``robot_pan``: counter-clockwise seen from above, relative to the base) ->
``robot_tilt`` pitches about its horizontal axis (``robot_tilt``: positive looks up). The
tilt link carries ``ccd_left``, ``ccd_right`` and ``tof`` at ``T_tilt_rig @
sim.rig.T_rig_cam`` (intrinsics, noise and registration as in ``sim.rig``), so the rig
follows the joints; ``RobotWorld.T_world_cam`` reads MuJoCo's own camera poses.

Actuators: one MuJoCo ``velocity`` servo per joint (``robot_*_vel``; ctrl = joint rate in
rad/s or m/s, the base's in world axes), ``ctrlrange`` the rate limit and ``forcerange``
the torque (force) that bounds the acceleration: a rate command ramps up at the limit
acceleration, then settles with the servo's time constant, and never exceeds the
commanded rate. The joints' ``range`` is the pan-tilt unit's hard stop; ``RobotWorld.step``
brakes before it, as the unit's controller would. Why velocity servos, and their measured
step response: docs/results/robot.md.

Links are counterbalanced (each link's centre of mass on its joint axis) and the geared
motors' reflected inertia is the joints' armature, so gravity and base motion put no
steady torque on the neck and the acceleration limit barely depends on the pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from pfmf.scenes.lighting import preset as lighting_preset
from pfmf.sim import lighting as _lighting
from pfmf.sim.physics import settling_physics
from pfmf.sim.rig import CAMERA_NAMES, RigConfig, T_rig_cam
from pfmf.sim.world import (
    CV_TO_MJ,
    World,
    _add_camera,
    compile_spec,
    cv_to_mj_quat,
    quality_preset,
    world_spec,
)

from pfmf.errors import InputError, UnknownNameError

#: the robot's MuJoCo joints, in ``qpos`` order
JOINT_NAMES: tuple[str, ...] = ("robot_x", "robot_y", "robot_yaw", "robot_pan", "robot_tilt")

#: the robot's bodies, root first
BODY_NAMES: tuple[str, ...] = ("robot_carriage", "robot_base", "robot_pan", "robot_tilt")

# --- geometry, metres ----------------------------------------------------------------------
_BASE_RADIUS = 0.24
"""Radius of the base's shell."""
_BASE_CLEARANCE = 0.03
"""Gap between the floor and the shell (the base rides on its joints, not on contacts)."""
_BASE_HEIGHT = 0.22
"""Height of the shell."""
_MAST_RADIUS = 0.03
_TILT_ABOVE_PAN = 0.07
"""Tilt axis above the pan link's origin (the top of the mast)."""
RIG_FORWARD_M = 0.05
"""Rig optical centre (the TOF's) ahead of the tilt axis, metres."""
RIG_UP_M = 0.045
"""Rig optical centre above the tilt axis, metres."""
_HOUSING_HALF = (0.04, 0.09, 0.03)
"""Half extents of the rig housing (forward, lateral, up)."""
_LENS_GAP = 0.004
"""The housing's front face this far behind the optical centres (never in view)."""

# --- mass properties (explicit; each centre of mass on its joint axis) -------------------
_MASS = {"robot_carriage": 12.0, "robot_base": 18.0, "robot_pan": 1.4, "robot_tilt": 1.2}
"""kg."""
_INERTIA = {"robot_carriage": (0.2, 0.2, 0.3), "robot_base": (1.4, 1.4, 0.6),
            "robot_pan": (0.004, 0.004, 0.003), "robot_tilt": (0.0045, 0.004, 0.0045)}
"""Principal moments about each body's axes, kg m^2. The tilt link's are equal about its
x and z axes: the pan inertia does not change with tilt, so pan and tilt do not couple."""
_STOP_SOLREF = (0.004, 1.0)
"""Contact model of the neck's hard stops (time constant, damping ratio): as stiff as the
physics step allows, so a joint driven into a stop overruns it by little."""
_NECK_ARMATURE = 0.02
"""Reflected inertia of each neck motor through its gearing, kg m^2."""

_MATERIALS = {  # name -> (rgba, specular, shininess)
    "robot_shell": ((0.86, 0.87, 0.89, 1.0), 0.4, 0.5),
    "robot_dark": ((0.13, 0.13, 0.14, 1.0), 0.3, 0.4),
    "robot_metal": ((0.55, 0.56, 0.58, 1.0), 0.7, 0.7),
    "robot_accent": ((0.12, 0.33, 0.62, 1.0), 0.4, 0.5),
    "robot_glass": ((0.02, 0.02, 0.03, 1.0), 0.9, 0.9),
}


@dataclass(frozen=True)
class RobotConfig:
    """The robot: where it starts, the pan-tilt unit's limits, the base's drive."""

    base_xy: tuple[float, float] = (0.0, 0.0)
    """Start position of the base centre in the world, metres."""
    base_yaw_deg: float = 0.0
    """Start heading (forward axis from world +x, counter-clockwise), degrees."""
    pan_deg: float = 0.0
    """Start pan angle, degrees."""
    tilt_deg: float = 0.0
    """Start tilt angle (positive up), degrees."""
    lens_height_m: float = 1.2
    """Height of the rig's optical centre above the floor at tilt 0, metres."""
    pan_range_deg: tuple[float, float] = (-159.0, 159.0)
    """Pan hard stops, degrees (a FLIR PTU-D46's)."""
    tilt_range_deg: tuple[float, float] = (-47.0, 31.0)
    """Tilt hard stops, degrees (down, up)."""
    neck_rate_deg_s: float = 100.0
    """Largest pan and tilt rate, degrees per second."""
    neck_accel_deg_s2: float = 600.0
    """Largest pan and tilt acceleration (the servo's torque limit), degrees per s^2."""
    neck_servo_s: float = 0.02
    """Time constant of the neck's velocity servo outside saturation, seconds."""
    base_speed_m_s: float = 0.5
    """Largest speed of the base along each world axis, metres per second."""
    base_accel_m_s2: float = 1.0
    """Largest acceleration of the base, metres per s^2."""
    base_turn_deg_s: float = 90.0
    """Largest yaw rate of the base, degrees per second."""
    base_turn_accel_deg_s2: float = 180.0
    """Largest yaw acceleration of the base, degrees per s^2."""
    base_servo_s: float = 0.05
    """Time constant of the base's velocity servos outside saturation, seconds."""
    tick_s: float = 0.1
    """Simulated time of one control tick (``RobotWorld.step``), seconds."""

    def __post_init__(self):
        for name in ("neck_rate_deg_s", "neck_accel_deg_s2", "neck_servo_s", "base_speed_m_s",
                     "base_accel_m_s2", "base_turn_deg_s", "base_turn_accel_deg_s2",
                     "base_servo_s", "tick_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"RobotConfig.{name} must be a positive number, got {v!r}")
        if not 0.6 <= self.lens_height_m <= 2.0:
            raise InputError(f"RobotConfig.lens_height_m must be in [0.6, 2.0] m, got "
                             f"{self.lens_height_m!r}")
        for name, angle, (lo, hi) in (("pan_deg", self.pan_deg, self.pan_range_deg),
                                      ("tilt_deg", self.tilt_deg, self.tilt_range_deg)):
            if not lo < hi:
                raise InputError(f"RobotConfig: the {name[:-4]} range must be (low, high), "
                                 f"got {(lo, hi)}")
            if not lo <= angle <= hi:
                raise InputError(f"RobotConfig.{name} = {angle} is outside its range "
                                 f"[{lo}, {hi}] degrees")
        if not all(math.isfinite(v) for v in (*self.base_xy, self.base_yaw_deg)):
            raise InputError("RobotConfig.base_xy and base_yaw_deg must be finite")


@dataclass(frozen=True)
class NeckState:
    """The pan-tilt unit's joint state."""

    pan_rad: float
    """Pan angle, radians (counter-clockwise seen from above, relative to the base)."""
    tilt_rad: float
    """Tilt angle, radians (positive up)."""
    pan_rate_rad_s: float
    """Pan rate, radians per second."""
    tilt_rate_rad_s: float
    """Tilt rate, radians per second."""


@dataclass(frozen=True)
class BaseState:
    """The base's planar state, world frame."""

    x_m: float
    """Base centre, world x, metres."""
    y_m: float
    """Base centre, world y, metres."""
    yaw_rad: float
    """Heading of the forward axis from world +x, counter-clockwise, radians."""
    vx_m_s: float
    """Velocity along world x, metres per second."""
    vy_m_s: float
    """Velocity along world y, metres per second."""
    yaw_rate_rad_s: float
    """Yaw rate, radians per second."""


def T_tilt_rig() -> np.ndarray:
    """(4, 4) pose of the rig frame (OpenCV axes: x right, y down, z forward) in the tilt
    link's frame (x forward, y left, z up), metres."""
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T[:3, 3] = (RIG_FORWARD_M, 0.0, RIG_UP_M)
    return T


def _pan_height(config: RobotConfig) -> float:
    """Height of the pan link's origin (top of the mast), metres."""
    return config.lens_height_m - RIG_UP_M - _TILT_ABOVE_PAN


def _axis_quat(axis, angle: float) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, np.float64), float(angle))
    return q.tolist()


def robot_at_viewpoint(T_world_rig: np.ndarray, config: RobotConfig = RobotConfig()
                       ) -> RobotConfig:
    """``config`` with the base placed and the head tilted so that the rig looks along the
    viewing direction of ``T_world_rig`` (4, 4, OpenCV axes) from above the same floor
    point (tilt clipped to its range; the height stays ``config.lens_height_m``)."""
    T = np.asarray(T_world_rig, np.float64)
    z = T[:3, 2]
    yaw = math.atan2(z[1], z[0])
    lo, hi = config.tilt_range_deg
    tilt = float(np.clip(math.degrees(math.asin(float(np.clip(z[2], -1.0, 1.0)))), lo, hi))
    t = math.radians(tilt)
    ahead = RIG_FORWARD_M * math.cos(t) - RIG_UP_M * math.sin(t)  # optical centre ahead of the mast
    x = float(T[0, 3] - ahead * math.cos(yaw))
    y = float(T[1, 3] - ahead * math.sin(yaw))
    return replace(config, base_xy=(x, y), base_yaw_deg=math.degrees(yaw), pan_deg=0.0,
                   tilt_deg=tilt)


# ----------------------------------------------------------------------------- building
def _inertial(body, name: str) -> None:
    body.explicitinertial = True
    body.mass = _MASS[name]
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = list(_INERTIA[name])


def _geom(body, name: str, gtype, material: str, *, size, pos=(0.0, 0.0, 0.0), quat=None,
          fromto=None, collide: bool = True) -> None:
    kw = dict(name=name, type=gtype, material=material, group=0,
              contype=1 if collide else 0, conaffinity=1 if collide else 0)
    g = body.add_geom(**kw)
    g.size = list(size) + [0.0] * (3 - len(size))
    if fromto is not None:
        g.fromto = list(fromto)
    else:
        g.pos = list(pos)
        if quat is not None:
            g.quat = list(quat)


def _neck_inertia() -> tuple[float, float]:
    """Largest effective inertia about the pan and the tilt axis, kg m^2."""
    tilt = _INERTIA["robot_tilt"]
    pan = _NECK_ARMATURE + _INERTIA["robot_pan"][2] + max(tilt[0], tilt[2])
    return pan, _NECK_ARMATURE + tilt[1]


def _velocity_servo(spec, joint: str, *, inertia: float, rate: float, accel: float,
                    time_s: float) -> None:
    """A ``velocity`` actuator on ``joint``: ctrl in [-rate, rate], gain ``inertia /
    time_s``, force limited to ``inertia * accel``."""
    act = spec.add_actuator(name=f"{joint}_vel", target=joint,
                            trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_velocity(kv=inertia / time_s)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [-rate, rate]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-inertia * accel, inertia * accel]


def _angle(spec: mujoco.MjSpec, rad: float) -> float:
    """An angle in the unit the spec's compiler reads (degrees or radians)."""
    return math.degrees(rad) if spec.compiler.degree else float(rad)


def _write_state(spec: mujoco.MjSpec, q: np.ndarray) -> None:
    """Make joint values ``q`` (x, y, yaw, pan, tilt; metres, radians) the spec's reference
    configuration: each joint's ``ref`` is its value and its body sits where that value
    puts it, so a model compiled from the spec starts there (``qpos0``) and the joint
    values keep their meaning."""
    x, y, yaw, pan, tilt = (float(v) for v in q)
    spec.body("robot_carriage").pos = [x, y, 0.0]
    spec.joint("robot_x").ref = x
    spec.joint("robot_y").ref = y
    spec.body("robot_base").quat = _axis_quat((0, 0, 1), yaw)
    spec.joint("robot_yaw").ref = _angle(spec, yaw)
    spec.body("robot_pan").quat = _axis_quat((0, 0, 1), pan)
    spec.joint("robot_pan").ref = _angle(spec, pan)
    spec.body("robot_tilt").quat = _axis_quat((0, -1, 0), tilt)
    spec.joint("robot_tilt").ref = _angle(spec, tilt)


def add_robot(spec: mujoco.MjSpec, rig: RigConfig, config: RobotConfig) -> None:
    """Add the robot (bodies, joints, actuators, materials) to ``spec`` with the rig's
    three cameras on its tilt link, at the start state of ``config``."""
    if not isinstance(config, RobotConfig):
        raise InputError(f"robot must be a RobotConfig, got {type(config).__name__}")
    for name, (rgba, specular, shininess) in _MATERIALS.items():
        spec.add_material(name=name, rgba=list(rgba), specular=specular, shininess=shininess)
    G = mujoco.mjtGeom
    deg = spec.compiler.degree
    pan_z = _pan_height(config)
    # carriage: the drive on world-axis slides (no geoms: the shell is the base's)
    carriage = spec.worldbody.add_body(name="robot_carriage")
    _inertial(carriage, "robot_carriage")
    for name, axis in (("robot_x", (1, 0, 0)), ("robot_y", (0, 1, 0))):
        carriage.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(axis))
    base = carriage.add_body(name="robot_base")
    _inertial(base, "robot_base")
    base.ipos = [0.0, 0.0, _BASE_CLEARANCE + _BASE_HEIGHT / 2]
    base.add_joint(name="robot_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    h2 = _BASE_HEIGHT / 2
    _geom(base, "robot_shell", G.mjGEOM_CYLINDER, "robot_shell", size=(_BASE_RADIUS, h2 - 0.015),
          pos=(0, 0, _BASE_CLEARANCE + h2 - 0.015))
    _geom(base, "robot_bumper", G.mjGEOM_CYLINDER, "robot_dark",
          size=(_BASE_RADIUS + 0.008, 0.02), pos=(0, 0, _BASE_CLEARANCE + 0.035))
    _geom(base, "robot_top", G.mjGEOM_CYLINDER, "robot_accent", size=(_BASE_RADIUS - 0.02, 0.015),
          pos=(0, 0, _BASE_CLEARANCE + _BASE_HEIGHT - 0.015))
    for k, a in enumerate((0.0, 2 * math.pi / 3, 4 * math.pi / 3)):
        r = _BASE_RADIUS - 0.07
        _geom(base, f"robot_wheel_{k}", G.mjGEOM_CYLINDER, "robot_dark",
              size=(_BASE_CLEARANCE + 0.01, 0.012),
              pos=(r * math.cos(a), r * math.sin(a), _BASE_CLEARANCE + 0.01),
              quat=_axis_quat((-math.sin(a), math.cos(a), 0.0), math.pi / 2), collide=False)
    top = _BASE_CLEARANCE + _BASE_HEIGHT
    _geom(base, "robot_mast", G.mjGEOM_CYLINDER, "robot_metal", size=(_MAST_RADIUS,),
          fromto=(0, 0, top, 0, 0, pan_z - 0.002))
    _geom(base, "robot_collar", G.mjGEOM_CYLINDER, "robot_dark", size=(_MAST_RADIUS + 0.012, 0.01),
          pos=(0, 0, pan_z - 0.012))
    # pan link: the pan-tilt unit's body and the yoke holding the tilt axle
    pan = base.add_body(name="robot_pan", pos=[0.0, 0.0, pan_z])
    _inertial(pan, "robot_pan")
    pr = config.pan_range_deg
    pan.add_joint(name="robot_pan", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                  limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=_NECK_ARMATURE,
                  range=list(pr) if deg else [math.radians(v) for v in pr],
                  solref_limit=list(_STOP_SOLREF))
    _geom(pan, "robot_ptu", G.mjGEOM_BOX, "robot_dark", size=(0.045, 0.05, 0.03),
          pos=(0, 0, 0.03))
    for side in (-1, 1):
        _geom(pan, f"robot_yoke_{'lr'[side > 0]}", G.mjGEOM_BOX, "robot_dark",
              size=(0.022, 0.008, 0.03), pos=(0, side * 0.104, _TILT_ABOVE_PAN - 0.015))
        _geom(pan, f"robot_yoke_arm_{'lr'[side > 0]}", G.mjGEOM_BOX, "robot_dark",
              size=(0.022, 0.03, 0.006), pos=(0, side * 0.074, 0.034))
    # tilt link: axle, payload plate and the rig housing with its three windows
    tilt = pan.add_body(name="robot_tilt", pos=[0.0, 0.0, _TILT_ABOVE_PAN])
    _inertial(tilt, "robot_tilt")
    tr = config.tilt_range_deg
    tilt.add_joint(name="robot_tilt", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0],
                   limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=_NECK_ARMATURE,
                   range=list(tr) if deg else [math.radians(v) for v in tr],
                   solref_limit=list(_STOP_SOLREF))
    _geom(tilt, "robot_axle", G.mjGEOM_CYLINDER, "robot_metal", size=(0.014,),
          fromto=(0, -0.1, 0, 0, 0.1, 0))
    hx, hy, hz = _HOUSING_HALF
    front = RIG_FORWARD_M - _LENS_GAP
    _geom(tilt, "robot_plate", G.mjGEOM_BOX, "robot_metal", size=(0.045, 0.05, 0.004),
          pos=(0, 0, RIG_UP_M - hz - 0.004))
    _geom(tilt, "robot_housing", G.mjGEOM_BOX, "robot_shell", size=(hx, hy, hz),
          pos=(front - hx, 0, RIG_UP_M))
    T_tr = T_tilt_rig()
    for name in CAMERA_NAMES:
        T = T_tr @ T_rig_cam(rig, name)
        p = T[:3, 3]
        if name == "tof":
            _geom(tilt, "robot_window_tof", G.mjGEOM_BOX, "robot_glass",
                  size=(0.0015, 0.03, 0.02), pos=(front + 0.0015 - 0.002, p[1], p[2]),
                  collide=False)
        else:
            _geom(tilt, f"robot_window_{name}", G.mjGEOM_CYLINDER, "robot_glass",
                  size=(0.014, 0.0015), pos=(front + 0.0015 - 0.002, p[1], p[2]),
                  quat=_axis_quat((0, 1, 0), math.pi / 2), collide=False)
        _add_camera(tilt, rig, name, pos=p, quat=cv_to_mj_quat(T[:3, :3]))
    spec.add_exclude(bodyname1="robot_base", bodyname2="robot_tilt")
    # actuators: velocity servos, force-limited to the acceleration limits
    i_pan, i_tilt = _neck_inertia()
    rate, acc = math.radians(config.neck_rate_deg_s), math.radians(config.neck_accel_deg_s2)
    _velocity_servo(spec, "robot_pan", inertia=i_pan, rate=rate, accel=acc,
                    time_s=config.neck_servo_s)
    _velocity_servo(spec, "robot_tilt", inertia=i_tilt, rate=rate, accel=acc,
                    time_s=config.neck_servo_s)
    mass = sum(_MASS.values())
    for joint in ("robot_x", "robot_y"):
        _velocity_servo(spec, joint, inertia=mass, rate=config.base_speed_m_s,
                        accel=config.base_accel_m_s2, time_s=config.base_servo_s)
    i_yaw = (_INERTIA["robot_base"][2] + _INERTIA["robot_pan"][2]
             + max(_INERTIA["robot_tilt"][0], _INERTIA["robot_tilt"][2]))
    _velocity_servo(spec, "robot_yaw", inertia=i_yaw, rate=math.radians(config.base_turn_deg_s),
                    accel=math.radians(config.base_turn_accel_deg_s2), time_s=config.base_servo_s)
    _write_state(spec, np.array([*config.base_xy, math.radians(config.base_yaw_deg),
                                 math.radians(config.pan_deg), math.radians(config.tilt_deg)]))


# ----------------------------------------------------------------------------- the world
def build_robot_world(desc, *, rig: RigConfig, robot: RobotConfig = RobotConfig(),
                      quality: str = "fast") -> RobotWorld:
    """Compile ``desc`` (a ``scenes.description.WorldDesc``) with ``robot`` in it, the rig's
    cameras on its head; lamps start at the ``normal`` preset as in ``build_world``."""
    preset = quality_preset(quality)
    spec = world_spec(desc, rig=rig, preset=preset)
    add_robot(spec, rig, robot)
    world = RobotWorld(spec, compile_spec(spec, desc), desc, rig, preset, robot)
    _lighting.apply(world.model, lighting_preset("normal", desc.lamps))
    return world


class RobotWorld(World):
    """A World holding the robot: its rig cameras ride the tilt link.

    Commands (``command_neck``, ``command_neck_target``, ``command_base``, ``stop``) hold
    until replaced; ``step`` advances physics by a control tick, applying them through the
    actuators. ``T_world_cam`` and ``T_world_rig`` are MuJoCo's camera poses in OpenCV
    axes, so ``sim.rig.SensorRig.capture`` renders, and its Frame records, the current
    joint state. ``to_xml`` writes the robot at its current joint state.
    """

    def __init__(self, spec: mujoco.MjSpec, model: mujoco.MjModel, desc, rig: RigConfig,
                 quality, config: RobotConfig):
        super().__init__(spec, model, desc, rig, quality)
        self.robot = config
        m = model
        jid = [m.joint(n).id for n in JOINT_NAMES]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jid])
        self._dadr = np.array([m.jnt_dofadr[j] for j in jid])
        self._act = np.array([m.actuator(f"{n}_vel").id for n in JOINT_NAMES])
        body_ids = {m.body(n).id for n in BODY_NAMES}
        #: (ngeom,) bool: the geoms of the robot's own body
        self.robot_geoms = np.isin(m.geom_bodyid, list(body_ids))
        self._neck_lo = np.array([m.jnt_range[jid[3], 0], m.jnt_range[jid[4], 0]])
        self._neck_hi = np.array([m.jnt_range[jid[3], 1], m.jnt_range[jid[4], 1]])
        self._rate = math.radians(config.neck_rate_deg_s)
        # brake before a stop or a target at most of the limit acceleration (servo lag)
        self._brake = 0.8 * math.radians(config.neck_accel_deg_s2)
        self._neck_mode = "rate"
        self._neck_cmd = np.zeros(2)
        self._base_cmd = np.zeros(3)
        self._base_frame = "robot"
        settling_physics(m, self.free_bodies)
        self.stop()
        self.forward()

    # --- state -----------------------------------------------------------------------
    def neck_state(self) -> NeckState:
        """Pan and tilt angles (radians) and rates (radians per second) now."""
        q, v = self.data.qpos[self._qadr[3:]], self.data.qvel[self._dadr[3:]]
        return NeckState(float(q[0]), float(q[1]), float(v[0]), float(v[1]))

    def base_state(self) -> BaseState:
        """Base position, heading and their rates now (world frame)."""
        q, v = self.data.qpos[self._qadr[:3]], self.data.qvel[self._dadr[:3]]
        return BaseState(*(float(a) for a in q), *(float(a) for a in v))

    def neck_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high): (2,) pan and tilt hard stops, radians."""
        return self._neck_lo.copy(), self._neck_hi.copy()

    def link_poses(self) -> dict[str, np.ndarray]:
        """Robot body name -> (4, 4) pose in the world (MuJoCo body axes: x forward, y
        left, z up), metres."""
        out = {}
        for name in BODY_NAMES:
            b = self.model.body(name).id
            T = np.eye(4)
            T[:3, :3] = self.data.xmat[b].reshape(3, 3)
            T[:3, 3] = self.data.xpos[b]
            out[name] = T
        return out

    # --- commands --------------------------------------------------------------------
    def command_neck(self, pan_rate: float, tilt_rate: float) -> None:
        """Drive the neck at ``pan_rate``, ``tilt_rate`` (radians per second, clipped to the
        rate limit; the joints brake before their stops)."""
        cmd = np.array([pan_rate, tilt_rate], np.float64)
        if not np.all(np.isfinite(cmd)):
            raise InputError(f"neck rates must be finite, got {cmd.tolist()}")
        self._neck_mode = "rate"
        self._neck_cmd = np.clip(cmd, -self._rate, self._rate)

    def command_neck_target(self, pan: float, tilt: float) -> None:
        """Turn the neck to ``pan``, ``tilt`` (radians, clipped to the stops) at up to the
        rate limit, decelerating into the target, and hold it there."""
        cmd = np.array([pan, tilt], np.float64)
        if not np.all(np.isfinite(cmd)):
            raise InputError(f"neck target must be finite, got {cmd.tolist()}")
        self._neck_mode = "target"
        self._neck_cmd = np.clip(cmd, self._neck_lo, self._neck_hi)

    def command_base(self, forward: float = 0.0, left: float = 0.0, turn: float = 0.0, *,
                     frame: str = "robot") -> None:
        """Drive the base: ``forward``, ``left`` (metres per second, along the robot's own
        axes with ``frame="robot"``, along world x and y with ``frame="world"``) and
        ``turn`` (yaw rate, radians per second). The actuators act along world axes: a
        robot-frame command is turned into world axes at every physics step."""
        if frame not in ("robot", "world"):
            raise UnknownNameError("base command frame", frame, ("robot", "world"))
        cmd = np.array([forward, left, turn], np.float64)
        if not np.all(np.isfinite(cmd)):
            raise InputError(f"base command must be finite, got {cmd.tolist()}")
        self._base_cmd = cmd
        self._base_frame = frame

    def stop(self) -> None:
        """Command zero rates to every joint."""
        self.command_neck(0.0, 0.0)
        self.command_base(0.0, 0.0, 0.0)

    def _neck_ctrl(self) -> np.ndarray:
        q = self.data.qpos[self._qadr[3:]]
        # the servo lags its command by about its time constant: brake that much earlier
        lag = self.data.qvel[self._dadr[3:]] * self.robot.neck_servo_s
        if self._neck_mode == "target":
            e = self._neck_cmd - q
            # square-root braking profile far from the target, linear near it (no chatter)
            brake = np.sqrt(2.0 * self._brake * np.maximum(np.abs(e) - lag * np.sign(e), 0.0))
            v = np.sign(e) * np.minimum(brake, np.abs(e) / (4.0 * self.robot.neck_servo_s))
        else:
            v = self._neck_cmd.copy()
        up = np.sqrt(2.0 * self._brake * np.maximum(self._neck_hi - q - lag, 0.0))
        down = np.sqrt(2.0 * self._brake * np.maximum(q - self._neck_lo + lag, 0.0))
        return np.clip(np.clip(v, -down, up), -self._rate, self._rate)

    def _base_ctrl(self) -> np.ndarray:
        f, lft, turn = self._base_cmd
        if self._base_frame == "world":
            return np.array([f, lft, turn])
        yaw = float(self.data.qpos[self._qadr[2]])
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * f - s * lft, s * f + c * lft, turn])

    def step(self, duration_s: float | None = None) -> float:
        """Advance physics by ``duration_s`` (default one control tick, ``tick_s``),
        applying the commands at every physics step; positions and camera poses are then
        recomputed for the new state. Returns the simulated time advanced, seconds."""
        dt = float(self.model.opt.timestep)
        duration = self.robot.tick_s if duration_s is None else float(duration_s)
        if not (math.isfinite(duration) and duration >= 0):
            raise InputError(f"step duration must be >= 0 s, got {duration_s!r}")
        n = int(round(duration / dt))
        ctrl = self.data.ctrl
        for _ in range(n):
            ctrl[self._act[3:]] = self._neck_ctrl()
            ctrl[self._act[:3]] = self._base_ctrl()
            mujoco.mj_step(self.model, self.data)
        self.forward()
        return n * dt

    def set_state(self, *, base_xy=None, base_yaw: float | None = None,
                  pan: float | None = None, tilt: float | None = None) -> None:
        """Put the robot at a pose (metres, radians; None keeps a value) at rest, without
        dynamics: for starting an episode, not for moving during one."""
        q = self.data.qpos[self._qadr].copy()
        if base_xy is not None:
            q[:2] = np.asarray(base_xy, np.float64)
        if base_yaw is not None:
            q[2] = float(base_yaw)
        if pan is not None:
            q[3] = float(pan)
        if tilt is not None:
            q[4] = float(tilt)
        if not np.all(np.isfinite(q)):
            raise InputError("robot state must be finite")
        if np.any(q[3:] < self._neck_lo - 1e-9) or np.any(q[3:] > self._neck_hi + 1e-9):
            raise InputError(f"neck angles {np.degrees(q[3:]).round(2).tolist()} deg are "
                             f"outside the stops {np.degrees(self._neck_lo).round(1).tolist()}"
                             f" .. {np.degrees(self._neck_hi).round(1).tolist()}")
        self.data.qpos[self._qadr] = q
        self.data.qvel[self._dadr] = 0.0
        self.stop()
        self.forward()

    # --- rig -------------------------------------------------------------------------
    def T_world_cam(self, name: str) -> np.ndarray:
        """(4, 4) pose of rig camera ``name`` in the world, OpenCV axes, from MuJoCo's
        camera pose (``data.cam_xpos``, ``data.cam_xmat``) at the current state."""
        if name not in self.camera_ids:
            raise UnknownNameError("camera", name, CAMERA_NAMES)
        c = self.camera_ids[name]
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[c].reshape(3, 3) @ CV_TO_MJ
        T[:3, 3] = self.data.cam_xpos[c]
        return T

    @property
    def T_world_rig(self) -> np.ndarray:
        """(4, 4) pose of the rig frame (the TOF camera) in the world, OpenCV axes."""
        return self.T_world_cam("tof") @ np.linalg.inv(T_rig_cam(self.rig, "tof"))

    def set_rig_pose(self, T_world_rig: np.ndarray) -> None:
        """Not available: a robot world's rig follows the joints (use ``set_state`` or the
        commands)."""
        raise InputError("a robot world's rig rides the robot's head: move it with "
                         "set_state or command_neck / command_base and step")

    # --- files -----------------------------------------------------------------------
    def _synced_spec(self) -> mujoco.MjSpec:
        s = super()._synced_spec()
        _write_state(s, self.data.qpos[self._qadr])
        return s
