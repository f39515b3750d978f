"""Sensor models apart from rendering: normal table, CCD camera model, TOF amplitude,
noise, invalid and flying pixels; reproducible draws."""

from dataclasses import replace
from statistics import NormalDist

import numpy as np
import pytest
from pfmf.sim import noise
from pfmf.sim.cameras import CcdConfig, TofConfig
from pfmf.sim.rig import RigConfig, camera_K


def test_normal_table_matches_the_standard_library():
    t = noise.normal_table()
    nd = NormalDist()
    for k in (0, 1, 100, 20000, 32767, 32768, 50000, 65535):
        assert t[k] == pytest.approx(nd.inv_cdf((k + 0.5) / 65536), abs=1e-5)
    assert abs(t.mean()) < 1e-6 and t.std() == pytest.approx(1.0, abs=1e-3)


def test_standard_normal_draws_are_reproducible():
    t = noise.normal_table()
    a = noise.standard_normal(np.random.default_rng(3), (100, 100), t)
    b = noise.standard_normal(np.random.default_rng(3), (100, 100), t)
    c = noise.standard_normal(np.random.default_rng(4), (100, 100), t)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert abs(a.mean()) < 0.05 and a.std() == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("gamma", [1.0, 2.2])
def test_ccd_without_noise_reproduces_the_render(gamma):
    ccd = CcdConfig(gamma=gamma)
    lin = noise.linearise_table(gamma)
    tab = noise.ccd_table(ccd, boost=1.0, lin_table=lin,
                          noise=False)
    np.testing.assert_array_equal(tab, np.arange(256))


@pytest.mark.parametrize("boost", [1.0, 4.0, 33.3])
def test_boost_is_scaled_back(boost):
    """A render made under lights x boost and scaled back equals the plain render / boost."""
    ccd = CcdConfig()
    lin = noise.linearise_table(ccd.gamma)
    tab = noise.ccd_table(ccd, boost=boost, lin_table=lin,
                          noise=False)
    assert np.abs(tab - np.arange(256) / boost).max() <= 0.5 + 1e-4


def test_ccd_table_equals_the_kernel():
    ccd = CcdConfig()
    lin = noise.linearise_table(ccd.gamma)
    tab = noise.ccd_table(ccd, boost=2.0, lin_table=lin, noise=True)
    rng = np.random.default_rng(0)
    raw = rng.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    zi = rng.integers(0, noise.CCD_Z_LEVELS, raw.shape, dtype=np.uint8)
    z = noise._norm_ppf((np.arange(noise.CCD_Z_LEVELS) + 0.5) / noise.CCD_Z_LEVELS)
    z = (z / z.std()).astype(np.float32)
    rad = noise.ccd_radiance(raw, boost=2.0, table=lin, gamma=ccd.gamma)
    direct = noise.ccd_kernel(rad, z[zi], ccd)
    np.testing.assert_array_equal(noise.ccd_apply(raw, tab, zi), direct)


@pytest.mark.parametrize("level", [10, 60, 200])
@pytest.mark.parametrize("gain", [1.0, 4.0])
def test_ccd_noise_has_the_shot_and_read_noise_variance(level, gain):
    """Standard deviation of a flat patch = gain * sqrt(e + read^2) / full_well * 255."""
    ccd = CcdConfig(gain=gain)
    raw = np.full((200, 200, 3), level, np.uint8)
    tab = noise.ccd_table(ccd, boost=1.0, lin_table=noise.linearise_table(ccd.gamma),
                          noise=True)
    img = noise.ccd_noise(np.random.default_rng(1), raw, tab).astype(float)
    e = level / 255.0 * ccd.full_well_e * ccd.exposure
    sigma = gain * np.sqrt(e + ccd.read_noise_e ** 2) / ccd.full_well_e * 255.0
    mean = min(gain * level, 255.0)
    if mean + 3 * sigma < 255:
        assert img.mean() == pytest.approx(mean, abs=0.1 + 0.02 * sigma)
        assert img.std() == pytest.approx(np.sqrt(sigma ** 2 + 1 / 12), rel=0.06)


def test_dark_image_is_noisy_not_scaled():
    """At 3 % light the signal-to-noise ratio falls, as a real sensor's does."""
    ccd = CcdConfig()
    tabs = {b: noise.ccd_table(ccd, boost=b, lin_table=noise.linearise_table(ccd.gamma),
                               noise=True) for b in (1.0, 33.3)}
    raw = np.full((200, 200, 3), 120, np.uint8)
    snr = {b: (lambda x: x.mean() / x.std())(
        noise.ccd_noise(np.random.default_rng(0), raw, t).astype(float))
        for b, t in tabs.items()}
    assert snr[1.0] > 3 * snr[33.3]


def _plane_depth(K, w, h, n, d):
    """Planar depth of the plane n . p = d seen by a pinhole camera (hand formula)."""
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rx, ry = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    return (d / (n[0] * rx + n[1] * ry + n[2])).astype(np.float32), rx, ry


@pytest.mark.parametrize("n", [(0, 0, 1), (0.5, 0, 0.866), (0, -0.7, 0.714), (0.3, 0.4, 0.866)])
def test_cos_incidence_of_a_plane(n):
    cfg = RigConfig()
    K = camera_K(cfg, "tof")
    n = np.asarray(n) / np.linalg.norm(n)
    depth, rx, ry = _plane_depth(K, 176, 144, n, 2.0)
    ray = np.stack([rx, ry, np.ones_like(rx)], -1)
    expect = np.abs(ray @ n) / np.linalg.norm(ray, axis=-1)
    np.testing.assert_allclose(noise.cos_incidence(depth, K), expect, atol=2e-3)


def test_amplitude_and_sigma():
    rays = np.ones((1, 3), np.float32)
    depth = np.array([[1.0, 2.0, np.nan]], np.float32)
    amp = noise.tof_amplitude(depth, np.full((1, 3), 0.5, np.float32),
                              np.ones((1, 3), np.float32), rays)
    np.testing.assert_allclose(amp, [[0.5, 0.125, 0.0]])
    tof = TofConfig()
    s = noise.tof_sigma(np.array([tof.amplitude_ref, tof.amplitude_ref / 4, 1e-9]), tof)
    np.testing.assert_allclose(s, [tof.sigma_ref_m, 2 * tof.sigma_ref_m, tof.sigma_max_m],
                               rtol=1e-6)


def test_tof_invalid_pixels():
    tof = TofConfig()
    rays = np.ones((1, 5), np.float32)
    depth = np.array([[0.2, 1.0, 4.9, 5.5, 1.0]], np.float32)
    amp = np.array([[1.0, 1.0, 1.0, 1.0, tof.min_amplitude / 2]], np.float32)
    out = noise.tof_kernel(depth, amp, rays, tof, z=None, u_fly=None, mix=None)
    np.testing.assert_array_equal(np.isfinite(out), [[False, True, True, False, False]])


def test_tof_noise_statistics_and_flying_pixels():
    tof = TofConfig()
    h, w = 144, 176
    depth = np.full((h, w), 2.0, np.float32)
    depth[:, w // 2:] = 3.0  # a depth step down the middle
    rays = np.ones((h, w), np.float32)
    amp = np.full((h, w), tof.amplitude_ref, np.float32)
    out = noise.tof_noise(np.random.default_rng(0), depth, amp, rays, tof,
                          table=noise.normal_table())
    far_from_step = np.r_[0:w // 2 - 3, w // 2 + 3:w]
    err = (out - depth)[:, far_from_step]
    assert err.std() == pytest.approx(tof.sigma_ref_m, rel=0.05)
    edge = out[:, w // 2 - 1:w // 2 + 1]
    between = (edge > 2.0 + 4 * tof.sigma_ref_m) & (edge < 3.0 - 4 * tof.sigma_ref_m)
    assert 0.2 < between.mean() < 0.8  # flying pixels between the two surfaces
    assert not ((err > 0.05) | (err < -0.05)).any()
    again = noise.tof_noise(np.random.default_rng(0), depth, amp, rays, tof,
                            table=noise.normal_table())
    np.testing.assert_array_equal(out, again)


def test_tof_noise_grows_as_amplitude_falls():
    tof = replace(TofConfig(), flying_fraction=0.0)
    depth = np.full((100, 100), 2.0, np.float32)
    rays = np.ones_like(depth)
    stds = []
    for a in (0.3, 0.05, 0.01):
        out = noise.tof_noise(np.random.default_rng(0), depth, np.full_like(depth, a), rays,
                              tof, table=noise.normal_table())
        stds.append(np.nanstd(out))
    assert stds[0] < stds[1] < stds[2]


@pytest.mark.parametrize("bgr", [(30, 120, 200), (0, 0, 0), (255, 255, 255), (10, 250, 90)])
def test_bayer_mosaic_and_demosaic_keep_a_flat_colour(bgr):
    img = np.zeros((48, 64, 3), np.uint8)
    img[:] = bgr
    m = noise.bayer_mosaic(img)
    assert m.shape == (48, 64)
    assert m[0, 0] == bgr[2] and m[0, 1] == bgr[1] and m[1, 0] == bgr[1] and m[1, 1] == bgr[0]
    np.testing.assert_array_equal(noise.demosaic(m)[4:-4, 4:-4], img[4:-4, 4:-4])


def test_bayer_noise_is_one_draw_per_photosite():
    """Demosaicing spreads a photosite's noise to its neighbours: the noise of adjacent
    pixels of one channel is correlated, unlike three independent draws per pixel."""
    ccd = CcdConfig()
    tab = noise.ccd_table(ccd, boost=1.0, lin_table=noise.linearise_table(ccd.gamma),
                          noise=True)
    raw = np.full((200, 200, 3), 60, np.uint8)
    rng = np.random.default_rng(0)
    mosaic = noise.demosaic(noise.ccd_noise(rng, noise.bayer_mosaic(raw), tab)).astype(float)
    plain = noise.ccd_noise(rng, raw, tab).astype(float)

    def neighbour_corr(img):
        g = img[10:-10, 10:-10, 1] - img[10:-10, 10:-10, 1].mean()
        return float((g[:, 1:] * g[:, :-1]).mean() / g.var())
    assert neighbour_corr(mosaic) > 0.2
    assert abs(neighbour_corr(plain)) < 0.05
