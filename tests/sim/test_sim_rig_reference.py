"""The rig's output byte for byte against a plain reference implementation of its sensor
path (``reference_noise``, ``reference_registration`` and the functions below): the same
seed and renders give the same bytes in colour, colour_right, depth, tof_depth,
segmentation, points and amplitude, so the methods' detections cannot change."""

import mujoco
import numpy as np
import pytest
import reference_noise as ref_noise
import reference_registration as ref_reg
from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
from pfmf.scenes.lighting import preset
from pfmf.sim import lighting, noise, registration
from pfmf.sim.rig import RigConfig, SensorRig
from pfmf.sim.world import build_world

FRAME_ARRAYS = ("colour", "colour_right", "depth", "tof_depth", "segmentation",
                "points_tof", "points_colour", "points_source", "tof_amplitude")


def same_bytes(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal dtype, shape and bytes (NaN payloads and signed zeros included)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and (
        np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes())


def _reference_segment(rig: SensorRig, renderer) -> np.ndarray:
    """Geom id per pixel (-1: nothing or not a geom) through mujoco.Renderer's own
    segmentation mode."""
    renderer.enable_segmentation_rendering()
    try:
        seg = renderer.render()
    finally:
        renderer.disable_segmentation_rendering()
    ids = seg[:, :, 0].copy()
    ids[seg[:, :, 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
    return ids


def reference_segmentation(rig: SensorRig) -> tuple[np.ndarray, np.ndarray]:
    """(left-CCD instance ids, TOF NIR albedo) as the rig's render_ideal defines them."""
    data = rig.world.data
    rig._ccd.update_scene(data, camera="ccd_left")
    seg = rig._inst_lut[_reference_segment(rig, rig._ccd) + 1]
    rig._tof.update_scene(data, camera="tof")
    alb = rig._nir_lut[_reference_segment(rig, rig._tof) + 1]
    return seg, alb


def reference_sense(rig: SensorRig, ideal, rng: np.random.Generator) -> dict:
    """SensorRig.sense written plainly (draws in order TOF, left CCD, right CCD)."""
    cfg = rig.config
    Kt = rig.K["tof"]
    d_true = ideal.tof_depth
    d_fill = np.where(np.isfinite(d_true), d_true, np.float32(2.0 * cfg.tof.max_range_m))
    cos_inc = ref_noise.cos_incidence(d_fill, Kt, jump_m=cfg.tof.flying_jump_m)
    rays = ref_noise.ray_norms(Kt, cfg.tof.width, cfg.tof.height)
    amp = ref_noise.tof_amplitude(d_true, ideal.tof_nir_albedo, cos_inc, rays)
    table = ref_noise.ccd_table(cfg.ccd, boost=ideal.boost,
                                lin_table=ref_noise.linearise_table(cfg.ccd.gamma),
                                noise=cfg.noise)
    if cfg.noise:
        tof = ref_noise.tof_noise(rng, d_true, amp, rays, cfg.tof,
                                  table=ref_noise.normal_table())
    else:
        tof = ref_noise.tof_kernel(d_true, amp, rays, cfg.tof, z=None, u_fly=None, mix=None)
    images = []
    for raw in (ideal.raw_left, ideal.raw_right):
        x = ref_noise.bayer_mosaic(raw) if cfg.ccd.bayer else raw
        x = ref_noise.ccd_noise(rng, x, table) if cfg.noise else ref_noise.ccd_apply(x, table,
                                                                                     None)
        images.append(ref_noise.demosaic(x) if cfg.ccd.bayer else x)
    left, right = images
    size = (cfg.ccd.width, cfg.ccd.height)
    jump = cfg.tof.flying_jump_m
    T_l, T_r = rig.T_cam_tof("ccd_left"), rig.T_cam_tof("ccd_right")
    depth, zb_left = ref_reg.register(tof, Kt, rig.K["ccd_left"], T_l, size, jump_m=jump)
    K_r4 = ref_reg.scaled_K(rig.K["ccd_right"], 0.25)
    size4 = (cfg.ccd.width // 4, cfg.ccd.height // 4)
    _, zb_right = ref_reg.register(tof, Kt, K_r4, T_r, size4, upsample=1, jump_m=jump,
                                   fill=False)
    ok = np.isfinite(tof)
    pts = ref_noise.backproject(np.where(ok, tof, 0.0), Kt)[ok]
    colours, source = ref_reg.colour_points(pts, views=[
        (T_l, rig.K["ccd_left"], left, rig.K["ccd_left"], zb_left),
        (T_r, rig.K["ccd_right"], right, K_r4, zb_right)])
    return {"colour": left, "colour_right": right, "depth": depth, "tof_depth": tof,
            "points_tof": pts, "points_colour": colours, "points_source": source,
            "tof_amplitude": amp}


def check_frames(rig: SensorRig, seed: int, n: int) -> None:
    """``n`` frames of the rig from one seed against the reference, byte for byte."""
    rng, rng_ref = np.random.default_rng(seed), np.random.default_rng(seed)
    for k in range(n):
        ideal = rig.render_ideal()
        seg, alb = reference_segmentation(rig)
        assert same_bytes(ideal.segmentation, seg), f"frame {k}: segmentation"
        assert same_bytes(ideal.tof_nir_albedo, alb), f"frame {k}: tof_nir_albedo"
        frame = rig.sense(ideal, rng=rng)
        ref = reference_sense(rig, ideal, rng_ref)
        for name, arr in ref.items():
            assert same_bytes(getattr(frame, name), arr), f"frame {k}: {name}"
    # the streams are at the same place after the frames
    assert rng.integers(1 << 62) == rng_ref.integers(1 << 62)


def test_byte_comparison_sees_one_ulp_and_a_nan_sign():
    a = np.linspace(0.5, 3.0, 64, dtype=np.float32).reshape(8, 8)
    a[2, 3] = np.nan
    assert same_bytes(a, a.copy())
    b = a.copy()
    b[5, 5] = np.nextafter(b[5, 5], np.float32(10))
    assert not same_bytes(a, b)
    c = a.copy()
    c[2, 3] = -c[2, 3]  # -NaN: equal as values with equal_nan, different bytes
    assert np.array_equal(a, c, equal_nan=True) and not same_bytes(a, c)
    assert not same_bytes(a, a.astype(np.float64))


@pytest.fixture(scope="module")
def calib_rigs():
    """(noisy, noise-free) rigs on the calibration room (it has instances)."""
    out = []
    for noisy in (True, False):
        world = build_world(calibration_room(), rig=RigConfig(noise=noisy),
                            T_world_rig=calibration_viewpoints()[0][1])
        out.append(SensorRig(world))
    yield out
    for rig in out:
        rig.close()


@pytest.mark.parametrize("light", ["normal", "dark"])
@pytest.mark.parametrize("noisy", [True, False])
def test_rig_frames_equal_the_reference(calib_rigs, light, noisy):
    rig = calib_rigs[0 if noisy else 1]
    world = rig.world
    lighting.apply(world.model, preset(light, world.desc.lamps))
    try:
        check_frames(rig, seed=11, n=2)
        if light == "dark":
            assert rig.render_ideal().boost > 1.0  # the raised-lights path is covered
    finally:
        lighting.apply(world.model, preset("normal", world.desc.lamps))


@pytest.mark.slow
@pytest.mark.parametrize("view", [0, 9, 16])
@pytest.mark.parametrize("light", ["normal", "dark"])
def test_living_room_frames_equal_the_reference(view, light):
    from pfmf.scenes.room import living_room
    from pfmf.scenes.viewpoints import VIEWPOINTS

    world = build_world(living_room(), rig=RigConfig(), T_world_rig=VIEWPOINTS[view].T_world_rig)
    with SensorRig(world) as rig:
        lighting.apply(world.model, preset(light, world.desc.lamps))
        check_frames(rig, seed=view, n=3)


def _holey_depth(seed: int, shape=(120, 160), *, with_inf: bool = False) -> np.ndarray:
    """A noisy two-plane depth with isolated and clustered NaN holes."""
    r = np.random.default_rng(seed)
    h, w = shape
    d = np.where(np.arange(w)[None, :] < w // 2, 1.5, 2.4) + 0.01 * r.standard_normal((h, w))
    d = d.astype(np.float32)
    d[r.random((h, w)) < 0.15] = np.nan
    d[40:48, 60:70] = np.nan
    if with_inf:
        d[r.random((h, w)) < 0.01] = np.inf
    return d


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("with_inf", [False, True])
def test_fill_sampling_holes_equals_the_reference(seed, with_inf):
    d = _holey_depth(seed, with_inf=with_inf)
    for kw in ({"jump_m": 0.08}, {"jump_m": 0.2, "min_neighbours": 4}):
        assert same_bytes(registration.fill_sampling_holes(d, **kw),
                          ref_reg.fill_sampling_holes(d, **kw))


@pytest.mark.parametrize("seed", range(3))
def test_register_and_colour_points_equal_the_reference(seed):
    r = np.random.default_rng(seed)
    K_tof = np.array([[220.0, 0, 87.5], [0, 228.0, 71.5], [0, 0, 1]])
    K_ccd = np.array([[879.0, 0, 319.5], [0, 879.0, 239.5], [0, 0, 1]])
    d = _holey_depth(seed, (144, 176))
    rot = np.eye(4)
    c, s = np.cos(0.02 * (seed + 1)), np.sin(0.02 * (seed + 1))
    rot[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    rot[:3, 3] = (0.05, 0.01, 0.02)  # the general path (rotation, offsets in y and z)
    rectified = np.eye(4)
    rectified[0, 3] = 0.05  # the rectified path (baseline along x)
    for T in (rectified, rot):
        got = registration.register(d, K_tof, K_ccd, T, (640, 480), jump_m=0.08)
        want = ref_reg.register(d, K_tof, K_ccd, T, (640, 480), jump_m=0.08)
        assert all(same_bytes(g, w) for g, w in zip(got, want, strict=True))
    ok = np.isfinite(d)
    pts = ref_noise.backproject(np.where(ok, d, 0.0), K_tof)[ok]
    assert same_bytes(noise.backproject_valid(d, K_tof), pts)
    T_l, T_r = np.eye(4), np.eye(4)
    T_l[0, 3], T_r[0, 3] = 0.05, -0.05
    K4 = ref_reg.scaled_K(K_ccd, 0.25)
    zb_l = ref_reg.register(d, K_tof, K_ccd, T_l, (640, 480), jump_m=0.08)[1]
    zb_r = ref_reg.register(d, K_tof, K4, T_r, (160, 120), upsample=1, fill=False)[1]
    img_l = r.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    img_r = r.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    views = [(T_l, K_ccd, img_l, K_ccd, zb_l), (T_r, K_ccd, img_r, K4, zb_r)]
    got = registration.colour_points(pts, views=views)
    want = ref_reg.colour_points(pts, views=views)
    assert all(same_bytes(g, w) for g, w in zip(got, want, strict=True))
    assert (want[1] == -1).any() and (want[1] == 1).any()  # both views and none occur
