"""The real RGB-D clip (shared/data/rgbd-clip-face): reader, units, and tracking the face."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pfmf.detector.candidates import iou_matrix
from pfmf.detector.config import preset, with_overrides
from pfmf.detector.track import Tracker
from pfmf.experiments.cli import main
from pfmf.experiments.commands.track import parse_box, target_model
from pfmf.experiments.rgbd_folder import RgbdFolder, decode_rotated_depth, encode_rotated_depth
from pfmf.scenes.conditions import CAST_COLOURS

from pfmf.errors import FileFormatError, InputError

CLIP = Path(__file__).resolve().parents[3] / "shared" / "data" / "rgbd-clip-face"
if not CLIP.is_dir():
    CLIP = Path("/work/shared/data/rgbd-clip-face")
pytestmark = pytest.mark.skipif(not CLIP.is_dir(), reason="the RGB-D clip is not present")


@pytest.fixture(scope="module")
def clip():
    folder = RgbdFolder(CLIP)
    return folder, [folder.frame(i) for i in range(len(folder))]


def test_rotated_depth_decoding_hand_values():
    # 1102 mm stored rotated left by 3 bits: (1102 << 3) | (1102 >> 13) = 8816
    v = np.array([[8816, 0, (5000 << 3) & 0xFFFF | (5000 >> 13)]], np.uint16)
    d = decode_rotated_depth(v)
    assert d[0, 0] == pytest.approx(1.102)
    assert np.isnan(d[0, 1])
    assert d[0, 2] == pytest.approx(5.0)
    mm = np.random.default_rng(0).integers(1, 0xFFFF, (50, 60))
    np.testing.assert_array_equal(
        np.rint(decode_rotated_depth(encode_rotated_depth(mm / 1000.0)) * 1000), mm)


def test_reader_frames_units_and_intrinsics(clip):
    folder, frames = clip
    assert folder.layout == "clip" and len(folder) == 11
    assert folder.names == [str(i) for i in range(11)]  # numeric order: 10 after 9
    assert folder.init_box_xywh == (288.0, 88.0, 105.0, 111.0)
    np.testing.assert_allclose(folder.K, [[525.816, 0, 320], [0, 525.816, 240], [0, 0, 1]])
    for f in frames:
        assert f.colour.shape == (480, 640, 3) and f.colour.dtype == np.uint8
        assert f.depth.shape == (480, 640) and f.depth.dtype == np.float32
        valid = np.isfinite(f.depth)
        assert 0.15 < valid.mean() < 0.5  # "about a quarter of the pixels have a reading"
        assert (f.depth[valid] > 0.3).all() and (f.depth[valid] < 10.5).all()
    x, y, w, h = (int(v) for v in folder.init_box_xywh)
    assert np.nanmedian(frames[0].depth[y:y + h, x:x + w]) == pytest.approx(1.1, abs=0.05)


def test_reader_refuses_bad_folders(tmp_path):
    with pytest.raises(FileFormatError, match="not a directory"):
        RgbdFolder(tmp_path / "missing")
    with pytest.raises(FileFormatError, match="neither a clip folder"):
        RgbdFolder(tmp_path)
    (tmp_path / "rgb").mkdir()
    (tmp_path / "param.txt").write_text("525 525 320\n")
    with pytest.raises(FileFormatError, match="param.txt: expected 4 numbers"):
        RgbdFolder(tmp_path)


def darken(frame, seed):
    """The clip in the dark: colour scaled to 5 % plus sensor noise; depth untouched."""
    rng = np.random.default_rng(seed)
    c = frame.colour.astype(np.float64) * 0.05 + rng.normal(0.0, 2.0, frame.colour.shape)
    return SimpleNamespace(colour=np.clip(np.rint(c), 0, 255).astype(np.uint8),
                           depth=frame.depth, K=frame.K)


def track(frames, box, method, seed=0, *, learn_from=None, config=None):
    """Track ``frames`` with a model learned on ``learn_from`` (default the first frame);
    ``config`` in place of the method's preset when given."""
    model = target_model(frames[0] if learn_from is None else learn_from, box, name="face")
    tr = Tracker(model, box, config=config or preset(method), rng=np.random.default_rng(seed),
                 width=640, height=480)
    res = [tr.step(f) for f in frames]
    ious = [0.0 if r.box_xywh is None else float(iou_matrix([r.box_xywh], [box])[0, 0])
            for r in res]
    return res, np.array(ious)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tracker_keeps_the_face_in_its_own_light(clip, seed):
    folder, frames = clip
    box = tuple(int(v) for v in folder.init_box_xywh)
    res, ious = track(frames, box, "proposed", seed)
    assert (ious >= 0.5).all(), ious
    assert not any(r.lost for r in res)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tracker_keeps_the_face_in_the_dark(clip, seed):
    """The model is learned on the first frame in its own light, as a robot learns objects
    in a lit room, then tracks the darkened clip."""
    folder, frames = clip
    box = tuple(int(v) for v in folder.init_box_xywh)
    dark = [darken(f, 100 * seed + i) for i, f in enumerate(frames)]
    res, ious = track(dark, box, "proposed", seed, learn_from=frames[0])
    assert (ious >= 0.5).all(), ious
    # the model was learned in the light: in the dark the colour weight falls, depth stays
    assert np.mean([r.weights["colour"] for r in res]) < 0.5
    assert min(r.weights["depth"] for r in res) >= 0.8
    # colour-only may fail here; it must at least run on the same frames
    track(dark, box, "colour_only", seed, learn_from=frames[0])


def under_cast(frame, cast_rgb, seed):
    """The clip under a coloured light: each channel scaled by the cast (RGB, peak 1) plus a
    little sensor noise; depth untouched."""
    rng = np.random.default_rng(seed)
    c = (frame.colour.astype(np.float64) * np.asarray(cast_rgb)[::-1]
         + rng.normal(0.0, 1.0, frame.colour.shape))
    return SimpleNamespace(colour=np.clip(np.rint(c), 0, 255).astype(np.uint8),
                           depth=frame.depth, K=frame.K)


@pytest.mark.parametrize("cast", sorted(CAST_COLOURS))
def test_white_balance_keeps_colour_under_every_cast(clip, cast):
    """Real frames under each of the scenes' casts, the model learnt in the clip's own light:
    white balanced (the default), colour alone keeps the face and the proposed tracker keeps
    trusting colour; taken as they come, colour alone loses it at once."""
    folder, frames = clip
    box = tuple(int(v) for v in folder.init_box_xywh)
    cast_frames = [under_cast(f, CAST_COLOURS[cast], i) for i, f in enumerate(frames)]
    _, ious = track(cast_frames, box, "colour_only", learn_from=frames[0])
    assert (ious >= 0.5).all(), ious
    res, ious = track(cast_frames, box, "proposed", learn_from=frames[0])
    assert (ious >= 0.5).all() and np.mean([r.weights["colour"] for r in res]) > 0.5
    _, ious_raw = track(cast_frames, box, "colour_only", learn_from=frames[0],
                        config=with_overrides(preset("colour_only"),
                                              {"frame.white_balance": False}))
    assert ious_raw.mean() < 0.5, ious_raw


def test_track_command_json_on_the_clip(clip, capsys):
    assert main(["track", "--frames", str(CLIP), "--json", "--seed", "0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["frame"] for o in out] == [str(i) for i in range(11)]
    box = clip[0].init_box_xywh
    for o in out:
        assert set(o) >= {"frame", "box", "weights"}
        assert set(o["weights"]) == {"colour", "texture", "depth"}
        assert iou_matrix([o["box"]], [box])[0, 0] >= 0.5
        assert 0.5 < o["template_fit"] <= 1.0  # the face's own grey template, followed


def test_track_command_bad_input(capsys):
    assert main(["track", "--frames", str(CLIP), "--box", "1,2,3"]) == 2
    assert "X,Y,W,H" in capsys.readouterr().err
    assert main(["track", "--frames", str(CLIP), "--method", "magic"]) == 2
    assert "proposed" in capsys.readouterr().err
    with pytest.raises(InputError):
        parse_box("10,10,-5,5")
