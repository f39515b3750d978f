"""Target motion under physics in a follow episode (``pfmf.scenes.episode`` describes it):
a hand (a mocap body welded to the free target) for ``carry``, an initial velocity and
rolling friction for ``roll``, a horizontal force that pushes it along at a set speed for
``push``.

``prepare_spec`` adds what a motion needs to the MjSpec before it is compiled;
``MotionDriver.apply(t)`` is called before every physics sub-step of an episode and sets
the mocap pose, the weld's activity, the initial velocity or the pushing force for time
``t`` (seconds). Why a weld to a mocap body and not written ``qpos``: the carried object
keeps colliding (docs/results/follow.md).
"""

from __future__ import annotations

import mujoco
import numpy as np
from pfmf.scenes import episode as E

from pfmf.errors import UnknownNameError

HAND = "pfmf_hand"
"""Name of the mocap body that carries the target in ``carry``."""
_PUSH_GAIN = 8.0
"""Velocity gain of the pushing force, 1/s (force = mass x gain x speed error + friction)."""
_PUSH_ACCEL = 3.0
"""Largest push acceleration, metres per s^2."""


def prepare_spec(spec: mujoco.MjSpec, motion: str, body: str, pos, quat) -> None:
    """Add what ``motion`` needs for free body ``body`` (starting at ``pos``, ``quat``) to
    ``spec``: the hand and its weld (``carry``), rolling friction (``roll``)."""
    if motion not in E.MOTIONS:
        raise UnknownNameError("motion", motion, E.MOTIONS)
    if motion == "carry":
        spec.worldbody.add_body(name=HAND, mocap=True, pos=list(map(float, pos)),
                                quat=list(map(float, quat)))
        eq = spec.add_equality(name=f"{HAND}_weld", type=mujoco.mjtEq.mjEQ_WELD,
                               objtype=mujoco.mjtObj.mjOBJ_BODY, name1=HAND, name2=body)
        eq.solref = [0.01, 1.0]
    elif motion == "roll":
        for g in spec.body(body).geoms:
            g.condim = 6
            g.friction = [float(g.friction[0]), 0.005, E.ROLL_FRICTION]


class MotionDriver:
    """Moves the target of an episode world (``prepare_spec`` applied) by ``motion``."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, motion: str, body: str,
                 *, z_start: float, z_end: float):
        self.model, self.data, self.motion = model, data, motion
        self.body_id = model.body(body).id
        self.z_start, self.z_end = float(z_start), float(z_end)
        jnt = int(model.body_jntadr[self.body_id])
        self._dof = int(model.jnt_dofadr[jnt])
        self._rolled = False
        if motion == "carry":
            self._mocap = int(model.body_mocapid[model.body(HAND).id])
            self._eq = model.equality(f"{HAND}_weld").id
        self.mass = float(model.body_subtreemass[self.body_id])

    def reset(self) -> None:
        """Back to the episode start (the state is reset by the caller)."""
        self._rolled = False
        if self.motion == "carry":
            self.data.mocap_pos[self._mocap] = E.carry_pose(0.0, self.z_start, self.z_end)
            self.data.eq_active[self._eq] = 1
        self.data.xfrc_applied[self.body_id] = 0.0

    def apply(self, t: float) -> None:
        """Set the motion's inputs for time ``t`` seconds (before a physics sub-step)."""
        d = self.data
        if self.motion == "carry":
            d.mocap_pos[self._mocap] = E.carry_pose(t, self.z_start, self.z_end)
            d.eq_active[self._eq] = 1 if t < E.CARRY_TIMES[3] else 0
        elif self.motion == "roll":
            if not self._rolled and t >= E.ROLL_TIME:
                d.qvel[self._dof:self._dof + 2] = E.ROLL_VELOCITY
                self._rolled = True
        else:
            f = np.zeros(6)
            t0, t1 = E.PUSH_TIMES
            if t0 <= t < t1:
                v_des = np.asarray(E.PUSH_VELOCITY, float)
                v = d.qvel[self._dof:self._dof + 2]
                a = _PUSH_GAIN * (v_des - v)
                n = float(np.linalg.norm(a))
                if n > _PUSH_ACCEL:
                    a *= _PUSH_ACCEL / n
                mu = float(self.model.geom_friction[self.model.body_geomadr[self.body_id], 0])
                u = v_des / max(float(np.linalg.norm(v_des)), 1e-9)
                f[:2] = self.mass * (a + mu * 9.81 * u)
            d.xfrc_applied[self.body_id] = f

    def target_position(self) -> np.ndarray:
        """The target's centre of mass in the world (3,), metres."""
        return self.data.xipos[self.body_id].copy()
