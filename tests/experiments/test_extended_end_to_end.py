"""The extended method end to end (slow): pfmf learn --methods ...,extended renders its
training set, trains and stores the verifiers (resuming when run again); pfmf table1 shows
the three methods, counted again here from the records; the paper's detections are the same
with and without extended beside them; a database without the verifier is refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pfmf.detector.verifier import load_verifiers, verifiers_path
from pfmf.experiments.cli import main
from test_table1_protocol import brute_force

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("e2e_extended")]

OBJECTS = "coffee_mug,ball,tea_box"


@pytest.fixture(scope="module")
def learnt(tmp_path_factory):
    root = tmp_path_factory.mktemp("extended")
    assert main(["scenes", "--count", "1", "--out", str(root / "scenes"), "--objects", OBJECTS,
                 "--seed", "5", "--no-progress"]) == 0
    assert main(["learn", "--out", str(root / "db.npz"), "--seed", "0", "--objects", OBJECTS,
                 "--calibration-scenes", "2", "--methods", "colour_only,extended,"
                 "extended_no_grey", "--verifier-scenes", "2", "--workers", "2",
                 "--no-progress"]) == 0
    return root


def _records(path):
    return sorted(path.read_text().splitlines())


def test_learning_trains_and_stores_the_verifiers(learnt):
    db = learnt / "db.npz"
    vers = load_verifiers(db)
    assert sorted(vers) == ["extended", "extended_no_grey"]
    from pfmf.detector.database import load_database
    assert vers["extended"].classes == (*load_database(db), "background")
    assert set(vers["extended"].classes) == {*OBJECTS.split(","), "background"}
    assert "grey" not in vers["extended_no_grey"].cues
    frames = learnt / "db.verifier" / "frames"
    assert sorted(p.name for p in frames.iterdir() if p.is_dir()) == [
        "light_0", "light_1", "light_2"]
    from pfmf.experiments.extended.training import SAMPLES_VERSION, training_recipe
    samples = sorted((learnt / "db.verifier" / f"samples_v{SAMPLES_VERSION}").rglob("*.npz"))
    assert len(samples) == 6  # 2 scenes x 3 lights, one file each: a rerun resumes from them
    stamp = verifiers_path(db).read_bytes()
    from pfmf.experiments.extended.training import VerifierTraining, train_verifiers
    train_verifiers(db, ["extended"], learning_seed=0, training=VerifierTraining(scenes=2),
                    progress=False)
    assert verifiers_path(db).read_bytes() == stamp  # same samples, same seed: same arrays
    assert vers["extended"].recipe == training_recipe("extended", VerifierTraining(scenes=2), 0)


def test_table1_shows_three_methods_and_keeps_the_papers_detections(learnt):
    common = ["table1", "--scenes", str(learnt / "scenes"), "--db", str(learnt / "db.npz"),
              "--objects", OBJECTS, "--no-progress", "--workers", "2"]
    assert main([*common, "--out", str(learnt / "t3"), "--methods",
                 "colour_only,proposed,extended", "--ablations", "extended_no_grey"]) == 0
    assert main([*common, "--out", str(learnt / "t2")]) == 0
    _study(learnt)
    doc = json.loads((learnt / "t3" / "table1.json").read_text())
    assert all(set(per) == {"colour_only", "proposed", "extended"}
               for per in doc["conditions"].values())
    want = brute_force(learnt / "t3" / "detections.jsonl", learnt / "scenes")
    for c, per in doc["conditions"].items():
        for m, cell in per.items():
            assert [cell["true_detected"], cell["detected"], cell["true_regions"]] == want[c][m]
    paper = [r for r in _records(learnt / "t3" / "detections.jsonl")
             if json.loads(r)["method"] in ("colour_only", "proposed")]
    assert paper == _records(learnt / "t2" / "detections.jsonl")
    md = (learnt / "t3" / "table1.md").read_text()
    assert "extended (ours)" in md and "extended_no_grey" in md
    for line in _records(learnt / "t3" / "detections.jsonl"):
        for d in json.loads(line)["detections"]:
            assert 0.0 <= d["score"] <= 1.0 and np.isfinite(d["box"]).all()


def test_a_database_without_the_verifier_is_refused(learnt, tmp_path, capsys):
    import shutil
    shutil.copy(learnt / "db.npz", tmp_path / "plain.npz")
    rc = main(["table1", "--scenes", str(learnt / "scenes"), "--db", str(tmp_path / "plain.npz"),
               "--out", str(tmp_path / "t"), "--objects", OBJECTS, "--methods", "extended",
               "--no-progress"])
    assert rc != 0
    err = capsys.readouterr().err
    assert "holds no verifier extended" in err and "pfmf learn" in err
    rc = main(["learn", "--out", str(tmp_path / "x.npz"), "--methods", "extendd",
               "--no-progress"])
    assert rc != 0 and "extended" in capsys.readouterr().err


def test_detect_records_the_verifiers_evidence(learnt, tmp_path, capsys):
    import shutil
    import subprocess

    rrd = tmp_path / "extended.rrd"
    assert main(["detect", "--scene", str(learnt / "scenes" / "normal" / "000"), "--db",
                 str(learnt / "db.npz"), "--method", "extended", "--rrd", str(rrd),
                 "--json"]) == 0
    dets = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert all(d["object"] in OBJECTS.split(",") for d in dets)
    rerun = shutil.which("rerun")
    if rerun is None:
        pytest.skip("the rerun command-line tool is not on PATH")
    subprocess.run([rerun, "rrd", "verify", str(rrd)], check=True, capture_output=True)
    text = subprocess.run([rerun, "rrd", "print", "--verbose", str(rrd)], check=True,
                          capture_output=True, text=True).stdout
    for o in OBJECTS.split(","):  # each query's best verifier probability, beside its weights
        assert f"/plots/verifier/{o}/best" in text and f"/plots/weights/{o}/colour" in text


def _study(learnt):
    """studies/extended_verifier.py on the run: its confusion and false-detection kinds."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, str(root / "studies" / "extended_verifier.py"), "--scenes",
         str(learnt / "scenes"), "--db", str(learnt / "db.npz"), "--run", str(learnt / "t3"),
         "--out", str(learnt / "study")], capture_output=True, text=True, timeout=600,
        env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert out.returncode == 0, out.stderr[-3000:]
    doc = json.loads((learnt / "study" / "verifier_study.json").read_text())
    assert set(doc["conditions"]) == {"normal", "different_colour", "dark"}
    for cell in doc["conditions"].values():
        n = np.asarray(cell["confusion"])
        assert n.shape == (4, 4) and n.sum() == cell["true_boxes"]
        assert cell["verifier_accuracy"] == pytest.approx(np.trace(n) / max(n.sum(), 1),
                                                          abs=1e-4)


def test_search_runs_the_extended_detector(learnt, tmp_path):
    """pfmf search's detector by name: extended is the paper's query then the verifier, as
    in Table 1; without the verifier it is refused."""
    import shutil

    from pfmf.detector.calibration import calibrated, load_calibrations, room_banks
    from pfmf.detector.config import preset
    from pfmf.detector.database import load_database
    from pfmf.detector.extended import detect_extended
    from pfmf.experiments.search.detectors import SearchDetector
    from pfmf.sim.io import read_frame

    from pfmf.errors import InputError

    db = learnt / "db.npz"
    frame = read_frame(learnt / "scenes" / "normal" / "000")
    got = SearchDetector("extended", db).detect(frame, "ball", np.random.default_rng(4))
    models, cals = load_database(db), load_calibrations(db)
    want, _ = detect_extended(frame, models["ball"], load_verifiers(db)["extended"],
                              config=calibrated(preset("extended"), "proposed", cals),
                              rng=np.random.default_rng(4), rivals=list(models.values()),
                              room=room_banks("proposed", cals).get("ball"))
    assert got == sorted([(tuple(float(v) for v in d.box_xywh), float(d.score)) for d in want],
                         key=lambda d: -d[1])
    shutil.copy(db, tmp_path / "plain.npz")
    with pytest.raises(InputError, match="pfmf learn"):
        SearchDetector("extended", tmp_path / "plain.npz")
