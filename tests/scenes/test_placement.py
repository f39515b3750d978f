"""Drawing placements: object counts, visible supports, orientation families, determinism."""

import numpy as np
import pytest
from pfmf.scenes.placement import (
    POSE_KINDS,
    axis_angle_quat,
    draw_placement,
    quat_mul,
    random_orientation,
)


def _zaxis(q):
    w, x, y, z = q
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


@pytest.mark.parametrize("kind", POSE_KINDS)
def test_orientations_are_unit_and_of_their_family(kind, rng):
    tilts = []
    for _ in range(200):
        q = random_orientation(rng, kind)
        assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] >= 0
        tilts.append(np.degrees(np.arccos(np.clip(_zaxis(q)[2], -1, 1))))
    tilts = np.array(tilts)
    if kind == "upright":
        assert tilts.max() <= 6.0 + 1e-9
    elif kind == "lying":
        np.testing.assert_allclose(tilts, 90.0, atol=1e-6)
    else:  # uniform rotations: the body z axis is uniform on the sphere, mean cos ~ 0
        assert abs(np.cos(np.radians(tilts)).mean()) < 0.12 and tilts.min() < 30 and tilts.max() > 150


def test_quaternion_product_matches_rotation_matrices():
    import mujoco

    a, b = axis_angle_quat((1, 2, 3), 0.7), axis_angle_quat((0, -1, 1), 1.9)
    Ra, Rb, Rab = np.zeros(9), np.zeros(9), np.zeros(9)
    mujoco.mju_quat2Mat(Ra, a)
    mujoco.mju_quat2Mat(Rb, b)
    mujoco.mju_quat2Mat(Rab, quat_mul(a, b))
    np.testing.assert_allclose(Rab.reshape(3, 3), Ra.reshape(3, 3) @ Rb.reshape(3, 3), atol=1e-12)


def test_placements_are_deterministic_and_well_formed(synth):
    kw = {k: synth["kwargs"][k] for k in ("viewpoints", "supports", "sizes")}
    sup = {s.name: s for s in kw["supports"]}
    counts = []
    for seed in range(40):
        a = draw_placement(np.random.default_rng(seed), **kw)
        b = draw_placement(np.random.default_rng(seed), **kw)
        assert a == b
        n = len(a.targets)
        counts.append(n)
        assert 0 <= n <= 5  # 0 when no drawn object fits in view (synthesis redraws)
        assert len(a.clutter) <= 5 + 6  # some may find no room left
        assert len({d.name for d in a.drops}) == len(a.drops)
        assert [d.instance for d in a.targets] == list(range(1, n + 1))
        assert a.drops == a.clutter + a.targets
        for d in a.drops:
            s = sup[d.support]
            x0, y0, x1, y1 = s.rect
            assert x0 <= d.pos[0] <= x1 and y0 <= d.pos[1] <= y1
            assert d.pos[2] >= s.z + 0.01 - 1e-12
            assert d.body == (f"{d.name}_{d.instance}" if d.instance else f"clutter_{d.name}")
    assert {1, 2, 3, 4, 5} <= set(counts) and counts.count(0) <= 4


def test_different_seeds_differ(synth):
    kw = {k: synth["kwargs"][k] for k in ("viewpoints", "supports", "sizes")}
    a = draw_placement(np.random.default_rng(1), **kw)
    b = draw_placement(np.random.default_rng(2), **kw)
    assert a != b
