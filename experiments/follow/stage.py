"""The world of a follow episode: the living room, the target where its motion starts, the
robot on the open floor with its head turned to the target, the motion's physics
(``sim.motion``), and a reset that puts every bit of state back for a seeded rerun.
"""

from __future__ import annotations

import pfmf.sim.gl  # noqa: F401  (chooses MuJoCo's offscreen backend before mujoco loads)

# isort: split
import math

import mujoco
import numpy as np
from pfmf.scenes import episode as E
from pfmf.scenes.catalogue import get_object
from pfmf.scenes.lighting import preset as lighting_preset
from pfmf.scenes.room import living_room
from pfmf.sim import lighting as sim_lighting
from pfmf.sim.motion import MotionDriver, prepare_spec
from pfmf.sim.rig import RigConfig
from pfmf.sim.robot import RobotConfig, RobotWorld, add_robot
from pfmf.sim.world import compile_spec, quality_preset, world_spec

INSTANCE = 1
"""Instance id of the target in the segmentation."""


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def start_pose(motion: str, obj: str) -> tuple[np.ndarray, tuple, float, float]:
    """(body position (3,), quat, z of the body on its start support, z on its end support)
    of ``obj`` at the start of ``motion``."""
    rest = float(get_object(obj).rest_height_m)
    if motion == "carry":
        x, y = E.TABLE_START
        z0, z1 = E.TABLE_Z - rest + 0.002, E.STAND_Z - rest + 0.002
    elif motion == "push":
        x, y = E.PUSH_START
        z0 = z1 = E.TABLE_Z - rest + 0.002
    else:
        x, y = E.ROLL_START
        z0 = z1 = -rest + 0.002
    # front of the catalogue objects (body +y) towards the robot
    yaw = math.atan2(E.ROBOT_XY[1] - y, E.ROBOT_XY[0] - x) - math.pi / 2
    return np.array([x, y, z0]), _yaw_quat(yaw), z0, z1


def aim(robot: RobotConfig, target) -> tuple[float, float]:
    """(pan, tilt) in degrees that point the head of a robot at ``robot``'s base pose at
    world point ``target`` (clipped to the stops)."""
    dx, dy = target[0] - robot.base_xy[0], target[1] - robot.base_xy[1]
    pan = math.degrees(math.atan2(dy, dx)) - robot.base_yaw_deg
    pan = (pan + 180.0) % 360.0 - 180.0
    tilt = math.degrees(math.atan2(target[2] - robot.lens_height_m, math.hypot(dx, dy)))
    lo, hi = robot.pan_range_deg
    tlo, thi = robot.tilt_range_deg
    return float(np.clip(pan, lo, hi)), float(np.clip(tilt, tlo, thi))


class EpisodeWorld:
    """A compiled episode: ``world`` (a ``sim.robot.RobotWorld``), ``driver`` (the target's
    motion), ``body`` (the target's MuJoCo body); ``reset()`` restores the start state."""

    def __init__(self, episode: E.Episode, *, rig: RigConfig | None = None,
                 quality: str = "fast"):
        self.episode = episode
        rig = RigConfig() if rig is None else rig
        asset = get_object(episode.object)
        pos, quat, z0, z1 = start_pose(episode.motion, episode.object)
        frag = asset.world_fragment(INSTANCE, tuple(pos), quat)
        desc = living_room().merged(frag, name=f"follow_{episode.object}")
        self.body = frag.bodies[0].name
        base = RobotConfig(base_xy=E.ROBOT_XY, base_yaw_deg=E.ROBOT_YAW_DEG,
                           tick_s=episode.tick_s)
        centre = pos + np.array([0.0, 0.0, float(asset.size_m[2]) / 2.0])
        pan, tilt = aim(base, centre)
        robot = RobotConfig(base_xy=E.ROBOT_XY, base_yaw_deg=E.ROBOT_YAW_DEG, pan_deg=pan,
                            tilt_deg=tilt, tick_s=episode.tick_s)
        preset = quality_preset(quality)
        spec = world_spec(desc, rig=rig, preset=preset)
        add_robot(spec, rig, robot)
        prepare_spec(spec, episode.motion, self.body, pos, quat)
        self.world = RobotWorld(spec, compile_spec(spec, desc), desc, rig, preset, robot)
        self.normal = lighting_preset("normal", desc.lamps)
        sim_lighting.apply(self.world.model, self.normal)
        self.driver = MotionDriver(self.world.model, self.world.data, episode.motion,
                                   self.body, z_start=z0, z_end=z1)
        self._start = (math.radians(pan), math.radians(tilt))
        self.time = 0.0
        self.reset()

    def reset(self) -> None:
        """Every bit of physics state back to the start (``mj_resetData``, then the robot's
        head aimed at the target and the motion's inputs at time 0)."""
        w = self.world
        mujoco.mj_resetData(w.model, w.data)
        self.driver.reset()
        w.set_state(pan=self._start[0], tilt=self._start[1])
        self.time = 0.0
        sim_lighting.apply(w.model, self.normal)

    def advance(self, substep_s: float = 0.01) -> None:
        """One control tick of physics: the robot's commands held, the motion's inputs set
        before every ``substep_s`` of it."""
        n = max(1, int(round(self.episode.tick_s / substep_s)))
        sub = self.episode.tick_s / n
        for _ in range(n):
            self.driver.apply(self.time)
            self.time += self.world.step(sub)

    def target_position(self) -> np.ndarray:
        """The target's centre of mass now (3,), world metres."""
        return self.driver.target_position()
