"""Registration of TOF depth into the CCDs: synthetic geometry with known answers, OpenCV's
registerDepth as an independent reference, and occlusion (z-buffer)."""

import cv2
import numpy as np
import pytest
from pfmf.sim import registration
from pfmf.sim.rig import RigConfig, T_rig_cam, camera_K


def _rig():
    cfg = RigConfig()
    Kt, Kl = camera_K(cfg, "tof"), camera_K(cfg, "ccd_left")
    T_l_t = np.linalg.inv(T_rig_cam(cfg, "ccd_left"))
    return cfg, Kt, Kl, T_l_t


@pytest.mark.parametrize("z", [0.8, 1.5, 3.0, 4.5])
def test_fronto_parallel_plane_registers_exactly(z):
    """A rectified rig (translation only) keeps a fronto-parallel plane's depth."""
    cfg, Kt, Kl, T = _rig()
    depth = np.full((144, 176), z, np.float32)
    reg, _ = registration.register(depth, Kt, Kl, T, (640, 480))
    ok = np.isfinite(reg)
    assert ok.mean() > 0.85
    np.testing.assert_allclose(reg[ok], z, atol=1e-5)
    # the uncovered band is at the left image edge, as wide as the parallax says
    cols = np.flatnonzero(ok.any(axis=0))
    x_edge = (0 - 0.5 - Kt[0, 2]) / Kt[0, 0] * z + cfg.baseline_m / 2
    u_edge = Kl[0, 0] * x_edge / z + Kl[0, 2]
    assert cols.min() == pytest.approx(max(u_edge, 0), abs=1.5)


def test_against_cv2_register_depth():
    """At the TOF's own resolution (one CCD pixel per TOF pixel) this module's projection
    agrees with cv2.registerDepth wherever both give a depth."""
    cfg, Kt, Kl, T = _rig()
    rng = np.random.default_rng(0)
    u, v = np.meshgrid(np.arange(176), np.arange(144))
    depth = (2.0 + 0.004 * u + 0.3 * np.sin(v / 20.0)).astype(np.float32)
    depth[50:90, 60:100] = 1.0  # a box in front
    depth += rng.normal(0, 0.002, depth.shape).astype(np.float32)
    ours = registration.zbuffer(*_project_grid(depth, Kt, Kl, T), (640, 480))
    ref = cv2.registerDepth(Kt, Kl, None, T, depth, (640, 480), depthDilation=False)
    both = np.isfinite(ours) & np.isfinite(ref) & (ref > 0)
    assert both.sum() > 0.8 * depth.size
    assert np.mean(np.abs(ours[both] - ref[both]) < 1e-4) > 0.99


def _project_grid(depth, Kt, Kl, T):
    h, w = depth.shape
    xs = (np.arange(w) - Kt[0, 2]) / Kt[0, 0]
    ys = (np.arange(h) - Kt[1, 2]) / Kt[1, 1]
    return registration.project_xyz((xs[None, :] * depth).astype(np.float32),
                                    (ys[:, None] * depth).astype(np.float32), depth, T, Kl)


def test_occlusion_keeps_the_nearest_surface():
    """A near box hides the wall behind it; the wall strip the TOF cannot see (parallax
    shadow) stays NaN instead of being filled."""
    cfg, Kt, Kl, T = _rig()
    depth = np.full((144, 176), 3.0, np.float32)
    depth[40:100, 70:110] = 1.0
    reg, zb = registration.register(depth, Kt, Kl, T, (640, 480))
    # box centre seen in the left CCD
    xc = ((90 - Kt[0, 2]) / Kt[0, 0]) * 1.0 + cfg.baseline_m / 2
    uc = int(round(Kl[0, 0] * xc + Kl[0, 2]))
    assert reg[240, uc] == pytest.approx(1.0, abs=1e-5)
    vals = reg[240][np.isfinite(reg[240])]
    assert set(np.round(np.unique(vals), 3)) <= {1.0, 3.0}
    # the left CCD sits left of the TOF: the wall just left of the box is occluded
    # for the TOF, shadow width baseline/2 * f * (1/1 - 1/3) pixels
    shadow = int(np.isnan(reg[240, :uc]).sum() - np.isnan(reg[240, :40]).sum())
    expect = cfg.baseline_m / 2 * Kl[0, 0] * (1 / 1.0 - 1 / 3.0)
    assert shadow == pytest.approx(expect, abs=3)


def test_fill_only_single_sample_gaps():
    d = np.full((20, 20), 2.0, np.float32)
    d[5, 5] = np.nan            # one missing sample: filled
    d[10:14, 10:14] = np.nan    # a 4 x 4 hole: the centre stays NaN
    d[2, 15] = np.nan           # a gap at a depth step: stays NaN
    d[:, 16:] = 3.0
    out = registration.fill_sampling_holes(d, jump_m=0.08)
    assert out[5, 5] == pytest.approx(2.0)
    assert np.isnan(out[11:13, 11:13]).all()
    assert np.isnan(out[2, 15])


def test_upsample_does_not_blend_across_steps():
    d = np.full((10, 10), 1.0, np.float32)
    d[:, 5:] = 2.0
    up = registration.upsample_depth(d, 4, jump_m=0.08)
    assert set(np.unique(up)) == {1.0, 2.0}
    smooth = np.tile(np.linspace(1, 2, 10, dtype=np.float32), (10, 1))
    up = registration.upsample_depth(smooth, 4, jump_m=0.5)
    assert len(np.unique(up)) > 20  # bilinear inside a surface


def test_colour_points_prefers_left_then_right():
    cfg, Kt, Kl, T_l = _rig()
    Kr = camera_K(cfg, "ccd_right")
    T_r = np.linalg.inv(T_rig_cam(cfg, "ccd_right"))
    depth = np.full((144, 176), 2.0, np.float32)
    pts = np.stack([((np.arange(176) - Kt[0, 2]) / Kt[0, 0] * 2.0)[None, :].repeat(144, 0),
                    ((np.arange(144) - Kt[1, 2]) / Kt[1, 1] * 2.0)[:, None].repeat(176, 1),
                    depth], -1).reshape(-1, 3).astype(np.float32)
    _, zl = registration.register(depth, Kt, Kl, T_l, (640, 480), fill=False)
    _, zr = registration.register(depth, Kt, Kr, T_r, (640, 480), fill=False)
    left = np.zeros((480, 640, 3), np.uint8)
    left[:] = (255, 0, 0)
    right = np.zeros((480, 640, 3), np.uint8)
    right[:] = (0, 0, 255)
    col, src = registration.colour_points(pts, views=[(T_l, Kl, left, Kl, zl),
                                                      (T_r, Kr, right, Kr, zr)])
    assert set(np.unique(src)) <= {-1, 0, 1}
    assert (col[src == 0] == (255, 0, 0)).all() and (col[src == 1] == (0, 0, 255)).all()
    assert (col[src == -1] == 0).all()
    # right-coloured points lie beyond the left CCD's right image edge
    u, _, _ = registration.project_points(pts[src == 1], T_l, Kl)
    assert (u > 639).all()
