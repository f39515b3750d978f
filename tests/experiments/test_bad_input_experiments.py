"""Bad input to table1 / sweep / demo / bench: one clear error (exit 2) naming what is
wrong and what is valid, and nothing already written lost."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pfmf.experiments.cli import main
from pfmf.experiments.table1 import protocol as T
from test_table1_protocol import OBJECTS, fake_runner, make_scene_set

from pfmf.errors import FileFormatError, InputError


def _err(capsys, argv) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    return err


@pytest.fixture()
def scene_set(tmp_path):
    return make_scene_set(tmp_path / "scenes", n=1)


def test_table1_missing_scene_set(tmp_path, capsys):
    err = _err(capsys, ["table1", "--scenes", str(tmp_path / "none"), "--db", "x.npz",
                        "--out", str(tmp_path / "o")])
    assert "scene set directory not found" in err and "pfmf scenes" in err


def test_table1_missing_and_truncated_database(tmp_path, scene_set, capsys):
    err = _err(capsys, ["table1", "--scenes", str(scene_set), "--db", str(tmp_path / "no.npz"),
                        "--out", str(tmp_path / "o")])
    assert "no.npz" in err and "pfmf learn" in err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    err = _err(capsys, ["table1", "--scenes", str(scene_set), "--db", str(bad),
                        "--out", str(tmp_path / "o")])
    assert "bad.npz" in err


@pytest.mark.parametrize("flag,value,valid", [
    ("--methods", "best", "colour_only, extended, proposed"),
    ("--ablations", "no_colour", "depth_only"),
    ("--executor", "dask", "local"),
])
def test_table1_unknown_names(tmp_path, scene_set, capsys, flag, value, valid):
    argv = ["table1", "--scenes", str(scene_set), "--db", "x.npz", "--out", str(tmp_path / "o"),
            flag, value]
    if flag == "--executor":  # argparse choice
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2 and valid in capsys.readouterr().err
        return
    assert valid in _err(capsys, argv)


def test_table1_zero_workers_and_unwritable_out(tmp_path, scene_set, capsys):
    db = tmp_path / "db.npz"
    db.write_bytes(b"x")
    run = T.Table1Run(scenes_dir=str(scene_set), out_dir=str(tmp_path / "o"), db_path=str(db),
                      workers=0, progress=False)
    with pytest.raises(InputError, match="--workers must be at least 1"):
        T.run_table1(run, runner=fake_runner, db_objects=OBJECTS)
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    run = T.Table1Run(scenes_dir=str(scene_set), out_dir=str(blocker / "o"), db_path=str(db),
                      progress=False)
    with pytest.raises(InputError, match="cannot be written"):
        T.run_table1(run, runner=fake_runner, db_objects=OBJECTS)


def test_malformed_gt_names_file_and_field(tmp_path, scene_set):
    db = tmp_path / "db.npz"
    db.write_bytes(b"x")
    gt = scene_set / "dark" / "000" / "gt.json"
    run = T.Table1Run(scenes_dir=str(scene_set), out_dir=str(tmp_path / "o"), db_path=str(db),
                      progress=False)
    T.run_table1(run, runner=fake_runner, db_objects=OBJECTS)
    gt.write_text(json.dumps({"objects": [{"name": "mug"}]}))
    with pytest.raises(FileFormatError, match=r"gt.json \(field 'objects\[0\]'\)"):
        T.run_table1(run, runner=fake_runner, db_objects=OBJECTS)
    # the lines already written survive and are reused by the next run
    lines = (tmp_path / "o" / "detections.jsonl").read_text().splitlines()
    assert len(lines) == 3 * 3 * 2
    gt.write_text("{ not json")
    with pytest.raises(FileFormatError, match="not valid JSON"):
        T.run_table1(run, runner=fake_runner, db_objects=OBJECTS)
    assert (tmp_path / "o" / "detections.jsonl").read_text().splitlines() == lines


@pytest.mark.parametrize("argv,needle", [
    (["--object", "cat", "--frames", "10"], "valid objects"),
    (["--object", "ball", "--frames", "1"], "--frames must be an integer >= 2"),
    (["--object", "ball", "--frames", "10", "--trackers", "proposed,siamrpn"], "camshift"),
    (["--object", "ball", "--frames", "10", "--levels", "1,7"], "--levels must be"),
    (["--object", "ball", "--frames", "10", "--hold", "9"], "--hold must be an integer from 0"),
    (["--object", "ball", "--frames", "10", "--hold", "-1"], "frames - 2 = 8"),
])
def test_sweep_bad_input(tmp_path, capsys, argv, needle):
    db = tmp_path / "db.npz"
    db.write_bytes(b"x")
    full = ["sweep", *argv, "--out", str(tmp_path / "o"), "--db", str(db), "--no-progress"]
    assert needle in _err(capsys, full)


def test_sweep_levels_not_numbers(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--object", "ball", "--out", str(tmp_path), "--levels", "bright"])
    assert exc.value.code == 2 and "comma-separated numbers" in capsys.readouterr().err


def test_demo_and_bench_counts(tmp_path, capsys):
    assert "must be >= 1" in _err(capsys, ["demo", "--out", str(tmp_path / "d"),
                                           "--scenes-per-condition", "0"])
    assert "valid objects" in _err(capsys, ["demo", "--out", str(tmp_path / "d"),
                                            "--objects", "ball,unicorn"])
    assert "--repeats must be >= 1" in _err(capsys, ["bench", "--out",
                                                     str(tmp_path / "b.json"), "--repeats", "0"])
    assert not Path(tmp_path / "b.json").exists()


def test_calibration_bad_input(tmp_path, capsys):
    db = tmp_path / "db.npz"
    assert "database not found" in _err(capsys, ["calibrate", "--db", str(db)])
    db.write_bytes(b"PK\x03\x04 truncated")
    err = _err(capsys, ["calibrate", "--db", str(db)])
    assert "db.npz" in err and not (tmp_path / "db.calibration").exists()
    err = _err(capsys, ["calibrate", "--db", str(db), "--methods", "proposed,unicorn"])
    assert "unicorn" in err and "no_parts" in err
    assert "--scenes must be >= 1" in _err(capsys, ["calibrate", "--db", str(db), "--scenes",
                                                    "0"])
    assert "--quantile" in _err(capsys, ["calibrate", "--db", str(db), "--quantile", "1.5"])
    err = _err(capsys, ["calibrate", "--db", str(db), "--room-lights", "dark,dusk"])
    assert "unknown condition 'dusk'" in err and "different_colour" in err
    err = _err(capsys, ["learn", "--out", str(tmp_path / "l.npz"), "--room-lights", "dusk"])
    assert "unknown condition 'dusk'" in err and not (tmp_path / "l.npz").exists()
    assert "--calibration-scenes must be >= 0" in _err(
        capsys, ["learn", "--out", str(tmp_path / "n.npz"), "--calibration-scenes", "-1"])
    assert "calibration_scenes >= 0" in _err(capsys, ["demo", "--out", str(tmp_path / "d"),
                                                      "--calibration-scenes", "-2"])
    assert not (tmp_path / "n.npz").exists() and not (tmp_path / "d" / "db.npz").exists()


def test_a_kept_calibration_set_larger_than_asked_is_refused(tmp_path):
    from pfmf.experiments.calibration.thresholds import prepare_calibration, work_dir_for
    from pfmf.scenes.synthesis import COMPLETE_MARKER

    db = tmp_path / "db.npz"
    for i in range(3):
        d = work_dir_for(db) / "scenes" / "normal" / f"{i:03d}"
        d.mkdir(parents=True)
        (d / COMPLETE_MARKER).write_text(f"{i}\n")
    with pytest.raises(InputError, match="holds 3 calibration scenes, more than the 2"):
        prepare_calibration(db, methods=["proposed"], count=2, learning_seed=0,
                            progress=False)


def test_a_bad_calibration_quantile_is_refused_before_any_render(tmp_path):
    from pfmf.experiments.calibration.thresholds import prepare_calibration, work_dir_for

    db = tmp_path / "db.npz"
    with pytest.raises(InputError, match=r"quantile must be in \(0, 1\], got 0"):
        prepare_calibration(db, methods=["proposed"], count=2, learning_seed=0, quantile=0.0,
                            progress=False)
    assert not work_dir_for(db).exists()


def test_a_bad_room_light_is_refused_before_any_render(tmp_path, capsys):
    from pfmf.experiments.calibration.thresholds import prepare_calibration, work_dir_for

    db = tmp_path / "db.npz"
    with pytest.raises(InputError, match="unknown condition 'dusk'.*different_colour"):
        prepare_calibration(db, methods=["proposed"], count=2, learning_seed=0,
                            room_lights=["dark", "dusk"], progress=False)
    assert not work_dir_for(db).exists()


def test_a_calibration_run_of_another_database_copy_starts_over(tmp_path, capsys):
    import json

    from pfmf.experiments.calibration.thresholds import _drop_stale_run

    from pfmf.fileio import file_digest

    db = tmp_path / "models.npz"
    db.write_bytes(b"models")
    run = tmp_path / "room_check"
    run.mkdir()
    (run / "detections.jsonl").write_text("{}\n")
    (run / "run.json").write_text(json.dumps({"seed": 1, "database_sha256": file_digest(db)}))
    _drop_stale_run(run, db)  # the same copy: kept, to resume
    assert (run / "detections.jsonl").is_file() and (run / "run.json").is_file()
    db.write_bytes(b"models with other room banks")
    _drop_stale_run(run, db)
    assert not (run / "detections.jsonl").exists() and not (run / "run.json").exists()
    assert "starting it over" in capsys.readouterr().err
