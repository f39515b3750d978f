"""Particle-filter kernels: hand cases, brute force, and the draw-then-compute split."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pfmf.detector import particle_filter as pf

from pfmf.errors import InputError, UnknownNameError


def test_uniform_positions_maps_unit_square_onto_image():
    u = np.array([[0.0, 0.0], [0.5, 0.5], [0.999999, 0.999999]])
    xy = pf.uniform_positions(u, width=641, height=481)
    np.testing.assert_allclose(xy[:2], [[0, 0], [320, 240]])
    assert (xy[2] <= [640, 480]).all()


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_init_uniform_inside_and_reproducible(seed):
    a = pf.init_uniform(np.random.default_rng(seed), 500, width=640, height=480)
    b = pf.init_uniform(np.random.default_rng(seed), 500, width=640, height=480)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (500, 2)
    assert (a >= 0).all() and (a[:, 0] <= 639).all() and (a[:, 1] <= 479).all()
    # roughly uniform: each image quarter holds about a quarter of the particles
    q = (a[:, 0] > 319.5).astype(int) * 2 + (a[:, 1] > 239.5)
    assert np.bincount(q, minlength=4).min() > 90


def test_zero_particles_is_an_error():
    with pytest.raises(InputError, match="at least 1"):
        pf.init_uniform(np.random.default_rng(0), 0, width=10, height=10)
    with pytest.raises(InputError):
        pf.systematic_indices(np.ones(3), 0.5, n=0)


@pytest.mark.parametrize(
    ("xy", "expected"),
    [((-3.0, 5.0), (3.0, 5.0)),          # left border: back in by the overshoot
     ((101.0, 5.0), (97.0, 5.0)),        # right border at x = 99
     ((5.0, -0.5), (5.0, 0.5)),
     ((5.0, 52.0), (5.0, 46.0)),         # bottom border at y = 49
     ((-500.0, 500.0), (0.0, 0.0)),      # far out: reflection overshoots, clipped
     ((50.0, 20.0), (50.0, 20.0))])
def test_reflect_into_hand_cases(xy, expected):
    out = pf.reflect_into(np.array([xy]), width=100, height=50)
    np.testing.assert_allclose(out[0], expected)


def test_diffusion_kernel_is_the_draws_plus_reflection():
    xy = np.array([[10.0, 10.0], [0.5, 49.0]])
    z = np.array([[1.0, -2.0], [-1.0, 1.0]])
    out = pf.diffuse_kernel(xy, z, sigma_px=2.0, width=100, height=50)
    np.testing.assert_allclose(out, [[12.0, 6.0], [1.5, 47.0]])
    # per-particle sigma
    out = pf.diffuse_kernel(xy, z, sigma_px=np.array([0.0, 1.0]), width=100, height=50)
    np.testing.assert_allclose(out, [[10.0, 10.0], [0.5, 48.0]])


def test_diffuse_uses_rng_draws_and_stays_inside():
    xy = np.full((1000, 2), 3.0)
    out = pf.diffuse(np.random.default_rng(7), xy, sigma_px=20.0, width=64, height=48)
    z = np.random.default_rng(7).standard_normal(xy.shape)
    np.testing.assert_array_equal(out, pf.diffuse_kernel(xy, z, sigma_px=20.0, width=64,
                                                         height=48))
    assert (out >= 0).all() and (out[:, 0] <= 63).all() and (out[:, 1] <= 47).all()


def _brute_inverse_cdf(w, u):
    w = np.asarray(w, float) / np.sum(w)
    out = []
    for ui in u:
        c = 0.0
        for i, wi in enumerate(w):
            c += wi
            if ui < c:
                out.append(i)
                break
        else:
            out.append(len(w) - 1)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 10.0), min_size=1, max_size=30),
       st.lists(st.floats(0.0, 0.999), min_size=1, max_size=30))
def test_inverse_cdf_matches_brute_force(w, u):
    w = np.asarray(w)
    if w.sum() <= 0:
        w = np.ones_like(w)
    u = np.sort(np.asarray(u))
    np.testing.assert_array_equal(pf.inverse_cdf(w, u), _brute_inverse_cdf(w, u))


def test_systematic_hand_case():
    np.testing.assert_array_equal(pf.systematic_indices(np.array([0.5, 0.5]), 0.25, 4),
                                  [0, 0, 1, 1])
    np.testing.assert_array_equal(pf.systematic_indices(np.array([0.1, 0.0, 0.9]), 0.5),
                                  [2, 2, 2])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.01, 10.0), min_size=2, max_size=40), st.floats(0.0, 0.999))
def test_systematic_counts_within_floor_and_ceil(w, u0):
    w = np.asarray(w)
    n = len(w)
    counts = np.bincount(pf.systematic_indices(w, u0), minlength=n)
    expected = n * w / w.sum()
    assert counts.sum() == n
    assert (counts >= np.floor(expected) - 1e-9 - 1).all()  # systematic: |count - Nw| < 1
    assert (np.abs(counts - expected) < 1 + 1e-9).all()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.01, 10.0), min_size=2, max_size=40), st.integers(0, 2**31))
def test_residual_keeps_the_deterministic_copies(w, seed):
    w = np.asarray(w)
    n = len(w)
    u = np.random.default_rng(seed).random(n)
    idx = pf.residual_indices(w, u)
    counts = np.bincount(idx, minlength=n)
    assert idx.size == n
    assert (counts >= np.floor(n * w / w.sum() + 1e-12) - 1e-9).all()


@pytest.mark.parametrize("scheme", ["systematic", "residual"])
def test_resample_is_reproducible_and_unbiased(scheme):
    w = np.array([0.1, 0.2, 0.3, 0.4])
    a = pf.resample(np.random.default_rng(3), np.repeat(w, 250), scheme=scheme)
    b = pf.resample(np.random.default_rng(3), np.repeat(w, 250), scheme=scheme)
    np.testing.assert_array_equal(a, b)
    share = np.bincount(a // 250, minlength=4) / 1000
    np.testing.assert_allclose(share, w / w.sum(), atol=0.02)


def test_resample_unknown_scheme_lists_valid():
    with pytest.raises(UnknownNameError, match="residual, systematic"):
        pf.resample(np.random.default_rng(0), np.ones(3), scheme="stratified")


def test_effective_sample_size():
    assert pf.effective_sample_size(np.ones(50)) == pytest.approx(50)
    assert pf.effective_sample_size(np.eye(1, 50)[0]) == pytest.approx(1)
    w = np.array([1.0, 1.0, 2.0])  # 1 / (1/16 + 1/16 + 4/16)
    assert pf.effective_sample_size(w) == pytest.approx(16 / 6)


def test_normalise_degenerate_weights_become_uniform():
    np.testing.assert_allclose(pf.normalise(np.zeros(4)), 0.25)
    np.testing.assert_allclose(pf.normalise(np.array([np.nan, 1.0, np.inf, 1.0])),
                               [0, 0.5, 0, 0.5])
    with pytest.raises(InputError):
        pf.normalise(np.zeros(0))


def test_annealed_sigma_endpoints_and_geometric_middle():
    assert pf.annealed_sigma(24, 4, 0, 5) == pytest.approx(24)
    assert pf.annealed_sigma(24, 4, 4, 5) == pytest.approx(4)
    assert pf.annealed_sigma(16, 4, 1, 3) == pytest.approx(8)
    assert pf.annealed_sigma(16, 4, 0, 1) == pytest.approx(4)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 5.0), st.integers(0, 4)), min_size=1, max_size=40),
       st.integers(0, 2**31))
def test_grouped_resampling_is_systematic_inside_each_group(items, seed):
    w = np.array([a for a, _ in items])
    g = np.array([b for _, b in items])
    u = np.random.default_rng(seed).random(len(w))
    idx = pf.grouped_indices(w, g, u)
    assert idx.shape == w.shape
    np.testing.assert_array_equal(np.sort(g[idx]), np.sort(g))  # every group keeps its count
    for label in np.unique(g):
        members = np.flatnonzero(g == label)
        wg = w[members] if w[members].sum() > 0 else np.ones(members.size)
        want = members[pf.systematic_indices(wg, u[members[0]])]
        np.testing.assert_array_equal(np.sort(idx[g[idx] == label]), np.sort(want))


def test_mixture_resampling_keeps_a_weak_mode_alive():
    # 100 particles on a strong mode (group 0), 10 on a weak one (group 1)
    w = np.r_[np.full(100, 1.0), np.full(10, 0.01)]
    g = np.r_[np.zeros(100, int), np.ones(10, int)]
    rng = np.random.default_rng(0)
    glob = pf.resample(np.random.default_rng(0), w)
    mixed = pf.resample_mixture(rng, w, g, local_fraction=0.5)
    assert (g[glob] == 1).sum() == 0
    assert (g[mixed] == 1).sum() >= 2
    np.testing.assert_array_equal(
        mixed, pf.resample_mixture(np.random.default_rng(0), w, g, local_fraction=0.5))
