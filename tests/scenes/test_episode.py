"""Follow episodes as data: the lighting programmes and the carry path."""

import numpy as np
import pytest
from pfmf.scenes import episode as E
from pfmf.scenes.room import living_room

from pfmf.errors import UnknownNameError


@pytest.fixture(scope="module")
def lamps():
    return living_room().lamps


def test_fade_dark_ramps_to_dark_and_holds(lamps):
    seq, levels = E.light_programme("fade_dark", lamps, 60)
    assert len(seq) == len(levels) == 60
    assert levels[0] == pytest.approx(1.0)
    assert levels[-1] < 0.05 and levels[-10] == pytest.approx(levels[-1])
    assert np.all(np.diff(levels) <= 1e-12)


def test_cast_comes_and_goes(lamps):
    seq, levels = E.light_programme("cast", lamps, 80)
    names = [s.name for s in seq]
    assert names[0] == "normal" and names[-1] == "normal"
    assert "different_colour" in names


def test_lamp_off_switches_one_lamp_mid_episode(lamps):
    seq, levels = E.light_programme("lamp_off", lamps, 40)
    assert levels[19] == pytest.approx(1.0) and levels[20] < 0.95
    off = {lp.name: lp.intensity for lp in seq[-1].lamps}
    assert off[E.LAMP_OFF_NAME] == 0.0 and all(v > 0 for k, v in off.items()
                                                if k != E.LAMP_OFF_NAME)


def test_flicker_dips_in_the_middle_half_only(lamps):
    _, levels = E.light_programme("flicker", lamps, 40)
    levels = np.array(levels)
    assert np.allclose(levels[:10], 1.0) and np.allclose(levels[30:], 1.0)
    assert levels[10:30].min() < 0.8


def test_carry_path_is_smooth_at_walking_pace():
    t = np.arange(0.0, 9.0, 0.01)
    p = np.array([E.carry_pose(x, 0.5, 0.55) for x in t])
    assert np.allclose(p[0], [*E.TABLE_START, 0.5]) and np.allclose(p[-1], [*E.STAND_END, 0.55])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.01
    assert 0.8 < speed.max() < 2.0           # walking pace, no jumps
    assert np.abs(np.diff(speed)).max() < 0.1  # smooth (no step in speed)


def test_bad_names_say_what_is_valid(lamps):
    with pytest.raises(UnknownNameError, match="fade_dark"):
        E.light_programme("strobe", lamps, 10)
    with pytest.raises(UnknownNameError, match="carry"):
        E.Episode("tea_box", motion="throw")
    with pytest.raises(UnknownNameError, match="lamp_off"):
        E.Episode("tea_box", light="disco")
