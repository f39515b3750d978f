"""Lighting of a compiled model: apply/current round trip, unknown and unlisted lamps."""

import numpy as np
import pytest
from pfmf.scenes.lighting import PRESET_NAMES, LampSetting, Lighting, preset
from pfmf.sim import lighting

from pfmf.errors import UnknownNameError


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_apply_then_current_round_trips(calib, name):
    light = preset(name, calib.desc.lamps)
    lighting.apply(calib.model, light)
    back = lighting.current(calib.model)
    for a, b in zip(light.lamps, back.lamps, strict=True):
        assert a.name == b.name
        np.testing.assert_allclose(np.multiply(a.rgb, a.intensity),
                                   np.multiply(b.rgb, b.intensity), atol=1e-6)
    np.testing.assert_allclose(back.ambient, light.ambient, atol=1e-6)
    np.testing.assert_allclose(back.headlight, light.headlight, atol=1e-6)
    lighting.apply(calib.model, preset("normal", calib.desc.lamps))


def test_unknown_lamp_lists_valid_names(calib):
    bad = Lighting(lamps=(LampSetting("no_such_lamp", 1.0, (1, 1, 1)),))
    with pytest.raises(UnknownNameError, match="calib_lamp_ceiling, calib_lamp_side"):
        lighting.apply(calib.model, bad)


def test_lamps_not_listed_are_off(calib):
    lamps = calib.desc.lamps
    one = Lighting(lamps=(LampSetting(lamps[0].name, 1.0, (1, 1, 1)),))
    lighting.apply(calib.model, one)
    assert calib.model.light_active.tolist() == [1, 0]
    lighting.apply(calib.model, preset("normal", lamps))
