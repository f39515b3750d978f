"""Exported ``scene.xml`` files in stock MuJoCo: a synthesised scene stays at rest, the file
has the settling's physics, and a robot's neck moves when its actuators are driven.

The stepping helpers use ``mujoco`` and ``numpy`` only: what a user without pfmf sees.
"""

import math

import mujoco
import numpy as np
import pytest
from pfmf.experiments.cli import main
from pfmf.scenes.viewpoints import VIEWPOINT_NAMES

QUICK_VIEWPOINTS = ("sofa_and_side_table", "shelves_from_south")
"""The two viewpoints whose seed-0 scenes drifted most when the physics was not exported."""


# ------------------------------------------------------------- plain MuJoCo, no pfmf below
def free_body_drift(path, seconds: float = 1.0) -> dict[str, float]:
    """Load ``path`` with stock MuJoCo, step ``seconds`` from rest: free body name ->
    displacement of its origin, metres."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    bodies = [int(m.jnt_bodyid[j]) for j in range(m.njnt)
              if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    start = d.xpos[bodies].copy()
    mujoco.mj_step(m, d, nstep=int(round(seconds / m.opt.timestep)))
    moved = np.linalg.norm(d.xpos[bodies] - start, axis=1)
    return {m.body(b).name: float(x) for b, x in zip(bodies, moved, strict=True)}


def drive_neck(path, pan_rate: float, tilt_rate: float, seconds: float) -> dict:
    """Load ``path`` with stock MuJoCo, drive the actuators ``robot_pan_vel`` and
    ``robot_tilt_vel`` at the given rates (rad/s) for ``seconds``; joint angles, rates and
    the ``tof`` camera's pose before and after, and the largest |rate| seen."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    pan, tilt = m.joint("robot_pan"), m.joint("robot_tilt")
    qa, qb = int(m.jnt_qposadr[pan.id]), int(m.jnt_qposadr[tilt.id])
    va, vb = int(m.jnt_dofadr[pan.id]), int(m.jnt_dofadr[tilt.id])
    cam = m.camera("tof").id
    out = {"q0": d.qpos[[qa, qb]].copy(), "cam_pos0": d.cam_xpos[cam].copy(),
           "cam_mat0": d.cam_xmat[cam].copy(), "range": (pan.range.copy(), tilt.range.copy()),
           "ctrlrange": (m.actuator("robot_pan_vel").ctrlrange.copy(),
                         m.actuator("robot_tilt_vel").ctrlrange.copy())}
    d.ctrl[m.actuator("robot_pan_vel").id] = pan_rate
    d.ctrl[m.actuator("robot_tilt_vel").id] = tilt_rate
    peak = np.zeros(2)
    qmin, qmax = out["q0"].copy(), out["q0"].copy()
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
        peak = np.maximum(peak, np.abs(d.qvel[[va, vb]]))
        qmin, qmax = np.minimum(qmin, d.qpos[[qa, qb]]), np.maximum(qmax, d.qpos[[qa, qb]])
    mujoco.mj_forward(m, d)
    out.update(q1=d.qpos[[qa, qb]].copy(), v1=d.qvel[[va, vb]].copy(), peak=peak,
               qmin=qmin, qmax=qmax, cam_pos1=d.cam_xpos[cam].copy(),
               cam_mat1=d.cam_xmat[cam].copy())
    return out


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def scene_files(tmp_path_factory):
    """viewpoint -> scene.xml of a one-scene set (seed 0) written by ``pfmf scenes``."""
    root = tmp_path_factory.mktemp("stock_scenes")
    cache: dict[str, object] = {}

    def get(view: str):
        if view not in cache:
            out = root / view
            rc = main(["scenes", "--count", "1", "--viewpoints", view, "--conditions",
                       "normal", "--out", str(out), "--no-progress"])
            assert rc == 0
            cache[view] = out / "normal" / "000" / "scene.xml"
        return cache[view]

    return get


def _assert_at_rest(path):
    drift = free_body_drift(path, 1.0)
    assert drift, "no free bodies"
    worst = max(drift, key=drift.get)
    assert drift[worst] <= 0.005, f"{worst} moved {drift[worst] * 1000:.2f} mm"


# ------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("view", QUICK_VIEWPOINTS)
def test_exported_scene_stays_at_rest(scene_files, view):
    _assert_at_rest(scene_files(view))


@pytest.mark.slow
@pytest.mark.parametrize("view", [v for v in VIEWPOINT_NAMES if v not in QUICK_VIEWPOINTS])
def test_every_viewpoint_scene_stays_at_rest(scene_files, view):
    _assert_at_rest(scene_files(view))


def test_file_has_the_settling_physics(scene_files):
    """Options and per-geom contact values of the file equal the model settling used."""
    from pfmf.scenes.spec import load_spec
    from pfmf.sim.physics import settling_physics
    from pfmf.sim.rig import RigConfig
    from pfmf.sim.world import build_world

    path = scene_files(QUICK_VIEWPOINTS[0])
    spec = load_spec(path.parent / "spec.json")
    world = build_world(spec.world_desc(), rig=RigConfig(), T_world_rig=spec.view.T_world_rig)
    settling_physics(world.model, world.free_bodies)
    ref, m = world.model, mujoco.MjModel.from_xml_path(str(path))
    for key in ("timestep", "integrator", "cone", "impratio", "noslip_iterations", "solver",
                "iterations", "tolerance", "o_margin", "gravity", "disableflags",
                "enableflags"):
        np.testing.assert_allclose(getattr(m.opt, key), getattr(ref.opt, key), err_msg=key)
    assert m.ngeom == ref.ngeom
    for key in ("condim", "friction", "solref", "solimp", "margin", "gap", "priority"):
        np.testing.assert_allclose(getattr(m, f"geom_{key}"), getattr(ref, f"geom_{key}"),
                                   rtol=1e-5, err_msg=key)
    free = np.isin(m.geom_bodyid, [m.body(b).id for b in world.free_bodies])
    assert np.all(m.geom_condim[free & (m.geom_contype > 0)] == 6)


@pytest.fixture(scope="module")
def robot_scene(scene_files, tmp_path_factory):
    """scene.xml of a synthesised scene with the robot at its viewpoint, written by pfmf."""
    from pfmf.scenes.spec import load_spec
    from pfmf.sim.rig import RigConfig
    from pfmf.sim.robot import build_robot_world, robot_at_viewpoint

    spec = load_spec(scene_files(QUICK_VIEWPOINTS[1]).parent / "spec.json")
    world = build_robot_world(spec.world_desc(), rig=RigConfig(),
                              robot=robot_at_viewpoint(spec.view.T_world_rig))
    return world.write_xml(tmp_path_factory.mktemp("robot_scene"))


def test_robot_scene_stays_at_rest(robot_scene):
    _assert_at_rest(robot_scene)


def test_stock_mujoco_drives_the_neck(robot_scene):
    """Plain MuJoCo: driving the neck's velocity actuators turns the pan and tilt joints
    and the cameras on them, at no more than the rate limit, inside the stops."""
    out = drive_neck(robot_scene, pan_rate=1.0, tilt_rate=-0.5, seconds=0.5)
    (pan_lo, pan_hi), (tilt_lo, tilt_hi) = out["range"]
    rate = math.radians(100.0)
    for cr in out["ctrlrange"]:
        np.testing.assert_allclose(cr, (-rate, rate), rtol=1e-5)
    assert (pan_lo, pan_hi) == pytest.approx((math.radians(-159), math.radians(159)), abs=1e-5)
    assert (tilt_lo, tilt_hi) == pytest.approx((math.radians(-47), math.radians(31)), abs=1e-5)
    dq = out["q1"] - out["q0"]
    # rates reached, after ramping up at a finite acceleration: less than rate x time
    np.testing.assert_allclose(out["v1"], (1.0, -0.5), rtol=0.01)
    assert 0.4 < dq[0] < 0.5 and -0.25 < dq[1] < -0.2
    assert np.all(out["peak"] <= np.array([1.0, 0.5]) * 1.001)
    assert np.linalg.norm(out["cam_pos1"] - out["cam_pos0"]) > 0.01
    assert np.abs(out["cam_mat1"] - out["cam_mat0"]).max() > 0.1
    # driven at the full rate for 4 s, the joints stop at their stops
    out = drive_neck(robot_scene, pan_rate=rate, tilt_rate=rate, seconds=4.0)
    tol = math.radians(0.2)
    assert out["qmax"][0] <= pan_hi + tol and out["qmax"][1] <= tilt_hi + tol
    assert out["q1"] == pytest.approx((pan_hi, tilt_hi), abs=tol)
    out = drive_neck(robot_scene, pan_rate=-rate, tilt_rate=-rate, seconds=4.0)
    assert out["qmin"][0] >= pan_lo - tol and out["qmin"][1] >= tilt_lo - tol
    assert out["q1"] == pytest.approx((pan_lo, tilt_lo), abs=tol)
