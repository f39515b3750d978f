"""What detection refuses (unknown objects, bad configurations, frames without depth or
of the wrong size) and the ``pfmf detect`` command on a scene and a database written to
disk, with the synthetic frames of ``test_detect``."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from pfmf.detector import detect as dt
from pfmf.detector import frame_input
from pfmf.detector.config import DetectorConfig, preset, with_overrides
from test_detect import H, K, W, iou, make_frame
from test_detect import models as models  # noqa: F401  (module fixture)

from pfmf.errors import InputError, UnknownNameError


# --- bad input --------------------------------------------------------------------------------
def test_unknown_object_lists_those_in_the_database(models):
    with pytest.raises(UnknownNameError, match="checks, stripes"):
        dt.select_models(models, ["teapot"])


def test_zero_particles_is_refused():
    with pytest.raises(InputError, match="n_particles"):
        with_overrides(DetectorConfig(), {"particles.n_particles": 0})
    with pytest.raises(UnknownNameError, match="proposed"):
        preset("best")


def test_frame_without_depth_is_refused(models):
    fr, _, _ = make_frame(np.random.default_rng(9), [])
    no_depth = SimpleNamespace(colour=fr.colour, depth=None, K=K)
    with pytest.raises(InputError, match="no depth"):
        dt.detect(no_depth, models["stripes"], config=preset("proposed"),
                  rng=np.random.default_rng(0))
    all_nan = SimpleNamespace(colour=fr.colour, depth=np.full((H, W), np.nan, np.float32), K=K)
    with pytest.raises(InputError, match="no valid depth"):
        dt.detect(all_nan, models["stripes"], config=preset("proposed"),
                  rng=np.random.default_rng(0))


def test_frame_of_another_size_than_its_intrinsics_is_refused(models):
    fr, _, _ = make_frame(np.random.default_rng(10), [])
    small = SimpleNamespace(colour=np.ascontiguousarray(fr.colour[:144, :176]),
                            depth=np.ascontiguousarray(fr.depth[:144, :176]), K=K)
    with pytest.raises(InputError, match="176 x 144 does not match its intrinsics"):
        dt.detect(small, models["stripes"], config=preset("proposed"),
                  rng=np.random.default_rng(0))
    mismatched = SimpleNamespace(colour=fr.colour, depth=fr.depth[:, :320], K=K)
    with pytest.raises(InputError, match="frame.depth must be"):
        frame_input.check_frame(mismatched)


# --- pfmf detect ------------------------------------------------------------------------------
def _write_scene(directory, fr):
    from pfmf.sim.frame import CameraInfo, Frame
    from pfmf.sim.io import write_frame

    K_tof = np.array([[220.0, 0, 87.5], [0, 220.0, 71.5], [0, 0, 1]])
    cams = {"ccd_left": CameraInfo("ccd_left", K, W, H, np.eye(4)),
            "ccd_right": CameraInfo("ccd_right", K, W, H, np.eye(4)),
            "tof": CameraInfo("tof", K_tof, 176, 144, np.eye(4))}
    tof = cv2.resize(np.nan_to_num(fr.depth), (176, 144), interpolation=cv2.INTER_NEAREST)
    frame = Frame(colour=fr.colour, colour_right=fr.colour, depth=fr.depth, tof_depth=tof,
                  K=K, cameras=cams, segmentation=np.zeros((H, W), np.int32),
                  points_tof=np.zeros((0, 3), np.float32),
                  points_colour=np.zeros((0, 3), np.uint8),
                  points_source=np.zeros(0, np.int8))
    write_frame(directory, frame)


def test_detect_command_json(models, tmp_path, capsys):
    import json

    from pfmf.detector.database import save_database
    from pfmf.experiments.cli import main

    fr, boxes, _ = make_frame(np.random.default_rng(11), [("stripes", 170, 300, 1.0),
                                                          ("checks", 460, 180, 1.3)])
    _write_scene(tmp_path / "scene", fr)
    save_database(tmp_path / "db.npz", models)
    argv = ["detect", "--scene", str(tmp_path / "scene"), "--db", str(tmp_path / "db.npz")]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for name, box in boxes:
        assert any(o["object"] == name and iou(o["box"], box) >= 0.5 for o in out), out
    assert all(set(o) == {"object", "box", "score"} and len(o["box"]) == 4 for o in out)
    assert main(argv + ["--json", "--object", "checks", "--method", "colour"]) == 0
    assert {o["object"] for o in json.loads(capsys.readouterr().out)} <= {"checks"}
    assert main(argv + ["--object", "teapot"]) == 2
    assert "checks, stripes" in capsys.readouterr().err
