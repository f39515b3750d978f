"""Frame files: write_frame / read_frame round trip and clear errors on bad files."""

import json

import mujoco
import numpy as np
import pytest
from pfmf.sim.io import depth_to_mm, mm_to_depth, read_frame, write_frame

from pfmf.errors import FileFormatError


@pytest.fixture(scope="module")
def frame_and_world():
    from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
    from pfmf.sim.rig import RigConfig, SensorRig
    from pfmf.sim.world import build_world

    world = build_world(calibration_room(), rig=RigConfig(),
                        T_world_rig=calibration_viewpoints()[0][1])
    with SensorRig(world) as rig:
        frame = rig.capture(np.random.default_rng(0))
    return frame, world


def test_depth_mm_round_trip():
    d = np.array([[0.0004, 1.2344, np.nan, 5.0]], np.float32)
    mm = depth_to_mm(d)
    np.testing.assert_array_equal(mm, [[0, 1234, 0, 5000]])
    back = mm_to_depth(mm)
    assert np.isnan(back[0, 0]) and np.isnan(back[0, 2])
    assert back[0, 1] == pytest.approx(1.234)


def test_frame_round_trip(frame_and_world, tmp_path):
    frame, world = frame_and_world
    write_frame(tmp_path, frame, world)
    for name in ("scene.xml", "colour.png", "colour_right.png", "depth.png", "tof_depth.png",
                 "segmentation.png", "frame.json", "points.npz"):
        assert (tmp_path / name).is_file(), name
    back = read_frame(tmp_path)
    np.testing.assert_array_equal(back.colour, frame.colour)
    np.testing.assert_array_equal(back.colour_right, frame.colour_right)
    np.testing.assert_array_equal(back.segmentation, frame.segmentation)
    for a, b in ((back.depth, frame.depth), (back.tof_depth, frame.tof_depth)):
        keep = np.isfinite(b) & (b >= 0.0005)
        np.testing.assert_array_equal(np.isfinite(a), keep)
        assert np.abs(a[keep] - b[keep]).max() <= 0.0005 + 1e-6
    np.testing.assert_array_equal(back.points_tof, frame.points_tof)
    np.testing.assert_array_equal(back.points_colour, frame.points_colour)
    np.testing.assert_array_equal(back.points_source, frame.points_source)
    np.testing.assert_array_equal(back.tof_amplitude, frame.tof_amplitude)
    np.testing.assert_array_equal(back.K, frame.K)
    for n, c in frame.cameras.items():
        b = back.cameras[n]
        assert (b.name, b.width, b.height) == (c.name, c.width, c.height)
        np.testing.assert_array_equal(b.K, c.K)
        np.testing.assert_array_equal(b.T_world_cam, c.T_world_cam)
    assert back.instances == frame.instances
    assert back.lighting == frame.lighting
    assert back.light_level == pytest.approx(frame.light_level)
    # scene.xml loads with stock MuJoCo from its own directory, cameras named as the rig's
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    assert {m.camera(i).name for i in range(m.ncam)} == {"ccd_left", "ccd_right", "tof"}


def test_frame_json_is_plain(frame_and_world, tmp_path):
    frame, _ = frame_and_world
    write_frame(tmp_path, frame)
    meta = json.loads((tmp_path / "frame.json").read_text())
    cam = meta["cameras"]["ccd_left"]
    assert cam["width"] == 640 and cam["height"] == 480 and len(cam["K"]) == 3
    assert len(cam["T_world_cam"]) == 4 and cam["name"] == "ccd_left"
    assert meta["instances"] == {str(k): v for k, v in frame.instances.items()}


@pytest.mark.parametrize("missing", ["colour.png", "depth.png", "frame.json",
                                     "segmentation.png"])
def test_missing_file_is_named(frame_and_world, tmp_path, missing):
    frame, _ = frame_and_world
    write_frame(tmp_path, frame)
    (tmp_path / missing).unlink()
    with pytest.raises(FileFormatError, match=missing):
        read_frame(tmp_path)


def test_bad_fields_are_named(frame_and_world, tmp_path):
    frame, _ = frame_and_world
    write_frame(tmp_path, frame)
    meta = json.loads((tmp_path / "frame.json").read_text())
    del meta["cameras"]["tof"]
    (tmp_path / "frame.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match="cameras.tof"):
        read_frame(tmp_path)
    meta = json.loads(json.dumps(meta))
    meta["cameras"]["tof"] = {"K": [[1, 0], [0, 1]], "width": 176, "height": 144,
                              "T_world_cam": np.eye(4).tolist()}
    (tmp_path / "frame.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match=r"cameras\.tof\.K"):
        read_frame(tmp_path)


def test_wrong_image_size_is_reported(frame_and_world, tmp_path):
    import cv2

    frame, _ = frame_and_world
    write_frame(tmp_path, frame)
    cv2.imwrite(str(tmp_path / "colour.png"), frame.colour[:100])
    with pytest.raises(FileFormatError, match="colour.png.*640 x 480"):
        read_frame(tmp_path)
