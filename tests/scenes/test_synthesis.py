"""Synthesised specs: deterministic, and physically at rest when rebuilt from their JSON."""

import json

import mujoco
import numpy as np
import pytest
from pfmf.scenes.spec import SceneSpec
from pfmf.scenes.synthesis import pending_indices, scene_dir, scene_streams, synthesise_spec
from pfmf.sim.physics import penetration_depths, settling_physics
from pfmf.sim.world import build_world


def _spec(synth, seed, index):
    spec, _ = synthesise_spec(seed, index, **synth["kwargs"])
    return SceneSpec.from_dict(json.loads(json.dumps(spec.to_dict())))


def _check_at_rest(synth, spec):
    """Rebuild the world from the spec alone, simulate 1 s: nothing moves > 5 mm, nothing
    penetrates anything by more than 4 mm."""
    world = build_world(spec.world_desc(), rig=synth["rig"], T_world_rig=spec.view.T_world_rig)
    m, d = world.model, world.data
    bodies = [f"{t.name}_{t.instance}" for t in spec.targets]
    ids = np.array([m.body(b).id for b in bodies])
    settling_physics(m, bodies + [f"clutter_{c.kind}" for c in spec.clutter])
    mujoco.mj_forward(m, d)
    pen0 = penetration_depths(m, d, ids)
    assert pen0.max() < 0.004, dict(zip(bodies, pen0, strict=True))
    start = d.xpos[ids].copy()
    mujoco.mj_step(m, d, nstep=int(round(1.0 / m.opt.timestep)))
    moved = np.linalg.norm(d.xpos[ids] - start, axis=1)
    assert moved.max() < 0.005, dict(zip(bodies, moved, strict=True))
    assert penetration_depths(m, d, ids).max() < 0.004


@pytest.mark.parametrize("index", range(3))
def test_settled_scene_is_at_rest_without_interpenetration(synth, index):
    _check_at_rest(synth, _spec(synth, 0, index))


@pytest.mark.slow
@pytest.mark.parametrize("index", range(3, 15))
def test_more_settled_scenes_at_rest(synth, index):
    _check_at_rest(synth, _spec(synth, 7, index))


def test_same_seed_same_spec_different_seed_differs(synth):
    a = json.dumps(_spec(synth, 5, 2).to_dict(), sort_keys=True)
    b = json.dumps(_spec(synth, 5, 2).to_dict(), sort_keys=True)
    c = json.dumps(_spec(synth, 6, 2).to_dict(), sort_keys=True)
    assert a == b and a != c


def test_spec_targets_are_valid_and_lighting_complete(synth):
    spec = _spec(synth, 1, 0)
    assert 1 <= len(spec.targets) <= 5
    for t in spec.targets:
        assert np.linalg.norm(t.quat) == pytest.approx(1.0, abs=1e-5)
    assert set(spec.lighting) == {"normal", "different_colour", "dark"}
    assert spec.lighting["different_colour"]["name"].startswith("different_colour:")


def test_streams_are_independent_of_other_scenes():
    a = [g.random() for g in scene_streams(3, 4)]
    b = [g.random() for g in scene_streams(3, 4)]
    c = [g.random() for g in scene_streams(3, 5)]
    assert a == b and a != c and len(set(a)) == 3


def test_pending_indices_follow_the_markers(tmp_path):
    for c in ("normal", "different_colour", "dark"):
        d = scene_dir(tmp_path, c, 1)
        d.mkdir(parents=True)
        (d / ".complete").write_text("1\n")
    (scene_dir(tmp_path, "normal", 2)).mkdir(parents=True)
    (scene_dir(tmp_path, "normal", 2) / ".complete").write_text("2\n")
    assert pending_indices(tmp_path, 4) == [0, 2, 3]
