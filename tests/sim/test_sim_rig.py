"""The SensorRig on whole rooms: registration accuracy against an independent depth render,
TOF independent of visible light, dark and colour-cast images, segmentation, seeds."""

import cv2
import numpy as np
import pytest
from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
from pfmf.scenes.lighting import preset
from pfmf.sim import lighting
from pfmf.sim.rig import CAMERA_NAMES, RigConfig, SensorRig
from pfmf.sim.world import build_world
from simtest_helpers import project


def _living(view: int, *, noise: bool = True):
    from pfmf.scenes.room import living_room
    from pfmf.scenes.viewpoints import VIEWPOINTS

    world = build_world(living_room(), rig=RigConfig(noise=noise),
                        T_world_rig=VIEWPOINTS[view].T_world_rig)
    return world, SensorRig(world)


def test_frame_fields(calib_ideal):
    world, rig = calib_ideal
    f = rig.capture(np.random.default_rng(0))
    assert f.colour.shape == (480, 640, 3) and f.colour.dtype == np.uint8
    assert f.colour_right.shape == (480, 640, 3)
    assert f.depth.shape == (480, 640) and f.depth.dtype == np.float32
    assert f.tof_depth.shape == (144, 176) and f.tof_depth.dtype == np.float32
    assert f.segmentation.shape == (480, 640) and f.segmentation.dtype == np.int32
    n = int(np.isfinite(f.tof_depth).sum())
    assert f.points_tof.shape == (n, 3) and f.points_colour.shape == (n, 3)
    assert f.points_source.shape == (n,)
    assert set(f.cameras) == set(CAMERA_NAMES)
    np.testing.assert_allclose(f.K, rig.K["ccd_left"])
    np.testing.assert_allclose(f.T_world_tof, world.T_world_rig)
    assert f.instances == world.instances


def test_segmentation_is_instances_where_they_project(calib_ideal):
    world, rig = calib_ideal
    f = rig.capture(np.random.default_rng(0))
    assert set(np.unique(f.segmentation)) <= {0, *world.instances}
    Tcw = np.linalg.inv(f.T_world_ccd)
    for body in world.desc.bodies:
        if body.instance == 0:
            continue
        u, v = np.rint(project(f.K, Tcw, body.pos)).astype(int)
        if 0 <= u < 640 and 0 <= v < 480 and body.object_name != "checkerboard":
            assert f.segmentation[v, u] == body.instance, body.name


def _registration_errors(world, rig, T):
    world.set_rig_pose(T)
    f = rig.capture(np.random.default_rng(0))
    true = rig.render_depth("ccd_left")
    sel = np.isfinite(true) & (true >= 1.0) & (true <= 3.0)
    ok = sel & np.isfinite(f.depth)
    return np.abs(f.depth[ok] - true[ok]), ok.sum() / max(sel.sum(), 1)


@pytest.mark.slow
@pytest.mark.parametrize("view", range(len(calibration_viewpoints())))
def test_registration_accuracy_calibration_room(calib_ideal, view):
    world, rig = calib_ideal
    err, coverage = _registration_errors(world, rig, calibration_viewpoints()[view][1])
    assert len(err) > 2000
    assert np.median(err) < 0.01
    assert coverage > 0.8


@pytest.mark.slow
@pytest.mark.parametrize("view", [0, 4, 9, 13, 18])
def test_registration_accuracy_living_room(view):
    world, rig = _living(view, noise=False)
    with rig:
        err, coverage = _registration_errors(world, rig, world.T_world_rig)
    assert len(err) > 2000
    assert np.median(err) < 0.01
    assert coverage > 0.8


@pytest.mark.slow
@pytest.mark.parametrize("view", [0, 9, 16])
def test_tof_depth_unchanged_in_the_dark(view):
    world, rig = _living(view)
    with rig:
        lighting.apply(world.model, preset("normal", world.desc.lamps))
        normal = rig.capture(np.random.default_rng(1))
        lighting.apply(world.model, preset("dark", world.desc.lamps))
        dark = rig.capture(np.random.default_rng(2))
        dark_same_seed = rig.capture(np.random.default_rng(1))
    np.testing.assert_array_equal(dark_same_seed.tof_depth, normal.tof_depth)
    a, b = normal.tof_depth, dark.tof_depth
    assert abs(np.isfinite(a).mean() - np.isfinite(b).mean()) < 0.01
    both = np.isfinite(a) & np.isfinite(b)
    diff = (a - b)[both]
    assert abs(np.median(diff)) < 0.002
    assert np.median(np.abs(diff)) < 0.02
    assert normal.colour.mean() > 40
    assert dark.colour.mean() <= 12
    assert dark.light_level < 0.05


@pytest.mark.slow
def test_dark_is_noisy_not_merely_scaled():
    world, rig = _living(0)
    with rig:
        lighting.apply(world.model, preset("normal", world.desc.lamps))
        n = rig.capture(np.random.default_rng(1)).colour.astype(float)
        lighting.apply(world.model, preset("dark", world.desc.lamps))
        d = rig.capture(np.random.default_rng(1)).colour.astype(float)
    # relative noise: difference from a 5 x 5 blur, over the mean level
    def rel_noise(img):
        return np.abs(img - cv2.blur(img, (5, 5))).mean() / img.mean()
    assert rel_noise(d) > 3 * rel_noise(n)


def _mean_hue_deg(bgr: np.ndarray) -> float:
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV_FULL).reshape(-1, 3).astype(float)
    w = hsv[:, 1] / 255.0
    ang = hsv[:, 0] / 256.0 * 2 * np.pi
    return float(np.degrees(np.arctan2((w * np.sin(ang)).sum(), (w * np.cos(ang)).sum())))


def _casts():
    try:
        from pfmf.scenes.conditions import CAST_COLOURS
    except ImportError:
        return {"sodium": (1.0, 0.45, 0.08)}
    return CAST_COLOURS


@pytest.mark.slow
@pytest.mark.parametrize("cast", sorted(_casts()))
def test_different_colour_shifts_hue(cast):
    world, rig = _living(0)
    with rig:
        lighting.apply(world.model, preset("normal", world.desc.lamps))
        n = rig.capture(np.random.default_rng(1)).colour
        lighting.apply(world.model, preset("different_colour", world.desc.lamps,
                                           cast_rgb=_casts()[cast]))
        c = rig.capture(np.random.default_rng(1)).colour
    shift = abs((_mean_hue_deg(c) - _mean_hue_deg(n) + 180) % 360 - 180)
    sat = cv2.cvtColor(c, cv2.COLOR_BGR2HSV)[:, :, 1].mean()
    sat_n = cv2.cvtColor(n, cv2.COLOR_BGR2HSV)[:, :, 1].mean()
    assert shift > 15 or sat > 1.5 * sat_n, (shift, sat, sat_n)


@pytest.mark.slow
def test_noise_is_reproducible_from_the_seed():
    world = build_world(calibration_room(), rig=RigConfig(),
                        T_world_rig=calibration_viewpoints()[0][1])
    with SensorRig(world) as rig:
        ideal = rig.render_ideal()
        a = rig.sense(ideal, rng=np.random.default_rng(7))
        b = rig.sense(ideal, rng=np.random.default_rng(7))
        c = rig.sense(ideal, rng=np.random.default_rng(8))
    for name in ("colour", "colour_right", "depth", "tof_depth", "points_tof",
                 "points_colour", "points_source"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert not np.array_equal(a.colour, c.colour)
    assert not np.array_equal(a.tof_depth, c.tof_depth, equal_nan=True)


@pytest.mark.slow
def test_points_are_coloured_by_a_ccd_that_sees_them(calib_ideal):
    world, rig = calib_ideal
    world.set_rig_pose(calibration_viewpoints()[0][1])
    f = rig.capture(np.random.default_rng(0))
    assert (f.points_source == 0).mean() > 0.7
    from pfmf.sim import registration

    T = np.linalg.inv(f.T_world_ccd) @ f.T_world_tof
    u, v, _ = registration.project_points(f.points_tof[f.points_source == 0], T, f.K)
    ui, vi = np.rint(u).astype(int), np.rint(v).astype(int)
    np.testing.assert_array_equal(f.points_colour[f.points_source == 0], f.colour[vi, ui])
    # points seen by neither lie outside both images or behind something
    none = f.points_source == -1
    u, v, _ = registration.project_points(f.points_tof[none], T, f.K)
    inside = (u > -0.5) & (u < 639.5) & (v > -0.5) & (v < 479.5)
    assert inside.mean() < 0.5


@pytest.mark.slow
def test_quality_preset_renders_shadows():
    from pfmf.scenes.calibration_room import calibration_room as room

    T = calibration_viewpoints()[0][1]
    imgs = {}
    for q in ("fast", "quality"):
        w = build_world(room(), rig=RigConfig(noise=False), T_world_rig=T, quality=q)
        with SensorRig(w) as rig:
            imgs[q] = rig.capture(np.random.default_rng(0)).colour.astype(float)
    # shadows under the objects on the table darken the quality image a little
    assert imgs["quality"].mean() < imgs["fast"].mean()
