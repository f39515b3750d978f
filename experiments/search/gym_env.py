"""``pfmf/ObjectSearch-v0``: the search episode as a Gymnasium environment.

Importing this module registers the id (``import pfmf.experiments.search.gym_env``, then
``gymnasium.make("pfmf/ObjectSearch-v0", ...)``); it needs the ``gym`` extra. It is built
from the parts ``pfmf/ActiveTrack-v0`` uses (``experiments.robot_env``) and the episode of
``pfmf search`` (``experiments.search.stage``).

- Observation (``Dict``): ``colour``, ``depth``, ``tof_depth``, ``neck`` as ActiveTrack-v0's;
  ``base`` (6,) float32 x, y (m), yaw (rad), their rates; ``target`` the sought object's
  index in ``scenes.catalogue.OBJECT_NAMES`` (``Discrete(18)``).
- Action (``Dict``): ``velocity`` (5,) float32 pan and tilt rates (rad/s), forward and left
  speeds (m/s, robot frame), turn rate (rad/s), within the robot's limits; ``stop``
  ``Discrete(3)``: 0 go on, 1 stop on ``box``, 2 "not here"; ``box`` (4,) float32 (x, y, w,
  h) pixels of the last colour frame (read only when ``stop`` is 1).
- Reward: ``-TICK_COST`` per tick; at a stop ``+1`` for a success (``search.stage``: IoU >=
  0.5 with the true box, within 2 m, visible) and for "not here" when the object is absent.
- ``terminated`` at a stop; ``truncated`` by the time limit (``max_episode_steps``, default
  100 ticks of 0.5 s).
- ``reset(seed=...)`` draws from ``self.np_random``: the object and condition among the ones
  given, one of ``rooms`` rooms (synthesised from ``room_seed``), whether the object is
  absent (probability ``absent_share``), the start pose and the sensor noise stream.

``info`` holds ``object``, ``tick``, ``time_s``, ``K``, ``T_world_ccd``, ``floor`` (the
room's free-floor grid) and ``present``; ``env.unwrapped.frame`` is the last frame and
``env.unwrapped.stage`` the room, which ``BuiltinPolicy`` (``scan``, ``random``,
``oracle`` of ``experiments.search.policy``) reads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ModuleNotFoundError:  # the gym extra is not installed
    raise ModuleNotFoundError("pfmf/ObjectSearch-v0 needs gymnasium>=1.0,<2: pip install "
                              "'pfmf[gym]' (or pip install 'gymnasium>=1.0,<2')") from None
from pfmf.experiments.robot_env import RobotEnv
from pfmf.experiments.search.stage import (
    MAX_TICKS,
    TICK_S,
    RoomSynthesiser,
    SearchEpisode,
    SearchStage,
    check_condition,
    check_object,
    draw_start,
)
from pfmf.scenes.catalogue import OBJECT_NAMES

ENV_ID = "pfmf/ObjectSearch-v0"
TICK_COST = 0.01
"""Reward taken off per tick."""
_CACHE = 4
"""Rooms kept compiled (each holds a renderer)."""


def _names(value, check) -> tuple[str, ...]:
    names = (value,) if isinstance(value, str) else tuple(value)
    return tuple(check(n) for n in names)


class ObjectSearchEnv(RobotEnv):
    """Find a named object in a room with the robot, or say it is not there."""

    def __init__(self, render_mode: str | None = None, *, objects: str | Sequence[str] =
                 "tea_box", conditions: str | Sequence[str] = "normal", rooms: int = 2,
                 absent_share: float = 0.0, room_seed: int = 0, ticks: int = MAX_TICKS,
                 tick_s: float = TICK_S, quality: str = "fast"):
        from pfmf.errors import InputError

        self._init_base(render_mode, float(tick_s))
        self.objects = _names(objects, check_object)
        self.conditions = _names(conditions, check_condition)
        if int(rooms) != rooms or rooms < 1:
            raise InputError(f"rooms must be an integer >= 1, got {rooms!r}")
        if not 0.0 <= absent_share <= 1.0:
            raise InputError(f"absent_share must be in [0, 1], got {absent_share!r}")
        self.rooms, self.absent_share, self.room_seed = int(rooms), float(absent_share), room_seed
        self.ticks, self.tick_s, self.quality = int(ticks), float(tick_s), quality
        self._synth = RoomSynthesiser()
        self._stages: dict[tuple, SearchStage] = {}
        stage = self._stage(self.objects[0], 0, self.absent_share < 1.0)
        w = stage.world
        rate = math.radians(w.robot.neck_rate_deg_s)
        v, turn = w.robot.base_speed_m_s, math.radians(w.robot.base_turn_deg_s)
        self.observation_space = self._observation_space(
            w, stage.sensor, base=True, extra={"target": spaces.Discrete(len(OBJECT_NAMES))})
        cw, ch = stage.sensor.config.ccd.width, stage.sensor.config.ccd.height
        hi = np.array([rate, rate, v, v, turn], np.float32)
        self.action_space = spaces.Dict({
            "velocity": spaces.Box(-hi, hi, (5,), np.float32),
            "stop": spaces.Discrete(3),
            "box": spaces.Box(np.zeros(4, np.float32), np.array([cw, ch, cw, ch], np.float32),
                              (4,), np.float32),
        })
        self.stage = None
        self.episode = None

    def _stage(self, obj: str, index: int, present: bool) -> SearchStage:
        key = (obj, index, present)
        if key not in self._stages:
            if len(self._stages) >= _CACHE:
                old = next(iter(self._stages))
                self._stages.pop(old).close()
            spec = self._synth.spec(self.room_seed, obj, index, present)
            self._stages[key] = SearchStage(spec, obj, quality=self.quality, tick_s=self.tick_s)
        return self._stages[key]

    # --- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        r = self.np_random
        obj = self.objects[int(r.integers(len(self.objects)))]
        cond = self.conditions[int(r.integers(len(self.conditions)))]
        index = int(r.integers(self.rooms))
        present = bool(r.random() >= self.absent_share)
        self.stage = self._stage(obj, index, present)
        self.episode = SearchEpisode(self.stage, cond, ticks=self.ticks,
                                     noise_seed=int(r.integers(2 ** 62)))
        self.episode.reset(draw_start(self.stage, r))
        self._meta = {"object": obj, "condition": cond, "room": index, "present": present}
        return self._observe()

    def step(self, action):
        ep = self.episode
        stop = int(np.asarray(action["stop"]).reshape(()))
        if stop == 1:
            judged = ep.judge([float(v) for v in np.asarray(action["box"]).reshape(4)])
            obs, info = self._observe(capture=False)
            info.update(judged=judged, answer="here")
            return obs, float(judged["success"]) - TICK_COST, True, False, info
        if stop == 2:
            obs, info = self._observe(capture=False)
            info.update(answer="not_here")
            return obs, float(not self._meta["present"]) - TICK_COST, True, False, info
        sp = self.action_space["velocity"]
        ep.step(np.clip(np.asarray(action["velocity"], np.float64).reshape(5), sp.low, sp.high))
        obs, info = self._observe()
        return obs, -TICK_COST, False, ep.tick >= self.ticks, info

    def close(self):
        for stage in self._stages.values():
            stage.close()
        self._stages = {}
        super().close()

    # --- helpers ---------------------------------------------------------------------------
    def _observe(self, capture: bool = True):
        ep = self.episode
        if capture or ep.frame is None:
            frame, _ = ep.observe()
        obs = self._rig_observation(ep.frame, self.stage.world)
        obs["target"] = OBJECT_NAMES.index(self._meta["object"])
        f = ep.frame
        info = {"tick": ep.tick, "time_s": ep.time, "K": f.K.copy(),
                "T_world_ccd": f.T_world_ccd.copy(), "floor": self.stage.floor, **self._meta}
        return obs, info


class BuiltinPolicy:
    """A built-in search policy (``scan``, ``random``, ``oracle``) acting through the
    environment; ``detector`` a ``search.detectors.SearchDetector`` (None for ``oracle``)."""

    def __init__(self, env: ObjectSearchEnv, name: str = "scan", *, detector=None,
                 seed: int = 0):
        self.env, self.name, self.detector, self.seed = env, name, detector, seed

    def reset(self, info: dict) -> None:
        from pfmf.experiments.search.policy import make_policy

        env = self.env
        rng = np.random.default_rng(self.seed)
        self.policy = make_policy(self.name, env.stage, self.detector, info["object"],
                                  rng=rng, seed=self.seed, ticks=env.ticks)
        self.policy.reset({**info, "frame": env.frame})

    def act(self, obs, info: dict) -> dict:
        return self.policy.act(obs, {**info, "frame": self.env.frame})


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:ObjectSearchEnv",
                 max_episode_steps=MAX_TICKS)
