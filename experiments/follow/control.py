"""Head controllers of the follow loop: a box (or None) in, neck rates out.

``VisualServo`` is an image-based visual servo on the box centre: the centre's angular
offset from the optical axis (from the intrinsics K) times a proportional gain gives the
pan and tilt rates. With registered depth in the box it works on the target's 3D position
instead: the point is put in the world with the camera pose, a constant-velocity estimate
predicts where it will be ``lead_s`` later (the tick and any latency), the offset is that
of the predicted point, and the predicted point's own angular rate is fed forward (so a
target moving at constant velocity is followed without a lag error at a low gain, and the
image moves little between ticks). ``StillHead`` never moves. The oracle bound is a
``VisualServo`` fed the true box. The default gain is measured: docs/results/follow.md.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_GAIN = 4.0
"""Proportional gain, neck rate per radian of angular error (1/s)."""


MAX_SPEED_M_S = 3.0
"""Largest target speed the velocity estimate believes, metres per second."""
_FF_STEP_S = 0.05
"""Time step of the feedforward's finite difference, seconds."""


def box_depth(depth: np.ndarray, box) -> float | None:
    """Median valid registered depth (metres) in the central half of ``box`` (x, y, w, h),
    or None when it holds none."""
    x, y, w, h = (float(v) for v in box)
    H, W = depth.shape
    x0, x1 = int(max(0, x + w / 4)), int(min(W, math.ceil(x + 3 * w / 4)))
    y0, y1 = int(max(0, y + h / 4)), int(min(H, math.ceil(y + 3 * h / 4)))
    if x1 <= x0 or y1 <= y0:
        return None
    d = depth[y0:y1, x0:x1]
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.median(d)) if d.size else None


def angular_offset(p_cam) -> tuple[float, float]:
    """(horizontal, vertical) angle of camera-frame point ``p_cam`` (OpenCV axes) from the
    optical axis, radians (positive right, positive down)."""
    x, y, z = (float(v) for v in p_cam[:3])
    return math.atan2(x, z), math.atan2(y, math.hypot(x, z))


class VisualServo:
    """Box centre -> (pan rate, tilt rate) in rad/s; call ``reset`` between episodes."""

    def __init__(self, K: np.ndarray, *, gain: float = DEFAULT_GAIN, lead_s: float = 0.1,
                 use_depth: bool = True, smoothing: float = 0.5):
        self.K = np.asarray(K, np.float64)
        self.gain, self.lead_s = float(gain), float(lead_s)
        self.use_depth, self.smoothing = bool(use_depth), float(smoothing)
        self.reset()

    def reset(self) -> None:
        self._last: tuple[float, np.ndarray] | None = None
        self._vel = np.zeros(3)

    def command(self, frame, box, t: float) -> tuple[float, float]:
        """Neck rates (pan, tilt; rad/s) for ``box`` in ``frame`` captured at ``t`` s."""
        if box is None:
            self._last = None
            return 0.0, 0.0
        x, y, w, h = (float(v) for v in box)
        u, v = x + w / 2.0 - 0.5, y + h / 2.0 - 0.5  # pixel centres at integer coordinates
        ray = np.linalg.solve(self.K, np.array([u, v, 1.0]))
        z = box_depth(frame.depth, box) if self.use_depth else None
        if z is None:
            self._last = None
            ex, ey = angular_offset(ray)
        else:
            T = frame.T_world_ccd
            p_world = T[:3, :3] @ (ray * z) + T[:3, 3]
            if self._last is not None and t > self._last[0]:
                v_new = (p_world - self._last[1]) / (t - self._last[0])
                self._vel = self.smoothing * self._vel + (1 - self.smoothing) * v_new
            else:
                self._vel = np.zeros(3)
            speed = float(np.linalg.norm(self._vel))
            if speed > MAX_SPEED_M_S:
                self._vel *= MAX_SPEED_M_S / speed
            self._last = (t, p_world)
            R, o = T[:3, :3].T, T[:3, 3]
            pred = p_world + self._vel * self.lead_s
            ex, ey = angular_offset(R @ (pred - o))
            # feedforward: the predicted point's own angular rate seen from the camera
            ahead = angular_offset(R @ (pred + self._vel * _FF_STEP_S - o))
            ff_x, ff_y = (ahead[0] - ex) / _FF_STEP_S, (ahead[1] - ey) / _FF_STEP_S
            return -(self.gain * ex + ff_x), -(self.gain * ey + ff_y)
        # image right = clockwise pan (negative); image down = tilt down (negative)
        return -self.gain * ex, -self.gain * ey


class StillHead:
    """The lower bound: the head never moves."""

    def reset(self) -> None:
        pass

    def command(self, frame, box, t: float) -> tuple[float, float]:
        return 0.0, 0.0
