"""``pfmf/ActiveTrack-v0``: the follow loop as a Gymnasium environment.

Importing this module registers the id (``import pfmf.experiments.follow.gym_env``, then
``gymnasium.make("pfmf/ActiveTrack-v0", ...)``); it needs the ``gym`` extra
(``pip install pfmf[gym]``).

- Observation (``Dict``, ``experiments.robot_env``): ``colour`` (480, 640, 3) uint8 RGB of the left CCD; ``depth``
  (480, 640) float32 registered TOF depth, metres, 0 where invalid (the space needs finite
  values); ``tof_depth`` (144, 176) float32 raw TOF depth, metres, 0 where invalid;
  ``neck`` (4,) float32 pan, tilt (rad), pan rate, tilt rate (rad/s).
- Action: ``Box`` (2,) float32 pan and tilt rate commands, rad/s, within the neck's rate
  limit; each step holds it for one control tick of physics, then captures the frame.
- Reward: ``1 - error / REWARD_SPAN_DEG`` (clipped at 0) while any target pixel is in view,
  ``-1`` when none is (error: the true target's angle from the optical axis).
- ``terminated`` after ``LOST_RUN`` ticks in a row with the target out of view;
  ``truncated`` by the time limit (``max_episode_steps``, default 120 ticks).
- ``reset(seed=...)`` draws from ``self.np_random``: the episode (object, motion, light
  among the ones given), the head's start offset and the sensor noise stream.
- ``render_mode="rgb_array"``: the last colour frame.

``info`` holds the true box (``gt_box``), ``error_deg``, ``in_view``, ``light_level`` and
the reference CCD's pose ``T_world_ccd``; ``env.unwrapped.frame`` is the last
``sim.frame.Frame``, which ``TrackerPolicy`` (the built-in tracker + visual servo) reads.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ModuleNotFoundError:  # the gym extra is not installed
    raise ModuleNotFoundError("pfmf/ActiveTrack-v0 needs gymnasium>=1.0,<2: pip install "
                              "'pfmf[gym]' (or pip install 'gymnasium>=1.0,<2')") from None
from pfmf.detector.ego_motion import rotation_homography
from pfmf.experiments.follow.control import DEFAULT_GAIN, VisualServo
from pfmf.experiments.follow.loop import LOST_RUN, target_offset_deg
from pfmf.experiments.follow.stage import INSTANCE, EpisodeWorld
from pfmf.experiments.robot_env import RobotEnv
from pfmf.experiments.sweep.sequence import gt_box
from pfmf.scenes.catalogue import OBJECT_NAMES
from pfmf.scenes.episode import LIGHT_PROGRAMMES, MOTIONS, Episode, light_programme
from pfmf.sim.rig import SensorRig

from pfmf.errors import UnknownNameError

ENV_ID = "pfmf/ActiveTrack-v0"
MAX_EPISODE_STEPS = 120
REWARD_SPAN_DEG = 30.0
"""Angle at which the in-view reward reaches 0, degrees (about the half field of view)."""
START_JITTER_DEG = 1.5
"""Largest random offset of the head from the target at reset, degrees (pan and tilt)."""


def _names(value, valid, what) -> tuple[str, ...]:
    names = (value,) if isinstance(value, str) else tuple(value)
    for n in names:
        if n not in valid:
            raise UnknownNameError(what, n, valid)
    return names


class ActiveTrackEnv(RobotEnv):
    """Keep a moving target centred with the robot's pan-tilt head."""

    def __init__(self, render_mode: str | None = None, *, objects: str | Sequence[str] =
                 "tea_box", motions: str | Sequence[str] = "carry",
                 lights: str | Sequence[str] = "fade_dark", ticks: int = MAX_EPISODE_STEPS,
                 tick_s: float = 0.1, quality: str = "fast"):
        self._init_base(render_mode, float(tick_s))
        self.objects = _names(objects, OBJECT_NAMES, "object")
        self.motions = _names(motions, MOTIONS, "motion")
        self.lights = _names(lights, LIGHT_PROGRAMMES, "light programme")
        self.ticks, self.tick_s, self.quality = int(ticks), float(tick_s), quality
        self._worlds: dict[tuple[str, str], tuple[EpisodeWorld, SensorRig]] = {}
        ew, rig = self._world(self.objects[0], self.motions[0])
        rate = math.radians(ew.world.robot.neck_rate_deg_s)
        self.K = rig.K["ccd_left"]
        self.observation_space = self._observation_space(ew.world, rig)
        self.action_space = spaces.Box(-rate, rate, (2,), np.float32)
        self._ew = None

    def _world(self, obj: str, motion: str) -> tuple[EpisodeWorld, SensorRig]:
        key = (obj, motion)
        if key not in self._worlds:
            ew = EpisodeWorld(Episode(obj, motion=motion, ticks=self.ticks, tick_s=self.tick_s),
                              quality=self.quality)
            self._worlds[key] = (ew, SensorRig(ew.world))
            self._sensors.append(self._worlds[key][1])
        return self._worlds[key]

    # --- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        r = self.np_random
        obj = self.objects[int(r.integers(len(self.objects)))]
        motion = self.motions[int(r.integers(len(self.motions)))]
        light = self.lights[int(r.integers(len(self.lights)))]
        self._ew, self._rig = self._world(obj, motion)
        self._ew.reset()
        w = self._ew.world
        n = w.neck_state()
        jitter = np.radians(r.uniform(-START_JITTER_DEG, START_JITTER_DEG, 2))
        lo, hi = w.neck_limits()
        w.set_state(pan=float(np.clip(n.pan_rad + jitter[0], lo[0], hi[0])),
                    tilt=float(np.clip(n.tilt_rad + jitter[1], lo[1], hi[1])))
        self._noise = np.random.default_rng(int(r.integers(2 ** 63)))
        self._lightings, self._levels = light_programme(light, w.desc.lamps, self.ticks)
        self._tick, self._lost = 0, 0
        self.episode = {"object": obj, "motion": motion, "light": light}
        obs, info = self._observe()
        return obs, info

    def step(self, action):
        a = np.clip(np.asarray(action, np.float64).reshape(2), self.action_space.low,
                    self.action_space.high)
        self._ew.world.command_neck(float(a[0]), float(a[1]))
        self._ew.advance()
        self._tick += 1
        obs, info = self._observe()
        if info["in_view"]:
            self._lost = 0
            reward = max(0.0, 1.0 - info["error_deg"] / REWARD_SPAN_DEG)
        else:
            self._lost += 1
            reward = -1.0
        return obs, float(reward), self._lost >= LOST_RUN, False, info

    def close(self):
        super().close()
        self._worlds = {}

    # --- helpers ---------------------------------------------------------------------------
    def _observe(self):
        k = min(self._tick, len(self._lightings) - 1)
        f = self._rig.capture(self._noise, time=self._ew.time, lighting=self._lightings[k])
        obs = self._rig_observation(f, self._ew.world)
        gt = gt_box(f.segmentation, INSTANCE)
        _, _, err = target_offset_deg(f, self._ew.target_position())
        info = {"gt_box": gt, "in_view": gt is not None, "error_deg": float(err),
                "light_level": float(self._levels[k]), "T_world_ccd": f.T_world_ccd.copy(),
                **self.episode}
        return obs, info


class TrackerPolicy:
    """The built-in policy: a tracker (``sweep.tracking.make_trackers`` name, started from
    the true box at reset) and the visual servo; ``oracle`` servoes on the true box. With
    ``ego_motion`` a tracker with the hook is told the head's own image motion before each
    update, as in the follow loop (``follow.loop``)."""

    def __init__(self, env: ActiveTrackEnv, name: str = "mil", *, model=None, seed: int = 0,
                 gain: float = DEFAULT_GAIN, ego_motion: bool = True):
        self.env, self.name, self.model, self.seed = env, name, model, seed
        self.ego_motion = bool(ego_motion)
        self._pose = None
        self.servo = VisualServo(env.K, gain=gain, lead_s=env.tick_s)
        self.tracker = None
        self._first = False

    def reset(self, info: dict) -> None:
        from pfmf.experiments.sweep.tracking import make_trackers
        self.servo.reset()
        self._first = True
        self._box0 = info["gt_box"]
        if self.name == "oracle":
            return
        made, notices = make_trackers((self.name,), self.model, seed=self.seed)
        if self.name not in made:
            raise UnknownNameError("tracker", self.name, sorted(made) or notices)
        self.tracker = made[self.name]
        self.tracker.init(self.env.frame, info["gt_box"])
        if getattr(self.tracker, "steps_on_first_frame", False):
            self.tracker.update(self.env.frame)
        self._pose = self.env.frame.T_world_ccd

    def act(self, obs, info: dict) -> np.ndarray:
        frame = self.env.frame
        if self._first:
            box, self._first = self._box0, False
        elif self.tracker is None:
            box = info["gt_box"]
        else:
            hook = getattr(self.tracker, "note_camera_motion", None)
            if self.ego_motion and hook is not None and self._pose is not None:
                hook(rotation_homography(frame.K, self._pose, frame.T_world_ccd))
            box = self.tracker.update(frame)
            self._pose = frame.T_world_ccd
        pan, tilt = self.servo.command(frame, box, self.env._ew.time)
        return np.clip(np.array([pan, tilt], np.float32), self.env.action_space.low,
                       self.env.action_space.high)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:ActiveTrackEnv",
                 max_episode_steps=MAX_EPISODE_STEPS)
