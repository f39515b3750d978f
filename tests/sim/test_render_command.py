"""``pfmf render``: bad names list the valid ones; a frame directory is written."""

import mujoco
import pytest
from pfmf.experiments.cli import main


@pytest.mark.parametrize("argv, listed", [
    (["--view", "99", "--condition", "normal"], "0 (table_from_east)"),
    (["--view", "0", "--condition", "foggy"], "dark, different_colour, normal"),
    (["--view", "0", "--condition", "dark", "--quality", "ultra"], "fast, quality"),
    (["--view", "0", "--condition", "dark", "--room", "kitchen"], "calibration, living"),
    (["--view", "nowhere", "--condition", "dark", "--room", "calibration"], "0 (front)"),
])
def test_unknown_names_list_the_valid_ones(argv, listed, tmp_path, capsys):
    assert main(["render", *argv, "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert "error: unknown" in err and listed in err


@pytest.mark.slow
@pytest.mark.parametrize("room, view, condition", [
    ("calibration", "1", "normal"), ("living", "3", "dark"),
    ("living", "sofa_close", "different_colour")])
def test_render_writes_a_frame(tmp_path, room, view, condition):
    from pfmf.sim.io import read_frame

    out = tmp_path / "frame"
    assert main(["render", "--room", room, "--view", view, "--condition", condition,
                 "--out", str(out)]) == 0
    f = read_frame(out)
    assert f.colour.shape == (480, 640, 3)
    if condition == "dark":
        assert f.colour.mean() <= 12
    m = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    assert m.camera("tof").id >= 0


def test_falls_back_to_the_calibration_room_without_the_living_room(monkeypatch):
    import sys

    from pfmf.experiments.commands import render

    monkeypatch.setitem(sys.modules, "pfmf.scenes.viewpoints", None)  # import -> ImportError
    desc, views, room = render._room("living")
    assert room == "calibration" and desc.name == "calibration_room" and len(views) == 5
    monkeypatch.undo()
    desc, views, room = render._room("living")
    assert room == "living" and len(views) == 20
