"""Physics settling: at rest, verified drift, penetration detection; and the room scenes."""

import mujoco
import numpy as np
import pytest
from pfmf.sim.physics import SettleConfig, body_radii, lowest_z, penetration_depths, settle

_XML = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <geom name="ramp" type="box" size="0.3 0.3 0.02" pos="1 0 0.2" euler="0 25 0"/>
    <body name="box" pos="0 0 {z}"><freejoint/><geom type="box" size="0.05 0.04 0.03"/></body>
    <body name="ball" pos="1 0 0.45"><freejoint/><geom type="sphere" size="0.05"/></body>
  </worldbody>
</mujoco>
"""


def _model(z=0.1):
    m = mujoco.MjModel.from_xml_string(_XML.format(z=z))
    return m, mujoco.MjData(m)


def test_dropped_box_comes_to_rest_on_the_floor():
    m, d = _model()
    res = settle(m, d, ["box"])
    assert res.ok, res.reason
    pos, quat = res.poses["box"]
    assert pos[2] == pytest.approx(0.03, abs=0.002)  # half height above the plane
    assert res.drift_m["box"] < 0.005 and res.penetration_m < 0.004
    assert np.allclose(d.qvel[:6], 0.0)


def test_ball_on_a_ramp_never_rests():
    m, d = _model()
    res = settle(m, d, ["ball"], config=SettleConfig(max_time_s=0.4))
    assert not res.ok and "ball" in res.reason


def test_drift_adds_translation_and_rotation():
    """The drift of a body is its translation plus its rotation angle times its radius."""
    from pfmf.sim.physics import _drift

    p0 = np.zeros((1, 3))
    q0 = np.array([[1.0, 0, 0, 0]])
    p1 = np.array([[0.003, 0.0, 0.0]])
    ang = np.radians(1.0)
    q1 = np.array([[np.cos(ang / 2), 0, 0, np.sin(ang / 2)]])
    d = _drift(p0, q0, p1, q1, np.array([0.2]))
    assert d[0] == pytest.approx(0.003 + ang * 0.2)


def test_penetration_is_measured():
    m, d = _model(z=0.01)  # box centre 1 cm above the floor: 2 cm inside it
    mujoco.mj_forward(m, d)
    pen = penetration_depths(m, d, np.array([m.body("box").id]))
    assert pen[0] == pytest.approx(0.02, abs=1e-6)


def test_lowest_point_and_radius_of_a_rotated_box():
    m, d = _model(z=0.5)
    q = np.array([np.cos(np.pi / 8), np.sin(np.pi / 8), 0, 0])  # 45 deg about x
    d.qpos[3:7] = q
    mujoco.mj_forward(m, d)
    # half extents (0.05, 0.04, 0.03) turned 45 deg about x: lowest at z - (0.04 + 0.03) / sqrt 2
    assert lowest_z(m, d, m.body("box").id) == pytest.approx(0.5 - 0.07 / np.sqrt(2), abs=1e-9)
    assert body_radii(m, np.array([m.body("box").id]))[0] == pytest.approx(np.sqrt(0.05**2 + 0.04**2 + 0.03**2))
