"""End to end (slow): pfmf scenes + learn + table1 on a tiny set, kill-and-resume, worker
counts; pfmf sweep on a short sequence; metrics recomputed here from the files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pfmf.experiments.cli import main
from test_table1_protocol import brute_force

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("e2e_experiments")]

OBJECTS = "coffee_mug,ball,tea_box"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    assert main(["scenes", "--count", "1", "--out", str(root / "scenes"), "--objects", OBJECTS,
                 "--seed", "3", "--no-progress"]) == 0
    assert main(["learn", "--out", str(root / "db.npz"), "--seed", "0", "--objects", OBJECTS,
                 "--calibration-scenes", "2", "--workers", "2", "--no-progress"]) == 0
    return root


def _table1(root: Path, out: str, *extra: str) -> dict:
    argv = ["table1", "--scenes", str(root / "scenes"), "--db", str(root / "db.npz"),
            "--out", str(root / out), "--objects", OBJECTS, "--no-progress", *extra]
    assert main(argv) == 0
    return json.loads((root / out / "table1.json").read_text())


def test_table1_formats_and_independent_recount(tiny):
    doc = _table1(tiny, "t1", "--workers", "2")
    out = tiny / "t1"
    assert set(doc) >= {"conditions", "match_rule", "scenes", "seed"}
    assert set(doc["conditions"]) == {"normal", "different_colour", "dark"}
    lines = (out / "detections.jsonl").read_text().splitlines()
    assert len(lines) == 3 * 3 * 2
    for line in lines:
        rec = json.loads(line)
        assert set(rec) >= {"condition", "scene", "method", "object", "detections"}
        for d in rec["detections"]:
            assert len(d["box"]) == 4 and 0 <= d["score"] <= 1
    want = brute_force(out / "detections.jsonl", tiny / "scenes")
    for c, per in doc["conditions"].items():
        for m, cell in per.items():
            assert [cell["true_detected"], cell["detected"], cell["true_regions"]] == want[c][m]
            for k in ("recall", "precision", "f_measure"):
                assert 0.0 <= cell[k] <= 1.0 and not math.isnan(cell[k])
    for f in ("table1.md", "pr_normal.png", "pr_dark.png", "pr_different_colour.png"):
        assert (out / f).stat().st_size > 0


def test_learning_calibrates_and_table1_keeps_to_the_thresholds(tiny):
    import numpy as np
    from pfmf.detector.calibration import load_calibrations
    from pfmf.experiments.calibration.thresholds import calibration_seed, prepare_calibration

    cals = load_calibrations(tiny / "db.npz")
    assert set(cals) == {"proposed", "colour_only"}
    # the thresholds recomputed here from the calibration run's own records and gt.json
    work = tiny / "db.calibration"
    present = {}
    for gt in (work / "scenes" / "normal").glob("*/gt.json"):
        doc = json.loads(gt.read_text())
        assert doc["seed"] == calibration_seed(0) and doc["condition"] == "normal"
        present[gt.parent.name] = {o["name"] for o in doc["objects"]}
    assert len(present) == 2
    nulls: dict = {}
    # the thresholds come from the run with the room check in place
    for line in (work / "room_check" / "detections.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["object"] not in present[r["scene"]]:
            best = max([d["score"] for d in r["detections"]], default=0.0)
            nulls.setdefault((r["method"], r["object"]), []).append(best)
    for m, cal in cals.items():
        assert cal.scenes == 2 and set(cal.thresholds) == set(OBJECTS.split(","))
        for o, t in cal.thresholds.items():
            v = nulls.get((m, o), [])
            assert t == pytest.approx(max(0.5, float(np.quantile(v, 0.9)) if v else 0.5))
    _check_room_banks(work, cals)
    doc = _table1(tiny, "t1_cal", "--workers", "2", "--rrd", str(tiny / "t1_cal.rrd"))
    from test_recording import read_back, rrd_verify

    rrd_verify(tiny / "t1_cal.rrd")  # the examples: each condition's first scene, proposed
    rows = read_back(tiny / "t1_cal.rrd")
    assert sorted(r["frame"] for r in rows["/world/rig/ccd_left/prepared"]) == [0, 1, 2]
    assert doc["calibration"]["proposed"]["thresholds"] == pytest.approx(
        cals["proposed"].thresholds)
    for line in (tiny / "t1_cal" / "detections.jsonl").read_text().splitlines():
        r = json.loads(line)
        for d in r["detections"]:
            assert d["score"] >= cals[r["method"]].thresholds[r["object"]]
    md = (tiny / "t1_cal" / "table1.md").read_text()
    assert "calibration step of the learning phase" in md
    assert ", ".join(f"{m} {sum(len(b) for b in c.room.values())}" for m, c in sorted(
        cals.items())) in md  # the room banks' windows per method
    assert "rendered in normal, dark and different_colour light" in md
    for m, cal in cals.items():  # the windows per light, recounted from the banks' sources
        by_light = doc["calibration"][m]["room_windows_by_light"]
        assert sum(by_light.values()) == sum(len(b) for b in cal.room.values())
        assert by_light == {c: sum(s.startswith(c + "/") for b in cal.room.values()
                                   for s in b.sources.tolist()) for c in by_light}
    # calibrating again resumes the kept run and writes the same database
    before = (tiny / "db.npz").read_bytes()
    prepare_calibration(tiny / "db.npz", methods=["proposed", "colour_only"], count=2,
                        learning_seed=0, workers=1, progress=False)
    assert (tiny / "db.npz").read_bytes() == before


def _iou(a, b):
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    return ix * iy / (a[2] * a[3] + b[2] * b[3] - ix * iy)


def _check_room_banks(work, cals):
    """The banks hold one window per detection of the candidates runs (every score down to
    0.3, in every light) on a scene without the object, off every true box; the
    room-check run leaves each scene's own windows out (re-run here: the same records),
    and without that its own windows remove those detections."""
    from pfmf.experiments.calibration.thresholds import DEFAULT_ROOM_LIGHTS
    from pfmf.experiments.table1.protocol import SceneTask, run_scene_task
    from pfmf.experiments.table1.scenes import list_scenes

    truth = {}
    for gt in (work / "scenes" / "normal").glob("*/gt.json"):
        truth[gt.parent.name] = [(o["name"], o["box"]) for o in json.loads(gt.read_text())[
            "objects"]]
    rooms: dict = {}  # (method, object, scene) -> the boxes of its room windows
    for line in (work / "candidates" / "detections.jsonl").read_text().splitlines():
        r = json.loads(line)
        assert all(d["score"] >= 0.3 for d in r["detections"])
        if r["object"] in {n for n, _ in truth[r["scene"]]}:
            continue
        for d in r["detections"]:
            if all(_iou(d["box"], b) < 0.1 for _, b in truth[r["scene"]]):
                rooms.setdefault((r["method"], r["object"], r["scene"]), []).append(d["box"])
    assert rooms, "no room window in the calibration scenes"
    want = _banks_recounted(work, ("normal", *DEFAULT_ROOM_LIGHTS))
    for m, cal in cals.items():
        assert cal.room_min_score == 0.3
        got = {o: sorted(b.sources.tolist()) for o, b in cal.room.items()}
        assert got == {o: v for (mm, o), v in want.items() if mm == m}
    staged = work / "models_room.npz"
    kept, checked = {}, set()
    for line in (work / "room_check" / "detections.jsonl").read_text().splitlines():
        r = json.loads(line)
        kept[(r["scene"], r["method"], r["object"])] = r
    for ref in list_scenes(work / "scenes"):
        queries = tuple((k[1], k[2], r["seed"]) for k, r in kept.items() if k[0] == ref.scene)
        task = SceneTask(ref, str(staged), queries)
        assert run_scene_task(task, leave_own_room_out=True) == [
            kept[(ref.scene, m, o)] for m, o, _ in queries]
        # without the leave-out, a scene's own room windows remove the detections at them
        # (every candidate kept down to 0.3 again, as when the windows were collected)
        for r in run_scene_task(task, min_score=0.3):
            mine = rooms.get((r["method"], r["object"], ref.scene), [])
            assert not any(d["box"] in mine for d in r["detections"])
            checked.add((r["method"], r["object"], ref.scene))
    assert rooms and checked >= set(rooms)  # every scene's room windows were re-run


def test_room_check_replay_runs_a_full_list_again_whole(tiny, monkeypatch):
    """The replayed room check (``calibration.room_banks.run_replay_task``) runs a query again whole
    only when its first-run list was full and lost a detection to the check; otherwise it
    keeps the listed detections the check leaves, at or above the floor."""
    import numpy as np
    from pfmf.detector.calibration import load_calibrations, room_banks
    from pfmf.detector.config import preset
    from pfmf.experiments.calibration import room_banks as banks_module
    from pfmf.experiments.calibration.room_banks import ReplayTask, run_replay_task
    from pfmf.experiments.table1.scenes import list_scenes

    work = tiny / "db.calibration"
    staged = str(work / "models_room.npz")
    ref = list_scenes(work / "scenes")[0]
    cals = load_calibrations(staged)
    base = next(r for r in map(json.loads, (work / "candidates" / "detections.jsonl")
                               .read_text().splitlines())
                if r["scene"] == ref.scene and r["object"] in room_banks(r["method"], cals))
    k = preset(base["method"]).candidates.max_detections

    def listed(scores):
        return dict(base, detections=[{"box": [10.0 * i, 0.0, 20.0, 20.0], "score": s,
                                       "centre": [10.0 * i + 10, 10.0]}
                                      for i, s in enumerate(scores)])

    full, low, room_left = listed([0.9] * k), listed([0.9] * (k - 1) + [0.4]), listed([0.9])
    beaten = {"all": True}
    monkeypatch.setattr(banks_module, "room_verdicts", lambda *a, **kw: (
        np.full(len(a[4]), beaten["all"]), np.zeros(len(a[4]))))
    again = []
    monkeypatch.setattr(banks_module, "run_scene_task", lambda task, **kw: (
        again.append((task.queries, kw)) or [{"again": True}]))
    out = run_replay_task(ReplayTask(ref, staged, (full, low, room_left)))
    assert again == [(((base["method"], base["object"], base["seed"]),),
                      {"leave_own_room_out": True})]
    assert out[0] == {"again": True}
    assert out[1]["detections"] == [] and out[2]["detections"] == []  # all beaten
    beaten["all"] = False
    again.clear()
    out = run_replay_task(ReplayTask(ref, staged, (full, low)))
    assert not again
    assert out[0]["detections"] == [{"box": d["box"], "score": d["score"]}
                                    for d in full["detections"]]
    assert [d["score"] for d in out[1]["detections"]] == [0.9] * (k - 1)  # 0.4: below


def _banks_recounted(work, lights):
    """(method, object) -> sorted sources of the room windows the candidates runs of the
    calibration folder ``work`` give under ``lights`` (normal first), from their records and
    the scenes' gt.json."""
    want: dict = {}
    for light in lights:
        run, scenes = (("candidates", "scenes") if light == "normal"
                       else ("room_candidates", "room_scenes"))
        for line in (work / run / "detections.jsonl").read_text().splitlines():
            r = json.loads(line)
            if r["condition"] != light:
                continue
            gt = json.loads((work / scenes / light / r["scene"] / "gt.json").read_text())
            if r["object"] in {o["name"] for o in gt["objects"]}:
                continue
            for d in r["detections"]:
                if all(_iou(d["box"], o["box"]) < 0.1 for o in gt["objects"]):
                    want.setdefault((r["method"], r["object"]), []).append(
                        f"{light}/{r['scene']}")
    return {k: sorted(v) for k, v in want.items()}


def test_room_banks_take_the_calibration_scenes_in_other_lights(tiny):
    """By default the calibration scenes are rendered under the cast and in the dark as
    well, and their candidates' room windows join the banks (recounted here from the
    candidates runs); with --room-lights none the banks are of normal light only, the
    normal light's calibration run resumed as it was."""
    import shutil

    from pfmf.detector.calibration import load_calibrations
    from pfmf.experiments.calibration.thresholds import DEFAULT_ROOM_LIGHTS

    work = tiny / "db.calibration"
    assert sorted(p.name for p in (work / "room_scenes").iterdir() if p.is_dir()) == sorted(
        DEFAULT_ROOM_LIGHTS)
    want = _banks_recounted(work, ("normal", *DEFAULT_ROOM_LIGHTS))
    assert {v.split("/")[0] for vs in want.values() for v in vs} == {
        "normal", *DEFAULT_ROOM_LIGHTS}
    for m, cal in load_calibrations(tiny / "db.npz").items():
        got = {o: sorted(b.sources.tolist()) for o, b in cal.room.items()}
        assert got == {o: v for (mm, o), v in want.items() if mm == m}
    db = tiny / "db_normal_bank.npz"
    shutil.copy(tiny / "db.npz", db)
    shutil.copytree(work, tiny / "db_normal_bank.calibration")
    copy = tiny / "db_normal_bank.calibration"
    before = (copy / "candidates" / "detections.jsonl").read_bytes()
    assert main(["calibrate", "--db", str(db), "--scenes", "2", "--seed", "0",
                 "--room-lights", "none", "--no-progress"]) == 0
    assert (copy / "candidates" / "detections.jsonl").read_bytes() == before
    want = _banks_recounted(copy, ("normal",))
    for m, cal in load_calibrations(db).items():
        got = {o: sorted(b.sources.tolist()) for o, b in cal.room.items()}
        assert got == {o: v for (mm, o), v in want.items() if mm == m}


def test_table1_learning_itself_finishes_a_calibration_cut_short(tiny):
    """Without --db, a database left in OUT by a run killed after learning but before its
    calibration is kept, and the calibration is done before the table."""
    from pfmf.detector.calibration import load_calibrations
    from pfmf.detector.database import load_database, save_database

    out = tiny / "t1_learnt"
    out.mkdir()
    save_database(out / "db.npz", load_database(tiny / "db.npz"))  # models, no calibration
    assert load_calibrations(out / "db.npz") == {}
    assert main(["table1", "--scenes", str(tiny / "scenes"), "--out", str(out), "--objects",
                 OBJECTS, "--calibration-scenes", "1", "--no-progress"]) == 0
    cals = load_calibrations(out / "db.npz")
    assert {m: c.scenes for m, c in cals.items()} == {"proposed": 1, "colour_only": 1}
    doc = json.loads((out / "table1.json").read_text())
    assert set(doc["calibration"]) == {"proposed", "colour_only"}


def test_table1_same_for_one_worker_and_after_a_kill(tiny):
    full = _table1(tiny, "t1_one", "--workers", "1")
    # an interrupted run: keep 7 complete lines and half of the 8th
    src = (tiny / "t1_one" / "detections.jsonl").read_bytes().splitlines(keepends=True)
    cut = tiny / "t1_cut"
    cut.mkdir()
    (cut / "detections.jsonl").write_bytes(b"".join(src[:7]) + src[7][: len(src[7]) // 2])
    (cut / "run.json").write_bytes((tiny / "t1_one" / "run.json").read_bytes())
    resumed = _table1(tiny, "t1_cut", "--workers", "2")
    assert resumed == full
    assert (tiny / "t1_cut" / "table1.json").read_bytes() == \
        (tiny / "t1_one" / "table1.json").read_bytes()
    two = tiny / "t1" / "table1.json"
    if two.is_file():
        assert two.read_bytes() == (tiny / "t1_one" / "table1.json").read_bytes()


def test_sweep_short_sequence(tiny):
    out = tiny / "sweep"
    assert main(["sweep", "--object", "coffee_mug", "--frames", "12", "--db",
                 str(tiny / "db.npz"), "--out", str(out), "--no-progress",
                 "--rrd", str(out / "s.rrd")]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    assert len(doc["frames"]) == 12
    lv = [r["light_level"] for r in doc["frames"]]
    assert lv[0] == pytest.approx(1.0) and lv[-1] < 0.1 and lv == sorted(lv, reverse=True)
    from pfmf.experiments import metrics

    for r in doc["frames"]:
        assert r["iou"] == pytest.approx(metrics.iou(r["box"], r["gt_box"]))
        assert set(r["weights"]) == {"colour", "texture", "depth"}
    ious = [r["iou"] for r in doc["frames"]][1:]
    s = doc["summary"]["trackers"]
    assert s["proposed"]["all"]["success_rate"] == pytest.approx(
        sum(v >= 0.5 for v in ious) / len(ious))
    assert {"colour_only", "camshift", "mil"} <= set(s)
    for f in ("sweep.png", "success.png", "sweep.md", "s.rrd"):
        assert (out / f).stat().st_size > 0
    from test_recording import read_back, rrd_verify

    rrd_verify(out / "s.rrd")  # the tracker's fixed template: logged once, at frame 0
    rows = read_back(out / "s.rrd")
    assert [r["frame"] for r in rows["/tracker/coffee_mug/template"]] == [0]
    fit = [r for r in rows["/plots/template_ncc/coffee_mug"] if "Scalars:scalars" in r]
    assert [r["frame"] for r in fit] == list(range(12))  # every frame kept, every step a fit
    assert all(-1.0 <= r["Scalars:scalars"][0] <= 1.0 for r in fit)
    assert fit[0]["Scalars:scalars"][0] > 0.8  # the template is cut from the first frame
    assert [r["template_fit"] for r in doc["frames"]] == pytest.approx(
        [r["Scalars:scalars"][0] for r in fit])  # sweep.json holds the same per frame


def test_table1_on_ray_matches_the_local_run(tiny):
    pytest.importorskip("ray")
    local = _table1(tiny, "t1_local2", "--workers", "2")
    on_ray = _table1(tiny, "t1_ray", "--executor", "ray", "--workers", "2")
    assert on_ray == local
    assert (tiny / "t1_ray" / "table1.json").read_bytes() == \
        (tiny / "t1_local2" / "table1.json").read_bytes()


def test_sweep_levels_and_resume(tiny):
    out = tiny / "levels"
    argv = ["sweep", "--object", "coffee_mug", "--levels", "1,0.1", "--frames", "2", "--db",
            str(tiny / "db.npz"), "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    doc = json.loads((out / "levels.json").read_text())
    assert [r["level"] for r in doc["levels"]] == [1.0, 0.1]
    for r in doc["levels"]:
        for m, c in r["counts"].items():
            assert m in ("proposed", "colour_only")
            assert c["true_regions"] <= 2 and 0 <= c["f_measure"] <= 1
    lines = (out / "levels.jsonl").read_text().splitlines()
    (out / "levels.jsonl").write_text(lines[0] + "\n" + lines[1][:10])  # killed mid-line
    assert main(argv) == 0
    assert json.loads((out / "levels.json").read_text()) == doc
    assert (out / "levels.png").stat().st_size > 5000
    # the database's calibration is applied, and records of another database are not reused
    from pfmf.detector.database import load_database, save_database

    from pfmf.fileio import file_digest

    assert doc["calibrated"] == ["colour_only", "proposed"]
    assert doc["database_sha256"] == file_digest(tiny / "db.npz")
    plain = save_database(tiny / "db_plain.npz", load_database(tiny / "db.npz"))
    assert main([*argv[:-4], str(plain), *argv[-3:]]) == 0
    again = json.loads((out / "levels.json").read_text())
    assert again["calibrated"] == [] and again["database_sha256"] == file_digest(plain)
    assert len((out / "levels.jsonl").read_text().splitlines()) == 4


def test_candidates_kept_in_the_records_are_the_detections(tiny, capsys):
    """``run_scene_task(keep_candidates=True)`` adds every candidate and its verdict and
    changes nothing else; ``studies/target_verdicts.py`` counts every true box once."""
    import importlib.util

    from pfmf.experiments.metrics import iou_matrix
    from pfmf.experiments.table1.protocol import SceneTask, item_seed, run_scene_task
    from pfmf.experiments.table1.scenes import list_scenes, load_ground_truth

    scenes = list_scenes(tiny / "scenes")
    n_boxes, n_found = 0, {}  # true boxes; per condition, those a detection of proposed hits
    for ref in scenes:
        queries = tuple((m, o, item_seed(0, ref.condition, ref.scene, m, o))
                        for m in ("proposed", "colour_only") for o in OBJECTS.split(","))
        task = SceneTask(ref, str(tiny / "db.npz"), queries)
        plain, full = run_scene_task(task), run_scene_task(task, keep_candidates=True)
        for p, f in zip(plain, full, strict=True):
            cands = f.pop("candidates")
            assert f == p
            kept = [(c["box"], c["score"]) for c in cands if c["verdict"] == "kept"]
            assert sorted(kept) == sorted((d["box"], d["score"]) for d in p["detections"])
        gt = load_ground_truth(ref)
        n_boxes += sum(int((~d).sum()) for n, (_, d) in gt.items() if n in OBJECTS.split(","))
        for p in plain:
            boxes, difficult = gt.get(p["object"], (None, None))
            if p["method"] != "proposed" or boxes is None or not p["detections"]:
                continue
            hit = iou_matrix([d["box"] for d in p["detections"]], boxes).max(axis=0) >= 0.5
            n_found[ref.condition] = n_found.get(ref.condition, 0) + int(
                (hit & ~difficult).sum())
    path = Path(__file__).resolve().parents[2] / "studies" / "target_verdicts.py"
    spec = importlib.util.spec_from_file_location("target_verdicts", path)
    tv = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tv)
    assert tv.main(["--scenes", str(tiny / "scenes"), "--db", str(tiny / "db.npz"),
                    "--workers", "1", "--seed", "0"]) == 0
    rows = [line.split("|") for line in capsys.readouterr().out.splitlines()
            if line.startswith("| ") and not line.startswith("| condition")]
    assert len(rows) == 3  # one per condition
    assert sum(int(r[2]) for r in rows) == n_boxes  # proposed only: each true box once
    for r in rows:  # "kept": the true boxes a detection overlaps by IoU >= 0.5
        assert int(r[3]) == n_found.get(r[1].strip(), 0)
