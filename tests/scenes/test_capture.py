"""The learning-phase capture: object centred, mask right, scale with distance, views differ."""

import numpy as np
import pytest
from pfmf.scenes.catalogue import OBJECT_NAMES
from pfmf.sim.capture import capture_object, object_quat, view_angles
from pfmf.sim.rig import RigConfig


def test_view_angles_cover_the_turn():
    a = view_angles(10)
    assert len(a) == 10
    yaws = [y for y, _ in a]
    assert yaws == sorted(yaws) and yaws[0] == 0.0 and yaws[-1] == 324.0
    assert len({p for _, p in a}) == 10 and all(0 <= p <= 45 for _, p in a)


def test_object_quat_tilts_the_top_towards_the_rig():
    """The rig looks along world +y: a pitched object's top leans towards -y."""
    import mujoco

    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, object_quat(0.0, 30.0))
    top = R.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(top, [0, -np.sin(np.radians(30)), np.cos(np.radians(30))], atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 90.0])
def test_object_quat_lying_lays_the_axis_across_the_table(yaw):
    """Lying: the object's vertical axis is horizontal, swung by the yaw about world z
    (yaw 0: across the image, world x; yaw 90: along the viewing axis, world y)."""
    import mujoco

    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, object_quat(yaw, 0.0, lying=True))
    axis = R.reshape(3, 3)[:, 2]
    want = np.array([np.cos(np.radians(yaw)), np.sin(np.radians(yaw)), 0.0])
    np.testing.assert_allclose(np.abs(axis @ want), 1.0, atol=1e-12)


def test_capture_lying_views_follow_the_upright_ones():
    views = capture_object("shampoo_bottle", rig_config=RigConfig(),
                           rng=np.random.default_rng(0), views=2, distances=(0.7,),
                           lying_views=2)
    assert [v.lying for v in views] == [False, False, True, True]
    assert [v.view_index for v in views] == [0, 1, 2, 3]
    _check("shampoo_bottle", views)
    # a bottle: upright its mask box is tall, lying at yaw 45 / 135 it is wider than tall
    boxes = [(np.ptp(np.nonzero(v.mask)[1]), np.ptp(np.nonzero(v.mask)[0])) for v in views]
    assert all(h > 2 * w for w, h in boxes[:2])
    assert all(w > h for w, h in boxes[2:]), boxes
    with pytest.raises(Exception, match="lying_views"):
        capture_object("ball", rig_config=RigConfig(), rng=np.random.default_rng(0),
                       distances=(0.7,), lying_views=-1)


def _check(name, views):
    by_d = {}
    for v in views:
        m = v.mask
        assert m.shape == (480, 640) and m.dtype == bool
        assert np.array_equal(m, v.frame.segmentation == 1)
        assert m.sum() > 50, f"{name} invisible at {v.distance_m} m"
        ys, xs = np.nonzero(m)
        # centred: the bounding box centre is near the principal point
        cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
        assert abs(cx - 319.5) < 40 and abs(cy - 239.5) < 40, (name, cx, cy)
        if v.distance_m >= 0.7:  # fully in the image, off the borders
            assert xs.min() > 0 and ys.min() > 0 and xs.max() < 639 and ys.max() < 479
        by_d.setdefault(v.distance_m, []).append(int(m.sum()))
    return {d: float(np.mean(a)) for d, a in by_d.items()}


@pytest.mark.parametrize("name", ["yellow_plush"])
def test_capture_quick(name):
    views = capture_object(name, rig_config=RigConfig(), rng=np.random.default_rng(0), views=3,
                           distances=(0.7, 1.4))
    assert len(views) == 6
    assert [v.view_index for v in views] == [0, 1, 2, 0, 1, 2]
    area = _check(name, views)
    # pinhole: area scales with 1 / distance^2 (a little slack for perspective)
    assert area[0.7] / area[1.4] == pytest.approx(4.0, rel=0.15)
    masks = [v.mask for v in views[:3]]
    assert not np.array_equal(masks[0], masks[1])


@pytest.mark.slow
@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_capture_every_object(name):
    views = capture_object(name, rig_config=RigConfig(), rng=np.random.default_rng(1), views=2,
                           distances=(0.7,))
    _check(name, views)
    # the object in front of a plain backdrop: the background is nearly uniform
    v = views[0]
    bg = v.frame.colour[~v.mask].astype(float)
    assert bg.std(axis=0).max() < 12.0


def test_capture_rejects_bad_distances():
    from pfmf.errors import InputError

    with pytest.raises(InputError, match="distances"):
        capture_object("ball", rig_config=RigConfig(), rng=np.random.default_rng(0),
                       distances=(0.1,))


def test_alone_counts_match_a_segmentation_render_with_the_rest_hidden(synth):
    """Depth-based counts (the rig's renderer) equal a separate segmentation render of
    each target with every other geom hidden, and are >= its pixels in the full scene."""
    from pfmf.scenes.synthesis import synthesise_spec
    from pfmf.sim.capture import alone_pixel_counts, instance_segmentation, segmentation_renderer
    from pfmf.sim.rig import SensorRig
    from pfmf.sim.world import build_world

    spec, _ = synthesise_spec(0, 1, **synth["kwargs"])
    world = build_world(spec.world_desc(synth["objects"], synth["room"]), rig=synth["rig"],
                        T_world_rig=spec.view.T_world_rig)
    with SensorRig(world, synth["rig"]) as sensor:
        alone = alone_pixel_counts(world, sensor.render_depth)
    r = segmentation_renderer(world)
    try:
        full = instance_segmentation(world, r)
        visual = world.model.geom_group == 0
        for inst, n in alone.items():
            seg = instance_segmentation(world, r, visible_geoms=visual & (world.geom_instance == inst))
            assert n == int((seg == inst).sum()) > 0
            assert n >= int((full == inst).sum())
    finally:
        r.close()
    assert np.all(world.model.geom_group[world.model.geom_group != 3] == 0)  # restored
