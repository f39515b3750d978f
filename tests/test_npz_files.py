"""Files that are not .npz archives of plain arrays: every .npz reader (``fileio.load_npz``)
names the file and says what it is not, never numpy's advice to load it with pickles."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from pfmf.detector.calibration import load_calibrations
from pfmf.detector.database import load_database
from pfmf.experiments.cli import main

from pfmf.errors import FileFormatError
from pfmf.fileio import NOT_NPZ, load_npz

#: what numpy says about a pickle; no message of ours may say it
NUMPY_ADVICE = ("allow_pickle", "pickle.load", "unsafely")


def _text(d: Path) -> Path:
    p = d / "notes.txt"
    p.write_text("shopping: tea, biscuits\n")
    return p


def _truncated_zip(d: Path) -> Path:
    good = d / "good.npz"
    np.savez(good, a=np.arange(100.0), b=np.ones((4, 4)))
    p = d / "truncated.npz"
    p.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    return p


def _pickle_npy(d: Path) -> Path:
    p = d / "objects.npy"  # a real .npy whose data is a pickle (numpy's object arrays)
    np.save(p, np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    return p


def _object_member(d: Path) -> Path:
    p = d / "objects.npz"
    np.savez(p, names=np.array(["a"]), extra=np.array([{"a": 1}], dtype=object))
    return p


BAD = {"text": _text, "truncated zip": _truncated_zip, "pickled .npy": _pickle_npy,
       "object array member": _object_member}


def _is_ours(message: str, path: Path) -> None:
    assert str(path) in message and NOT_NPZ in message, message
    for advice in NUMPY_ADVICE:
        assert advice not in message, message


@pytest.mark.parametrize("kind", BAD)
def test_load_npz_refuses_what_is_not_an_npz_of_plain_arrays(tmp_path, kind):
    path = BAD[kind](tmp_path)
    with pytest.raises(FileFormatError) as e:
        load_npz(path)
    _is_ours(str(e.value), path)


def test_load_npz_reads_an_npz_and_names_a_missing_file(tmp_path):
    np.savez_compressed(tmp_path / "ok.npz", a=np.arange(3), t=np.array(["x", "yz"]))
    with load_npz(tmp_path / "ok.npz") as data:
        assert sorted(data.files) == ["a", "t"]
        np.testing.assert_array_equal(data["a"], [0, 1, 2])
        assert data["t"].tolist() == ["x", "yz"]
    with pytest.raises(FileFormatError, match="no.npz: file not found"):
        load_npz(tmp_path / "no.npz")


@pytest.mark.parametrize("kind", BAD)
@pytest.mark.parametrize("reader", [load_database, load_calibrations])
def test_database_readers_use_it(tmp_path, kind, reader):
    path = BAD[kind](tmp_path)
    with pytest.raises(FileFormatError) as e:
        reader(path)
    _is_ours(str(e.value), path)


@pytest.mark.parametrize("kind", BAD)
def test_frame_point_file_uses_it(tmp_path, scene, kind):
    from pfmf.sim.io import read_frame

    shutil.copytree(scene, tmp_path / "frame")
    points = tmp_path / "frame" / "points.npz"
    points.write_bytes(BAD[kind](tmp_path).read_bytes())
    with pytest.raises(FileFormatError) as e:
        read_frame(tmp_path / "frame")
    _is_ours(str(e.value), points)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A frame directory of the calibration room, for ``pfmf detect --scene``."""
    from pfmf.scenes.calibration_room import calibration_room, calibration_viewpoints
    from pfmf.sim.io import write_frame
    from pfmf.sim.rig import RigConfig, SensorRig
    from pfmf.sim.world import build_world

    out = tmp_path_factory.mktemp("scene")
    world = build_world(calibration_room(), rig=RigConfig(noise=False),
                        T_world_rig=calibration_viewpoints()[0][1])
    with SensorRig(world) as rig:
        write_frame(out, rig.capture(np.random.default_rng(0)), world)
    return out


@pytest.mark.parametrize("kind", BAD)
def test_pfmf_detect_names_the_file_and_what_it_is_not(tmp_path, scene, capsys, kind):
    db = BAD[kind](tmp_path)
    code = main(["detect", "--scene", str(scene), "--db", str(db)])
    err = capsys.readouterr().err
    assert code == 2, err
    _is_ours(err, db)
