"""The cast-correction helpers of studies/colour_constancy.py against hand computations."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[2] / "studies" / "colour_constancy.py"
_spec = importlib.util.spec_from_file_location("colour_constancy", _PATH)
cc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cc)


def test_grey_world_gains_hand_values():
    img = np.zeros((2, 2, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 10, 20, 60  # channel means 10, 20, 60; grey 30
    np.testing.assert_allclose(cc.grey_world_gains(img), [3.0, 1.5, 0.5])
    np.testing.assert_array_equal(cc.scaled(img, cc.grey_world_gains(img)), np.full_like(img, 30))


def test_scaled_rounds_and_clips():
    img = np.array([[[100, 200, 3]]], np.uint8)
    np.testing.assert_array_equal(cc.scaled(img, np.array([1.5, 2.0, 0.5])), [[[150, 255, 2]]])


def test_oracle_gains_undo_a_diagonal_cast():
    """A per-channel cast (as MuJoCo renders a coloured light on a diffuse surface) is undone
    by the ratio of channel means, up to the rounding of the cast image."""
    rng = np.random.default_rng(0)
    img = rng.integers(40, 220, (30, 40, 3)).astype(np.uint8)
    cast = cc.scaled(img, np.array([0.9, 0.45, 0.1]))
    back = cc.scaled(cast, cc.channel_means(img) / cc.channel_means(cast))
    assert np.abs(back.astype(int) - img.astype(int)).max() <= 6
    assert np.abs(back.astype(int) - img.astype(int)).mean() < 2.0
