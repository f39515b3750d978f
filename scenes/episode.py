"""Follow episodes as data: the stage (where the robot stands, where the target starts), the
target's motions and the lighting programmes, all as plain values and pure functions of
time. Applying them to a compiled world is ``pfmf.sim.motion`` (motions) and
``pfmf.sim.lighting.apply`` (one ``Lighting`` per control tick).

Stage: the living room; the robot stands on the open floor south-east of the coffee table
(``ROBOT_XY``) facing north, about 1.8 m from the table and from
the TV stand.

Motions (times in seconds of simulated time from the episode start):

- ``carry``: a hand lifts the target from the coffee table, carries it across the room in
  front of the robot at walking pace and puts it down on the TV stand (``carry_pose``).
- ``roll``: the target lies on the floor west of the robot and is rolled east across the
  floor (``ROLL_START``, ``ROLL_VELOCITY``); rolling friction stops it.
- ``push``: the target on the coffee table is pushed north along it (``PUSH``).

Lighting programmes (one ``Lighting`` per tick, ``light_programme``): ``fade_dark`` (normal
ramping to dark, then held), ``cast`` (a colour cast that comes and goes), ``lamp_off`` (the
ceiling lamp over the coffee table switched off mid-episode), ``flicker`` (the ceiling lamps
flickering in the middle half of the episode).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pfmf.scenes import lighting as L
from pfmf.scenes.description import LampDesc

from pfmf.errors import InputError, UnknownNameError

MOTIONS: tuple[str, ...] = ("carry", "roll", "push")
LIGHT_PROGRAMMES: tuple[str, ...] = ("fade_dark", "cast", "lamp_off", "flicker")

# --- the stage, world metres ----------------------------------------------------------------
ROBOT_XY: tuple[float, float] = (0.6, -1.3)
"""The robot's base centre."""
ROBOT_YAW_DEG: float = 90.0
"""The robot's heading (facing world +y, north)."""
TABLE_START: tuple[float, float] = (-0.75, -0.1)
"""Where the target stands on the coffee table (x, y) at the start of ``carry``."""
TABLE_Z: float = 0.45
"""Top of the coffee table."""
STAND_END: tuple[float, float] = (2.22, -0.44)
"""Where ``carry`` puts the target down: the left TV stand (x, y)."""
STAND_Z: float = 0.5
"""Top of the TV stand."""
CARRY_HEIGHT: float = 1.0
"""Height of the carried target's base above the floor during the carry."""
CARRY_VIA: tuple[float, float] = (0.7, 0.55)
"""The carry's path passes near this floor point (the middle of the room)."""
CARRY_TIMES: tuple[float, float, float, float] = (1.0, 2.0, 6.5, 7.5)
"""Lift starts, carry starts, put-down starts, hand lets go (seconds)."""
ROLL_START: tuple[float, float] = (-0.15, 0.35)
"""Where ``roll`` lays the target on the floor (x, y)."""
ROLL_VELOCITY: tuple[float, float] = (1.6, -0.25)
"""The roll's initial velocity (x, y), metres per second."""
ROLL_TIME: float = 1.0
"""When the target is rolled (seconds)."""
ROLL_FRICTION: float = 0.003
"""Rolling friction (metres) of the target's geoms in ``roll``."""
PUSH_START: tuple[float, float] = (-0.75, -0.42)
"""Where ``push`` stands the target on the coffee table (x, y)."""
PUSH_VELOCITY: tuple[float, float] = (0.0, 0.2)
"""The pushed target's velocity along the table (x, y), metres per second."""
PUSH_TIMES: tuple[float, float] = (1.0, 3.5)
"""The push starts and ends (seconds)."""
LAMP_OFF_NAME: str = "ceiling_lamp_a"
"""The lamp ``lamp_off`` switches off (the one over the coffee table)."""
FLICKER_LAMPS: tuple[str, ...] = ("ceiling_lamp_a", "ceiling_lamp_b")
"""The lamps ``flicker`` flickers."""
FLICKER_PATTERN: tuple[float, ...] = (1.0, 0.15, 1.0, 1.0, 0.35, 0.05, 1.0, 0.6)
"""Intensity of the flickering lamps per tick, repeated (a failing tube)."""


@dataclass(frozen=True)
class Episode:
    """One follow episode: what moves, how the light changes, for how long."""

    object: str
    """Target object (catalogue name)."""
    motion: str = "carry"
    """One of ``MOTIONS``."""
    light: str = "fade_dark"
    """One of ``LIGHT_PROGRAMMES``."""
    ticks: int = 120
    """Control ticks (count, >= 2)."""
    tick_s: float = 0.1
    """Simulated time per control tick, seconds."""

    def __post_init__(self) -> None:
        if self.motion not in MOTIONS:
            raise UnknownNameError("motion", self.motion, MOTIONS)
        if self.light not in LIGHT_PROGRAMMES:
            raise UnknownNameError("light programme", self.light, LIGHT_PROGRAMMES)
        if int(self.ticks) != self.ticks or self.ticks < 2:
            raise InputError(f"--ticks must be an integer >= 2, got {self.ticks!r}")
        if not (math.isfinite(self.tick_s) and 0.01 <= self.tick_s <= 1.0):
            raise InputError(f"tick must be in [0.01, 1] s, got {self.tick_s!r}")


def _min_jerk(s: float) -> float:
    """Minimum-jerk profile: 0 at s <= 0, 1 at s >= 1, zero velocity and acceleration at
    both ends."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def _bezier(p: np.ndarray, s: float) -> np.ndarray:
    """Cubic Bezier through control points ``p`` (4, 2) at parameter ``s`` in [0, 1]."""
    a = 1.0 - s
    return a ** 3 * p[0] + 3 * a * a * s * p[1] + 3 * a * s * s * p[2] + s ** 3 * p[3]


def carry_pose(t: float, z_start: float, z_end: float) -> np.ndarray:
    """The carried target's body position (3,) at time ``t`` seconds: resting on the coffee
    table at height ``z_start`` (body origin), lifted, carried over ``CARRY_VIA`` at walking
    pace and lowered to ``z_end`` on the TV stand."""
    t_lift, t_carry, t_down, t_release = CARRY_TIMES
    p0, p3 = np.asarray(TABLE_START, float), np.asarray(STAND_END, float)
    via = np.asarray(CARRY_VIA, float)
    # control points so that the curve passes near ``via`` at its middle
    mid = (p0 + p3) / 2.0
    c = mid + (via - mid) * 4.0 / 3.0
    ctrl = np.stack([p0, p0 + (c - p0) * 0.9, p3 + (c - p3) * 0.9, p3])
    z_top = CARRY_HEIGHT + (z_start - TABLE_Z)
    if t < t_carry:
        s = _min_jerk((t - t_lift) / (t_carry - t_lift))
        return np.array([p0[0], p0[1], z_start + s * (z_top - z_start)])
    if t < t_down:
        s = _min_jerk((t - t_carry) / (t_down - t_carry))
        xy = _bezier(ctrl, s)
        return np.array([xy[0], xy[1], z_top])
    s = _min_jerk((t - t_down) / (t_release - t_down))
    return np.array([p3[0], p3[1], z_top + s * (z_end - z_top)])


def light_programme(name: str, lamps: Sequence[LampDesc], ticks: int
                    ) -> tuple[list[L.Lighting], list[float]]:
    """(one Lighting per tick, its light level relative to ``normal``) for programme
    ``name`` over ``ticks`` control ticks of a room with ``lamps``."""
    if name not in LIGHT_PROGRAMMES:
        raise UnknownNameError("light programme", name, LIGHT_PROGRAMMES)
    n = int(ticks)
    normal = L.preset("normal", lamps)
    if name == "fade_dark":
        hold = max(0, min(n // 6, n - 2))
        dark = L.preset("dark", lamps)
        seq = L.ramp(normal, dark, n - hold) + [dark] * hold
    elif name == "cast":
        # normal for the first eighth, ramp to the cast over a sixth, hold, ramp back over a
        # sixth ending at three quarters, normal to the end
        cast = L.preset("different_colour", lamps)
        a, r, b = n // 8, max(2, n // 6), (3 * n) // 4
        up, down = L.ramp(normal, cast, r), L.ramp(cast, normal, r)[1:-1]
        seq = [normal] * a + up
        seq += [cast] * max(0, b - len(down) - len(seq)) + down
        seq = (seq + [normal] * n)[:n]
    elif name == "lamp_off":
        names = {lp.name for lp in normal.lamps}
        if LAMP_OFF_NAME not in names:
            raise UnknownNameError("lamp", LAMP_OFF_NAME, sorted(names))
        off = L.Lighting(lamps=tuple(lp if lp.name != LAMP_OFF_NAME else
                                     L.LampSetting(lp.name, 0.0, lp.rgb) for lp in normal.lamps),
                         ambient=normal.ambient, headlight=normal.headlight,
                         name=f"{LAMP_OFF_NAME} off")
        seq = [normal] * (n // 2) + [off] * (n - n // 2)
    else:  # flicker
        seq = []
        for k in range(n):
            f = FLICKER_PATTERN[k % len(FLICKER_PATTERN)] if n // 4 <= k < 3 * n // 4 else 1.0
            seq.append(L.Lighting(
                lamps=tuple(L.LampSetting(lp.name, lp.intensity * f, lp.rgb)
                            if lp.name in FLICKER_LAMPS else lp for lp in normal.lamps),
                ambient=normal.ambient, headlight=normal.headlight,
                name=f"flicker {f:g}"))
    return seq, [float(L.light_level(x, reference=normal)) for x in seq]
