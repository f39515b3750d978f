"""The Table 1 protocol on hand-made scene sets with a stand-in detector (no rendering).

The stand-in draws, from each query's own seed, jittered copies of the true boxes and a
few false boxes, so the protocol (planning, seeds, JSONL resume, scoring, outputs) is
checked apart from the detector; metrics are recomputed here independently by brute force.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pfmf.experiments.executor.local import TaskError
from pfmf.experiments.table1 import protocol as T
from pfmf.experiments.table1.scenes import list_scenes

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import atomic_write_json

OBJECTS = ("mug", "bottle", "book")
CONDS = ("normal", "different_colour", "dark")


def make_scene_set(root: Path, n: int = 3, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    for c in CONDS:
        for i in range(n):
            objs = []
            for k, name in enumerate(OBJECTS[: 1 + (i % 3)]):
                x, y = rng.uniform(0, 500), rng.uniform(0, 380)
                objs.append({"name": name, "instance": k + 1,
                             "box": [x, y, rng.uniform(20, 90), rng.uniform(20, 90)],
                             "visible_fraction": 0.9, "difficult": bool(i == 2 and k == 0)})
            atomic_write_json(root / c / f"{i:03d}" / "gt.json", {"objects": objs})
            (root / c / f"{i:03d}" / ".complete").write_text("")
    return root


def fake_runner(task: T.SceneTask) -> list[dict]:
    gt = json.loads((Path(task.scene.path) / "gt.json").read_text())["objects"]
    out = []
    for method, obj, seed in task.queries:
        rng = np.random.default_rng(seed)
        hit = {"proposed": 0.9, "colour_only": 0.5}.get(method, 0.7)
        dets = []
        for o in gt:
            if o["name"] == obj and rng.uniform() < hit:
                b = np.asarray(o["box"]) + rng.normal(0, 3, 4) * [1, 1, 0.3, 0.3]
                dets.append({"box": b.tolist(), "score": float(rng.uniform(0.5, 1))})
        for _ in range(rng.integers(0, 2)):
            dets.append({"box": [*rng.uniform(0, 400, 2), 30.0, 30.0],
                         "score": float(rng.uniform(0, 0.6))})
        out.append({"condition": task.scene.condition, "scene": task.scene.scene,
                    "method": method, "object": obj, "seed": seed, "detections": dets})
    return out


class Boom(RuntimeError):
    pass


def dying_runner(limit):
    calls = {"n": 0}

    def run(task):
        calls["n"] += 1
        if calls["n"] > limit:
            raise Boom("killed")
        return fake_runner(task)
    return run, calls


def _run(tmp: Path, out: str, runner=fake_runner, **kw) -> dict:
    db = tmp / "db.npz"
    if not db.exists():
        db.write_bytes(b"stand-in database")
    run = T.Table1Run(scenes_dir=str(tmp / "scenes"), out_dir=str(tmp / out), db_path=str(db),
                      progress=False, **kw)
    return T.run_table1(run, runner=runner, db_objects=OBJECTS)


def brute_force(jsonl: Path, scenes: Path, area_range: tuple[float, float] | None = None
                ) -> dict:
    """Independent scoring: loops, IoU by pixel-free interval arithmetic, greedy by score.
    With ``area_range`` [lo, hi): true boxes of another area are treated as difficult, and
    an unmatched detection of another area is not counted (COCO's size ranges)."""
    lo, hi = area_range or (0.0, math.inf)

    def outside(b):
        return not lo <= b[2] * b[3] < hi

    def iou(a, b):
        ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
        iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
        u = a[2] * a[3] + b[2] * b[3] - ix * iy
        return ix * iy / u if u > 0 else 0.0

    tot: dict = {}
    for line in jsonl.read_text().splitlines():
        r = json.loads(line)
        gt = json.loads((scenes / r["condition"] / r["scene"] / "gt.json").read_text())
        boxes = [{**o, "difficult": o["difficult"] or outside(o["box"])}
                 for o in gt["objects"] if o["name"] == r["object"]]
        used = [False] * len(boxes)
        td = det = 0
        for d in sorted(r["detections"], key=lambda d: -d["score"]):
            best, bi = -1.0, None
            for j, g in enumerate(boxes):
                v = iou(d["box"], g["box"])
                if v >= 0.5 and not used[j] and not g["difficult"] and v > best:
                    best, bi = v, j
            if bi is not None:
                used[bi] = True
                td += 1
                det += 1
            elif not any(iou(d["box"], g["box"]) >= 0.5 and g["difficult"] for g in boxes) \
                    and not outside(d["box"]):
                det += 1
        tr = sum(not g["difficult"] for g in boxes)
        c = tot.setdefault(r["condition"], {}).setdefault(r["method"], [0, 0, 0])
        c[0] += td
        c[1] += det
        c[2] += tr
    return tot


def test_outputs_and_independent_recount(tmp_path):
    make_scene_set(tmp_path / "scenes")
    doc = _run(tmp_path, "out")
    out = tmp_path / "out"
    for f in ("table1.json", "table1.md", "detections.jsonl", "pr_curves.json", "run.json",
              "table1_f.png", *(f"pr_{c}.png" for c in CONDS)):
        assert (out / f).is_file(), f
    on_disk = json.loads((out / "table1.json").read_text())
    assert on_disk == json.loads(json.dumps(doc))
    assert set(on_disk) >= {"conditions", "match_rule", "scenes", "seed"}
    assert on_disk["scenes"] == 9 and on_disk["seed"] == 0
    lines = (out / "detections.jsonl").read_text().splitlines()
    assert len(lines) == 9 * 3 * 2  # scenes x objects x methods
    want = brute_force(out / "detections.jsonl", tmp_path / "scenes")
    for c in CONDS:
        for m in ("proposed", "colour_only"):
            cell = on_disk["conditions"][c][m]
            td, det, tr = want[c][m]
            assert [cell["true_detected"], cell["detected"], cell["true_regions"]] == [td, det, tr]
            assert cell["recall"] == pytest.approx(td / tr)
            assert cell["precision"] == pytest.approx(td / det if det else 0.0)
            r, p = cell["recall"], cell["precision"]
            assert cell["f_measure"] == pytest.approx(2 * p * r / (p + r) if p + r else 0.0)
            ctr = on_disk["centre_rule"]["conditions"][c][m]
            assert ctr["true_detected"] >= cell["true_detected"]
    md = (out / "table1.md").read_text()
    assert "0.837" in md and "different colour" in md  # the paper's figure beside ours
    # the size ranges, recounted by the loops; every true region lies in exactly one
    sizes = on_disk["sizes"]
    assert set(sizes["ranges"]) == {"small", "medium", "large"}
    for name, (lo, hi) in sizes["ranges"].items():
        want_r = brute_force(out / "detections.jsonl", tmp_path / "scenes",
                             (lo, math.inf if hi is None else hi))
        for c in CONDS:
            for m in ("proposed", "colour_only"):
                cell = sizes["conditions"][c][m][name]
                assert [cell["true_detected"], cell["detected"], cell["true_regions"]] == \
                    want_r[c][m], (name, c, m)
    for c in CONDS:
        for m in ("proposed", "colour_only"):
            assert sum(sizes["conditions"][c][m][k]["true_regions"] for k in sizes["ranges"]) \
                == on_disk["conditions"][c][m]["true_regions"]
    assert "## By apparent size" in md
    assert md.index("small [0, 32^2)") < md.index("medium [32^2, 96^2)") < md.index("large [")


def test_kill_and_rerun_gives_identical_table(tmp_path):
    make_scene_set(tmp_path / "scenes")
    _run(tmp_path, "full")
    runner, calls = dying_runner(4)
    with pytest.raises(TaskError, match="killed"):
        _run(tmp_path, "resumed", runner=runner)
    jsonl = tmp_path / "resumed" / "detections.jsonl"
    data = jsonl.read_bytes()
    assert data.count(b"\n") == 4 * 6
    jsonl.write_bytes(data + data.splitlines(keepends=True)[-1][:17])  # a half-written line
    runner2, calls2 = dying_runner(10**6)
    _run(tmp_path, "resumed", runner=runner2)
    assert calls2["n"] == 9 - 4  # only the scenes not done
    a = (tmp_path / "full" / "table1.json").read_bytes()
    b = (tmp_path / "resumed" / "table1.json").read_bytes()
    assert a == b
    assert sorted(jsonl.read_text().splitlines()) == sorted(
        (tmp_path / "full" / "detections.jsonl").read_text().splitlines())


def test_results_do_not_depend_on_order(tmp_path):
    make_scene_set(tmp_path / "scenes")
    _run(tmp_path, "a")

    def reversed_runner(task):
        recs = fake_runner(T.SceneTask(task.scene, task.db_path, task.queries[::-1]))
        return recs[::-1]
    _run(tmp_path, "b", runner=reversed_runner)
    assert (tmp_path / "a" / "table1.json").read_bytes() == \
        (tmp_path / "b" / "table1.json").read_bytes()


def test_item_seed_depends_on_each_name_only():
    base = T.item_seed(0, "normal", "000", "proposed", "mug")
    assert base == T.item_seed(0, "normal", "000", "proposed", "mug")
    others = {T.item_seed(1, "normal", "000", "proposed", "mug"),
              T.item_seed(0, "dark", "000", "proposed", "mug"),
              T.item_seed(0, "normal", "001", "proposed", "mug"),
              T.item_seed(0, "normal", "000", "colour_only", "mug"),
              T.item_seed(0, "normal", "000", "proposed", "book")}
    assert base not in others and len(others) == 5
    assert 0 <= base < 2**63


def test_ablations_and_object_subset(tmp_path):
    make_scene_set(tmp_path / "scenes", n=1)
    doc = _run(tmp_path, "out", ablations=("depth_only", "fixed_weights"), objects=("mug",))
    assert doc["objects"] == ["mug"]
    assert set(doc["ablations"]["conditions"]["normal"]) == {"depth_only", "fixed_weights"}
    assert "Ablations" in (tmp_path / "out" / "table1.md").read_text()


def test_bad_names_and_changed_run(tmp_path):
    make_scene_set(tmp_path / "scenes", n=1)
    with pytest.raises(UnknownNameError, match="proposed"):
        _run(tmp_path, "x", methods=("best",))
    with pytest.raises(UnknownNameError, match="book, bottle, mug"):
        _run(tmp_path, "x", objects=("cat",))
    _run(tmp_path, "y")
    with pytest.raises(InputError, match="another run"):
        _run(tmp_path, "y", seed=5)


def test_missing_scene_set_is_refused(tmp_path):
    from pfmf.errors import FileFormatError

    with pytest.raises(FileFormatError, match="pfmf scenes"):
        list_scenes(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileFormatError, match="valid conditions"):
        list_scenes(tmp_path / "empty")


def test_incomplete_scene_directories_are_left_out(tmp_path):
    make_scene_set(tmp_path / "scenes", n=2)
    (tmp_path / "scenes" / "dark" / "001" / ".complete").unlink()
    refs = list_scenes(tmp_path / "scenes")
    assert [(r.condition, r.scene) for r in refs] == [
        ("normal", "000"), ("normal", "001"), ("different_colour", "000"),
        ("different_colour", "001"), ("dark", "000")]


def test_score_only_scores_the_finished_scenes(tmp_path):
    make_scene_set(tmp_path / "scenes")
    runner, _ = dying_runner(4)
    with pytest.raises(TaskError):
        _run(tmp_path, "p", runner=runner)
    doc = _run(tmp_path, "p", runner=dying_runner(0)[0], score_only=True)
    assert doc["partial"] == {"scenes_scored": 4, "scenes_in_set": 9}
    assert doc["scenes"] == 4
    # interleaved order: the first four scenes cover every condition
    assert set(doc["scenes_per_condition"]) == set(CONDS)
    assert "Partial run" in (tmp_path / "p" / "table1.md").read_text()
