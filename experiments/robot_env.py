"""What every robot environment shares: the rig's observation (colour, registered depth, raw
TOF depth, neck state; the base's state for tasks that drive it), its bounds, and a
Gymnasium base class that renders the last frame and closes the renderers.

``pfmf/ActiveTrack-v0`` (``experiments.follow.gym_env``) and ``pfmf/ObjectSearch-v0``
(``experiments.search.gym_env``) build on it; ``pfmf search`` hands its policies the same
observation without Gymnasium (the numpy parts here need none of it).
"""

from __future__ import annotations

import math

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
    _Env = gym.Env
except ModuleNotFoundError:  # the gym extra is not installed: the numpy parts still work
    gym = spaces = None
    _Env = object

DEPTH_MAX_M = 20.0
"""Upper bound of the depth observations, metres."""
BASE_SPAN_M = 10.0
"""Bound of the base position observation (either axis), metres."""


def observation_bounds(world, rig, *, base: bool = False) -> dict[str, tuple]:
    """Observation key -> (low, high, shape, dtype) of a robot world's rig frame:
    ``colour`` (H, W, 3) uint8, ``depth`` (H, W) and ``tof_depth`` float32 metres,
    ``neck`` (4,) pan, tilt (rad), their rates (rad/s); with ``base`` also ``base`` (6,)
    x, y (m), yaw (rad), their rates (m/s, rad/s)."""
    lo, hi = world.neck_limits()
    rate = math.radians(world.robot.neck_rate_deg_s)
    cw, ch = rig.config.ccd.width, rig.config.ccd.height
    tw, th = rig.config.tof.width, rig.config.tof.height
    out = {
        "colour": (0, 255, (ch, cw, 3), np.uint8),
        "depth": (0.0, DEPTH_MAX_M, (ch, cw), np.float32),
        "tof_depth": (0.0, DEPTH_MAX_M, (th, tw), np.float32),
        "neck": (np.array([lo[0], lo[1], -2 * rate, -2 * rate], np.float32),
                 np.array([hi[0], hi[1], 2 * rate, 2 * rate], np.float32), (4,), np.float32),
    }
    if base:
        v = 2.0 * world.robot.base_speed_m_s
        w = 2.0 * math.radians(world.robot.base_turn_deg_s)
        out["base"] = (np.array([-BASE_SPAN_M, -BASE_SPAN_M, -math.pi, -v, -v, -w], np.float32),
                       np.array([BASE_SPAN_M, BASE_SPAN_M, math.pi, v, v, w], np.float32),
                       (6,), np.float32)
    return out


def _metres(d) -> np.ndarray:
    d = np.nan_to_num(np.asarray(d, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(d, 0.0, DEPTH_MAX_M)


def rig_observation(frame, world, bounds: dict[str, tuple]) -> dict[str, np.ndarray]:
    """The observation of ``frame`` (a ``sim.frame.Frame`` of ``world``) within ``bounds``
    (``observation_bounds``): RGB colour, depths with 0 where invalid, joint states."""
    n = world.neck_state()
    lo, hi = bounds["neck"][:2]
    obs = {"colour": np.ascontiguousarray(frame.colour[:, :, ::-1]),
           "depth": _metres(frame.depth), "tof_depth": _metres(frame.tof_depth),
           "neck": np.clip(np.array([n.pan_rad, n.tilt_rad, n.pan_rate_rad_s,
                                     n.tilt_rate_rad_s], np.float32), lo, hi)}
    if "base" in bounds:
        b = world.base_state()
        yaw = (b.yaw_rad + math.pi) % (2 * math.pi) - math.pi
        lo, hi = bounds["base"][:2]
        obs["base"] = np.clip(np.array([b.x_m, b.y_m, yaw, b.vx_m_s, b.vy_m_s,
                                        b.yaw_rate_rad_s], np.float32), lo, hi)
    return obs


class RobotEnv(_Env):
    """Base of the robot environments: ``observation_space`` from ``observation_bounds``
    (plus ``extra`` spaces), ``render`` the last frame (``self.frame``) as RGB, ``close``
    the renderers in ``self._sensors``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def _init_base(self, render_mode, tick_s: float) -> None:
        from pfmf.errors import UnknownNameError

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UnknownNameError("render mode", render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, int(round(1.0 / tick_s)))}
        self.frame = None
        self._sensors: list = []

    def _observation_space(self, world, rig, *, base: bool = False, extra=None):
        self._bounds = observation_bounds(world, rig, base=base)
        d = {k: spaces.Box(lo, hi, shape, dtype) for k, (lo, hi, shape, dtype)
             in self._bounds.items()}
        d.update(extra or {})
        return spaces.Dict(d)

    def _rig_observation(self, frame, world) -> dict[str, np.ndarray]:
        self.frame = frame
        return rig_observation(frame, world, self._bounds)

    def render(self):
        if self.render_mode == "rgb_array" and self.frame is not None:
            return np.ascontiguousarray(self.frame.colour[:, :, ::-1])
        return None

    def close(self):
        for sensor in self._sensors:
            sensor.close()
        self._sensors = []


def run_policy(env, policy, seed: int) -> tuple[list, float, bool, bool, dict]:
    """One episode of ``env`` (a Gymnasium environment) from ``reset(seed=seed)`` driven by
    ``policy`` (``reset(info)`` and ``act(obs, info) -> action``; None: the action space's
    samples, seeded with ``seed``) -> (every observation, the return, terminated, truncated,
    the last info)."""
    obs, info = env.reset(seed=seed)
    if policy is not None:
        policy.reset(info)
    env.action_space.seed(seed)
    seen, ret = [obs], 0.0
    while True:
        action = env.action_space.sample() if policy is None else policy.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        seen.append(obs)
        ret += float(reward)
        if terminated or truncated:
            return seen, ret, terminated, truncated, info
