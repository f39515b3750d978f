"""Room banks from a calibration run (``detector.room`` says what they are and why).

The calibration's first run keeps every candidate down to ``ROOM_MIN_SCORE``. Its records in
the scenes that do not hold the queried object, boxes overlapping no true box of the scene
(difficult ones included) by ``detector.room.ROOM_IOU`` or more, are the object's windows
on the room. ``collect_room_banks`` reads each such window's histograms off its calibration
frame -- the object's own depth-sized window at the box centre, read by its rules, with
the method's preparation of the colour frame (``room.window_readings``) -- one task per
scene on the run's executor, and stacks them per method and object in scene order.

``replay_room_check`` then gives the records the calibration's second run would give --
the same queries with the banks in place, each scene's own windows left out -- without
running the particle filter again. The filter, its candidates, their scores, the
non-maximum suppression and the rival check do not depend on the banks or on a threshold
below them, so the first run's detections scoring at least the method's floor are the
second run's before its room check; only that check is run again, at each detection's
candidate centre with the query's final eq. 5 weights (both recorded by the first run,
``table1.protocol.run_scene_task(check_inputs=True)``). A query whose first-run list was
full (``max_detections``, all at or above the floor) and lost one to the check is run
again whole, since a candidate the cap left out may rise into its list.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pfmf.detector.calibration import calibrated, room_banks
from pfmf.detector.candidates import iou_matrix
from pfmf.detector.config import preset
from pfmf.detector.frame_input import SharedQueryFeatures, check_frame
from pfmf.detector.room import ROOM_IOU, RoomBank, room_verdicts, stack_banks, window_readings
from pfmf.experiments.executor.choice import make_executor
from pfmf.experiments.executor.database_cache import worker_database
from pfmf.experiments.table1.protocol import SceneTask, run_scene_task
from pfmf.experiments.table1.scenes import SceneRef, load_ground_truth
from pfmf.sim.io import read_frame
from tqdm import tqdm

#: smallest candidate score the calibration keeps to collect room windows (in [0, 1])
ROOM_MIN_SCORE = 0.3


@dataclass(frozen=True)
class BankTask:
    """One calibration scene's room windows to read (what a worker receives)."""

    scene: SceneRef
    """The scene."""
    db_path: str
    """Object database (.npz)."""
    windows: tuple[tuple[str, str, tuple[tuple[float, float], ...]], ...]
    """(method, object, box centres x, y in pixels) per query with room windows."""


def room_windows(records: Sequence[Mapping], truth: Mapping[tuple[str, str], Mapping]
                 ) -> dict[tuple[str, str], list[tuple[str, str, tuple]]]:
    """(condition, scene) -> [(method, object, box centres)] of the records' room windows.

    ``truth``: (condition, scene) -> ``table1.scenes.load_ground_truth`` of the scene. A
    record of an object the scene holds gives none; a detection overlapping any true box of
    the scene by ``ROOM_IOU`` or more is not one."""
    out: dict[tuple[str, str], list] = {}
    for r in records:
        key = (r["condition"], r["scene"])
        gt = truth[key]
        if r["object"] in gt or not r["detections"]:
            continue
        boxes = np.array([d["box"] for d in r["detections"]], float).reshape(-1, 4)
        every = [b for b, _ in gt.values()]
        if every:
            far = iou_matrix(boxes, np.concatenate(every)).max(axis=1) < ROOM_IOU
            boxes = boxes[far]
        if len(boxes):
            centres = tuple((float(x + w / 2), float(y + h / 2)) for x, y, w, h in boxes)
            out.setdefault(key, []).append((r["method"], r["object"], centres))
    return out


def _map_scenes(fn, tasks: Sequence, desc: str, workers: int, progress: bool) -> list:
    """[fn(task) for task in tasks], one task per scene on the local executor, with a bar."""
    results: list = [None] * len(tasks)
    with tqdm(total=len(tasks), unit="scene", desc=desc, disable=not progress,
              dynamic_ncols=True) as bar:
        for i, res in make_executor("local", workers=workers).map_unordered(fn, tasks):
            results[i] = res
            bar.update(1)
    return results


def run_bank_task(task: BankTask) -> list[tuple[str, str, dict[str, np.ndarray]]]:
    """Read one scene's room windows (in a worker) -> [(method, object, feature -> (k, M)
    histograms)] in the task's order."""
    frame = read_frame(task.scene.path)
    db, _ = worker_database(task.db_path)
    colour, depth, K = check_frame(frame, need_depth=False)
    shared = SharedQueryFeatures(colour, depth, list(db.values()))
    out = []
    for method, obj, centres in task.windows:
        cfg = preset(method)
        _, hists = window_readings(shared.of(cfg, obj), depth, K, db[obj],
                                   np.asarray(centres, np.float64), cfg)
        out.append((method, obj, hists))
    return out


def collect_room_banks(records: Sequence[Mapping], scenes: Sequence, db_path: str, *,
                       methods: Sequence[str], objects: Sequence[str], workers: int = 1,
                       progress: bool = True) -> dict[str, dict[str, RoomBank]]:
    """Method -> object -> room bank (objects without room windows left out) from a
    calibration run's ``records`` on ``scenes`` (``table1.scenes.SceneRef``s)."""
    truth = {(s.condition, s.scene): load_ground_truth(s) for s in scenes}
    found = room_windows([r for r in records if r["method"] in methods], truth)
    tasks = [BankTask(s, str(db_path), tuple(found[(s.condition, s.scene)]))
             for s in scenes if (s.condition, s.scene) in found]
    results = _map_scenes(run_bank_task, tasks, "room windows", workers, progress)
    pieces: dict[tuple[str, str], list] = {}
    for task, res in zip(tasks, results, strict=True):
        source = f"{task.scene.condition}/{task.scene.scene}"
        for method, obj, hists in res:
            pieces.setdefault((method, obj), []).append((source, hists))
    out: dict[str, dict[str, RoomBank]] = {}
    for m in methods:
        feats = preset(m).likelihood.features
        out[m] = {}
        for o in objects:
            bank = stack_banks(o, pieces.get((m, o), []), feats)
            if bank is not None:
                out[m][o] = bank
    return out


@dataclass(frozen=True)
class ReplayTask:
    """One calibration scene's records to put through the room check (a worker's share)."""

    scene: SceneRef
    """The scene."""
    db_path: str
    """Object database (.npz) holding the room banks and no thresholds."""
    records: tuple[Mapping, ...]
    """The first run's records of the scene, with their check inputs."""


def run_replay_task(task: ReplayTask) -> list[dict]:
    """The room check on one scene's records (in a worker) -> the records as the second run
    would write them, in the task's order."""
    frame = read_frame(task.scene.path)
    db, cals = worker_database(task.db_path)
    colour, depth, K = check_frame(frame, need_depth=False)
    shared = SharedQueryFeatures(colour, depth, list(db.values()))
    out = []
    for r in task.records:
        method, obj = r["method"], r["object"]
        cfg = calibrated(preset(method), method, cals)
        listed = r["detections"]
        dets = [d for d in listed if d["score"] >= cfg.min_score_for(obj)]
        room = room_banks(method, cals).get(obj)
        if dets and room is not None and cfg.candidates.room_margin is not None:
            room = room.without(task.scene.scene)
            beaten, _ = room_verdicts(shared.of(cfg, obj), depth, K, db[obj],
                                      np.array([d["centre"] for d in dets], np.float64),
                                      r["weights"], room, cfg)
            if beaten.any() and len(dets) == len(listed) == cfg.candidates.max_detections:
                out += run_scene_task(SceneTask(task.scene, task.db_path,
                                                ((method, obj, r["seed"]),)),
                                      leave_own_room_out=True)
                continue
            dets = [d for d, b in zip(dets, beaten, strict=True) if not b]
        out.append({k: r[k] for k in ("condition", "scene", "method", "object", "seed")}
                   | {"detections": [{"box": d["box"], "score": d["score"]} for d in dets]})
    return out


def replay_room_check(records: Sequence[Mapping], scenes: Sequence, db_path: str, *,
                      workers: int = 1, progress: bool = True) -> list[dict]:
    """The records of ``scenes`` (``table1.scenes.SceneRef``s) among a first calibration
    run's ``records`` (with check inputs) as the second run, with the room banks of
    ``db_path`` and each scene's own windows left out, would give them (module doc); in
    scene order."""
    by_scene: dict[tuple[str, str], list] = {}
    for r in records:
        by_scene.setdefault((r["condition"], r["scene"]), []).append(r)
    tasks = [ReplayTask(s, str(db_path), tuple(by_scene[(s.condition, s.scene)]))
             for s in scenes if (s.condition, s.scene) in by_scene]
    results = _map_scenes(run_replay_task, tasks, "room check", workers, progress)
    return [r for res in results for r in res]
