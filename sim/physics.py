"""Settling of free bodies with MuJoCo physics: drop the targets, step until they are at
rest, then check that they stay put and do not sink into anything.

``settle`` works on any model/data and a list of free bodies; ``settle_drops`` lifts the
drops of a ``scenes.placement.Placement`` to their start heights in a compiled
``sim.world.World`` first. A result that is not ``ok`` says why (the caller redraws).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pfmf.errors import InputError

#: signs of the 8 corners of a box
_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


@dataclass(frozen=True)
class SettleConfig:
    """When bodies count as settled."""

    max_time_s: float = 3.0
    """Longest simulated time allowed to come to rest, seconds."""
    rest_speed_m_s: float = 0.004
    """Largest linear speed of a body at rest, metres per second."""
    rest_angular_rad_s: float = 0.04
    """Largest angular speed of a body at rest, radians per second."""
    rest_hold_s: float = 0.15
    """Time every body must stay below those speeds, seconds."""
    verify_s: float = 1.0
    """Further simulated time during which no point of a body may move much, seconds."""
    max_drift_m: float = 0.005
    """Largest displacement of a body's bounding-sphere point during ``verify_s``, metres."""
    max_penetration_m: float = 0.004
    """Largest interpenetration with anything after settling, metres."""


def settling_physics(model: mujoco.MjModel, bodies: Sequence[str], *,
                     torsional: float = 0.01, rolling: float = 0.008,
                     noslip_iterations: int = 0, impratio: float = 10.0) -> None:
    """The contact model of settling, set in place: the colliding geoms of ``bodies`` get
    6-D contacts with torsional and rolling friction (metres), as real objects on cloth,
    carpet and wood have (a lying can or a ball comes to rest instead of rolling for
    ever); elliptic friction cones with a high ``impratio`` keep soft contacts from
    creeping (the no-slip solver does too, at a higher cost)."""
    ids = np.array([model.body(b).id for b in bodies], int)
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, ids) & (model.geom_contype > 0))
    model.geom_condim[geoms] = 6
    model.geom_friction[geoms, 1] = torsional
    model.geom_friction[geoms, 2] = rolling
    model.opt.noslip_iterations = int(noslip_iterations)
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    model.opt.impratio = float(impratio)


@dataclass(frozen=True)
class SettleResult:
    """The outcome of settling."""

    ok: bool
    """At rest, stayed put for ``verify_s`` and no interpenetration beyond the limit."""
    reason: str
    """Why not ok (empty when ok)."""
    time_s: float
    """Simulated time until rest, seconds (``max_time_s`` when never at rest)."""
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Body name -> (pos (3,), quat (4,) w-x-y-z) at the end."""
    drift_m: dict[str, float] = field(default_factory=dict)
    """Body name -> largest point displacement during the verification, metres."""
    penetration_m: float = 0.0
    """Deepest contact penetration involving a settled body at the end, metres."""
    steps: int = 0
    """Physics steps taken."""
    culprit: str = ""
    """The body that made it fail (empty when ok or unknown)."""


def _free_dofs(model: mujoco.MjModel, body_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    jnt = model.body_jntadr[body_ids]
    if np.any(jnt < 0) or np.any(model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE):
        raise InputError("settle: every body must have a free joint")
    return model.jnt_qposadr[jnt], model.jnt_dofadr[jnt]


def body_radii(model: mujoco.MjModel, body_ids: np.ndarray) -> np.ndarray:
    """(n,) radius of each body's bounding sphere about its frame origin, metres."""
    out = np.zeros(len(body_ids))
    for k, b in enumerate(body_ids):
        gs = np.flatnonzero(model.geom_bodyid == b)
        if gs.size:
            c, h = model.geom_aabb[gs, :3], model.geom_aabb[gs, 3:]
            out[k] = float(np.max(np.linalg.norm(model.geom_pos[gs] + np.abs(c) + h, axis=1)))
    return out


def lowest_z(model: mujoco.MjModel, data: mujoco.MjData, body_id: int) -> float:
    """Height of the lowest corner of the geom boxes of a body (collision geoms), metres."""
    gs = np.flatnonzero((model.geom_bodyid == body_id) & (model.geom_contype > 0))
    if gs.size == 0:
        gs = np.flatnonzero(model.geom_bodyid == body_id)
    lo = np.inf
    for g in gs:
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        pts = (c + _CORNERS * h) @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        lo = min(lo, float(pts[:, 2].min()))
    return lo


def penetration_depths(model: mujoco.MjModel, data: mujoco.MjData,
                       body_ids: np.ndarray) -> np.ndarray:
    """(n,) deepest penetration (>= 0, metres) of any contact involving each body."""
    out = np.zeros(len(body_ids))
    if data.ncon == 0:
        return out
    dist = np.asarray(data.contact.dist[: data.ncon])
    geoms = np.asarray(data.contact.geom[: data.ncon])
    bodies = model.geom_bodyid[geoms]
    for k, b in enumerate(body_ids):
        hit = (bodies[:, 0] == b) | (bodies[:, 1] == b)
        if hit.any():
            out[k] = max(0.0, float(-dist[hit].min()))
    return out


def _speeds(data: mujoco.MjData, dofs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = data.qvel[dofs[:, None] + np.arange(6)]
    return np.linalg.norm(v[:, :3], axis=1), np.linalg.norm(v[:, 3:], axis=1)


def _poses(data: mujoco.MjData, qadr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = data.qpos[qadr[:, None] + np.arange(7)]
    return q[:, :3].copy(), q[:, 3:].copy()


def _drift(p0, q0, p1, q1, radii) -> np.ndarray:
    """Largest displacement of a point on each body's bounding sphere, metres."""
    dot = np.abs(np.sum(q0 * q1, axis=1)).clip(0.0, 1.0)
    angle = 2.0 * np.arccos(dot)
    return np.linalg.norm(p1 - p0, axis=1) + angle * radii


def settle(model: mujoco.MjModel, data: mujoco.MjData, bodies: Sequence[str], *,
           config: SettleConfig = SettleConfig()) -> SettleResult:
    """Step ``data`` until the free ``bodies`` are at rest, then verify for
    ``config.verify_s`` that none moves by more than ``max_drift_m`` and that no contact
    involving them penetrates deeper than ``max_penetration_m``. Leaves them at rest
    (velocities zeroed) at their final poses."""
    names = list(bodies)
    if not names:
        return SettleResult(True, "", 0.0)
    ids = np.array([model.body(n).id for n in names])
    qadr, dofs = _free_dofs(model, ids)
    dt = float(model.opt.timestep)
    check_every = max(1, int(round(0.01 / dt)))
    hold_needed = max(1, int(round(config.rest_hold_s / (check_every * dt))))
    max_steps = int(round(config.max_time_s / dt))
    steps, held, t_rest = 0, 0, None
    while steps < max_steps:
        mujoco.mj_step(model, data, nstep=check_every)
        steps += check_every
        lin, ang = _speeds(data, dofs)
        if np.all(lin < config.rest_speed_m_s) and np.all(ang < config.rest_angular_rad_s):
            held += 1
            if held >= hold_needed:
                t_rest = steps * dt
                break
        else:
            held = 0
    if not np.all(np.isfinite(data.qpos)):
        return SettleResult(False, "simulation became unstable", steps * dt, steps=steps)
    if t_rest is None:
        lin, _ = _speeds(data, dofs)
        worst = names[int(np.argmax(lin))]
        return SettleResult(False, f"{worst} not at rest after {config.max_time_s} s",
                            config.max_time_s, poses=_pose_dict(names, data, qadr), steps=steps,
                            culprit=worst)
    p0, q0 = _poses(data, qadr)
    n_verify = int(round(config.verify_s / dt))
    mujoco.mj_step(model, data, nstep=n_verify)
    steps += n_verify
    p1, q1 = _poses(data, qadr)
    drift = _drift(p0, q0, p1, q1, body_radii(model, ids))
    mujoco.mj_forward(model, data)
    pen = penetration_depths(model, data, ids)
    data.qvel[dofs[:, None] + np.arange(6)] = 0.0
    result = dict(time_s=t_rest, poses=_pose_dict(names, data, qadr),
                  drift_m={n: float(d) for n, d in zip(names, drift, strict=True)},
                  penetration_m=float(pen.max()), steps=steps)
    if drift.max() > config.max_drift_m:
        k = int(np.argmax(drift))
        return SettleResult(False, f"{names[k]} moved {drift[k] * 1000:.1f} mm in the "
                            f"{config.verify_s} s after rest", culprit=names[k], **result)
    if pen.max() > config.max_penetration_m:
        k = int(np.argmax(pen))
        return SettleResult(False, f"{names[k]} penetrates {pen[k] * 1000:.1f} mm",
                            culprit=names[k], **result)
    return SettleResult(True, "", **result)


def _pose_dict(names, data, qadr) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    p, q = _poses(data, qadr)
    return {n: (p[k], q[k] / np.linalg.norm(q[k])) for k, n in enumerate(names)}


def settle_drops(world, drops: Sequence, *, config: SettleConfig = SettleConfig(),
                 lift_step_m: float = 0.02, max_lifts: int = 15) -> SettleResult:
    """Put each drop (``scenes.placement.Drop``, body ``drop.body``) in ``world`` at its
    orientation with its lowest point at the drop height; a body that starts inside
    something is lifted by ``lift_step_m`` until free (at most ``max_lifts`` times, then
    the placement is rejected). Then ``settle``."""
    model, data = world.model, world.data
    names = [d.body for d in drops]
    settling_physics(model, names)
    starts = []
    for d, body in zip(drops, names, strict=True):
        world.set_body_pose(body, d.pos, d.quat)
        dz = d.pos[2] - lowest_z(model, data, model.body(body).id)
        starts.append(np.array([d.pos[0], d.pos[1], d.pos[2] + dz]))
        world.set_body_pose(body, starts[-1], d.quat)
    for d, body, p in zip(drops, names, starts, strict=True):
        bid = np.array([model.body(body).id])
        for _ in range(max_lifts):
            mujoco.mj_forward(model, data)
            if penetration_depths(model, data, bid)[0] <= 0.001:
                break
            p = p + [0.0, 0.0, lift_step_m]
            world.set_body_pose(body, p, d.quat)
        else:
            return SettleResult(False, f"{body} starts inside something", 0.0, culprit=body)
    return settle(model, data, names, config=config)


def ray_visible(model: mujoco.MjModel, data: mujoco.MjData, body: str, eye: np.ndarray, *,
                n_rays: int = 9) -> float:
    """Fraction of ``n_rays`` rays from ``eye`` (3,) to points of ``body`` (its centre and
    points on its bounding box) whose first visible hit is that body."""
    b = model.body(body).id
    gs = np.flatnonzero((model.geom_bodyid == b) & (model.geom_group == 0))
    if gs.size == 0:
        return 0.0
    g = gs[0]
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    local = c + np.vstack([np.zeros(3), 0.6 * _CORNERS * h])[:n_rays]
    targets = local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    groups = np.array([1, 0, 0, 0, 0, 0], np.uint8)
    hit = np.zeros(1, np.int32)
    seen = 0
    for t in targets:
        vec = t - eye
        mujoco.mj_ray(model, data, np.asarray(eye, np.float64), vec, groups, 1, -1, hit)
        if hit[0] >= 0 and model.geom_bodyid[hit[0]] == b:
            seen += 1
    return seen / len(targets)
