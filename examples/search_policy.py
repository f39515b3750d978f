"""A search policy for ``pfmf search --policy``: a template to start your own from.

It turns the base on the spot with the head tilted down, looking for the object's colour
in each frame (a hue band given per object below; no detector, no map), stops on the
largest blob of that colour once it fills enough of the image centre, and says "not here"
after one full turn.

Run from the repository's root (docs/plugins.md)::

    pfmf search --object ball --condition normal --episodes 1 --out out/search \\
        --policy examples.search_policy:make

The contract: pfmf calls ``make(object_name, seed)`` once per episode, ``reset(info)`` at
its start and ``act(obs, info)`` each tick. ``obs["colour"]`` is (H, W, 3) uint8 RGB,
``obs["depth"]`` (H, W) float32 metres (0 invalid), ``obs["neck"]`` pan, tilt and rates,
``obs["base"]`` x, y, yaw and rates; ``info`` has ``object``, ``tick``, ``time_s``, ``K``
and ``floor`` (the free-floor grid). The action is a dict: ``velocity`` (pan rate, tilt
rate, forward, left, turn), ``stop`` (0 go on, 1 stop on ``box``, 2 not here), ``box``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

HUES = {"ball": (0, 12), "tea_box": (0, 15), "rubber_duck": (20, 35)}
"""OpenCV hue band (0-180) per object; others get a red band."""


class SpinPolicy:
    def __init__(self, object_name: str, turn_rad_s: float = 0.6, tilt_rad: float = -0.35):
        self.hue = HUES.get(object_name, (0, 12))
        self.turn, self.tilt = turn_rad_s, tilt_rad

    def reset(self, info):
        self.turned = 0.0
        self.last_t = info["time_s"]

    def act(self, obs, info):
        self.turned += self.turn * (info["time_s"] - self.last_t)
        self.last_t = info["time_s"]
        hsv = cv2.cvtColor(obs["colour"], cv2.COLOR_RGB2HSV)
        lo, hi = self.hue
        mask = cv2.inRange(hsv, (lo, 120, 60), (hi, 255, 255))
        n, _, stats, _ = cv2.connectedComponentsWithStats(mask)
        if n > 1:
            i = 1 + int(np.argmax(stats[1:, 4]))
            x, y, w, h, area = (int(v) for v in stats[i])
            cx = x + w / 2 - obs["colour"].shape[1] / 2
            if area > 1500 and abs(cx) < 60:
                return {"velocity": np.zeros(5), "stop": 1, "box": (x, y, w, h)}
        if self.turned >= 2 * math.pi:
            return {"velocity": np.zeros(5), "stop": 2, "box": (0, 0, 1, 1)}
        tilt_rate = (self.tilt - float(obs["neck"][1])) / 0.5
        return {"velocity": (0.0, tilt_rate, 0.0, 0.0, self.turn), "stop": 0,
                "box": (0, 0, 1, 1)}


def make(object_name: str, seed: int) -> SpinPolicy:
    """The factory ``pfmf search --policy examples.search_policy:make`` calls."""
    return SpinPolicy(object_name)
