"""Lighting as data: presets, ramps, light level, the dict round trip."""

import numpy as np
import pytest
from pfmf.scenes import lighting
from pfmf.scenes.lighting import LampSetting, Lighting

from pfmf.errors import InputError, UnknownNameError


@pytest.fixture
def lamps():
    from pfmf.scenes.calibration_room import calibration_room

    return calibration_room().lamps


def test_dark_scales_every_source_including_the_headlight(lamps):
    normal = lighting.preset("normal", lamps)
    dark = lighting.preset("dark", lamps, dark_fraction=0.03)
    for a, b in zip(normal.lamps, dark.lamps, strict=True):
        assert b.intensity == pytest.approx(0.03 * a.intensity)
    np.testing.assert_allclose(dark.headlight, 0.03 * np.asarray(normal.headlight))
    np.testing.assert_allclose(dark.ambient, 0.03 * np.asarray(normal.ambient))
    assert lighting.light_level(dark, reference=normal) == pytest.approx(0.03)
    assert lighting.light_level(normal, reference=normal) == pytest.approx(1.0)


@pytest.mark.parametrize("cast", [(1.0, 0.45, 0.06), (0.12, 0.25, 1.0), (0.2, 1.0, 0.15)])
def test_different_colour_is_the_cast_colour(lamps, cast):
    light = lighting.preset("different_colour", lamps, cast_rgb=cast)
    c = np.asarray(cast) / max(cast)
    for lp in (*light.lamps, LampSetting("ambient", 1.0, light.ambient),
               LampSetting("head", 1.0, light.headlight)):
        rgb = np.asarray(lp.rgb)
        np.testing.assert_allclose(rgb / rgb.max(), c, atol=1e-9)


def test_unknown_preset_lists_valid_names(lamps):
    with pytest.raises(UnknownNameError, match="dark, different_colour, normal"):
        lighting.preset("sunset", lamps)


@pytest.mark.parametrize("n", [1, 2, 5])
def test_ramp_endpoints_and_linearity(lamps, n):
    a = lighting.preset("normal", lamps)
    b = lighting.preset("dark", lamps)
    seq = lighting.ramp(a, b, n)
    assert len(seq) == n
    ref = lighting.preset("normal", lamps)
    levels = [lighting.light_level(x, reference=ref) for x in seq]
    assert levels[0] == pytest.approx(1.0)
    if n > 1:
        assert levels[-1] == pytest.approx(lighting.light_level(b, reference=ref))
        np.testing.assert_allclose(np.diff(levels), np.diff(levels)[0], atol=1e-9)


def test_ramp_rejects_bad_length(lamps):
    a = lighting.preset("normal", lamps)
    with pytest.raises(InputError):
        lighting.ramp(a, a, 0)


def test_dict_round_trip(lamps):
    light = lighting.preset("different_colour", lamps)
    assert Lighting.from_dict(light.to_dict()) == light
    with pytest.raises(InputError, match="lamps"):
        Lighting.from_dict({"ambient": [0, 0, 0], "headlight": [0, 0, 0]})
