"""The Table 1 protocol: every scene x every database object x every method, scored.

Work is one task per scene directory (the frame is read once), each task running the
queries (method, object) still missing. Every query's detections become one line of
``detections.jsonl``, appended and flushed as results come in; a rerun reuses the complete
lines and redoes the rest (a truncated last line is cut off). Each query's random stream is
derived from (seed, condition, scene, method, object) alone, so results depend neither on
the order of the work nor on the number of workers, and ``table1.json`` -- computed from the
lines and each scene's ``gt.json`` only -- is identical after a kill and a rerun.

The scoring of the records against the ground truth (``load_ground_truth``,
``exclusive_records``, ``score_records``, ``table1_json``, with ``MAIN_METHODS`` and
``record_key``) is in ``experiments.table1_scoring``; its names are re-exported here.
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pfmf.experiments.executor import RecordWriter, check_run_file, file_digest, read_records

# the scoring's public names, re-exported: part of this module's interface
from pfmf.experiments.table1_scoring import EXCLUSIVE_IOU as EXCLUSIVE_IOU  # re-exported
from pfmf.experiments.table1_scoring import (
    MAIN_METHODS,
    Key,
    exclusive_records,
    record_key,
    score_records,
    table1_json,
)
from pfmf.experiments.table1_scoring import load_ground_truth as load_ground_truth  # re-exported

from pfmf.errors import FileFormatError, InputError, UnknownNameError
from pfmf.fileio import atomic_write_json

#: the scene-set conditions, in table order (others found on disk follow, sorted)
CONDITION_ORDER = ("normal", "different_colour", "dark")
ABLATIONS = ("texture_only", "depth_only", "fixed_weights", "no_parts", "fixed_scale",
             "no_white_balance", "no_colour_smoothing")
RECORD_FIELDS = ("condition", "scene", "method", "object", "seed", "detections")



@dataclass(frozen=True)
class SceneRef:
    """One scene directory of a scene set."""

    condition: str
    """Condition name (``normal``, ``different_colour``, ``dark``)."""
    scene: str
    """Scene id, the directory name (``000``)."""
    path: str
    """Scene directory (absolute path)."""


@dataclass(frozen=True)
class SceneTask:
    """The queries of one scene still to run (what a worker receives)."""

    scene: SceneRef
    """The scene."""
    db_path: str
    """Object database (.npz)."""
    queries: tuple[tuple[str, str, int], ...]
    """(method, object, seed) per query."""


def list_scenes(scenes_dir: str | os.PathLike) -> list[SceneRef]:
    """Complete scene directories ``DIR/<condition>/<NNN>/`` (``gt.json`` and the set's
    ``.complete`` marker, written last), in table order; incomplete ones are left out."""
    from pfmf.scenes.synthesis import COMPLETE_MARKER

    root = Path(scenes_dir)
    if not root.is_dir():
        raise FileFormatError(root, "scene set directory not found (make one with pfmf scenes)")
    conds = [p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")]
    order = [c for c in CONDITION_ORDER if c in conds] + sorted(
        c for c in conds if c not in CONDITION_ORDER)
    refs = [
        SceneRef(c, d.name, str(d.resolve()))
        for c in order
        for d in sorted((root / c).iterdir())
        if d.is_dir() and (d / "gt.json").is_file() and (d / COMPLETE_MARKER).is_file()
    ]
    if not refs:
        raise FileFormatError(root, "no complete scene directories <condition>/<NNN>/ (with "
                              f"gt.json and {COMPLETE_MARKER}) found; valid conditions: "
                              f"{', '.join(CONDITION_ORDER)}")
    return refs


def item_seed(seed: int, condition: str, scene: str, method: str, obj: str) -> int:
    """A 63-bit seed for one query from the run seed and the query's names alone."""
    words = [int(seed) & 0xFFFFFFFF, (int(seed) >> 32) & 0xFFFFFFFF]
    words += [zlib.crc32(s.encode("utf-8")) for s in (condition, scene, method, obj)]
    state = np.random.SeedSequence(words).generate_state(2, dtype=np.uint32)
    return int(state[0]) | (int(state[1] & 0x7FFFFFFF) << 32)


# --- the work ------------------------------------------------------------------------------

def detections_to_json(detections: Iterable[object]) -> list[dict]:
    """Detections (``box_xywh`` and ``score``) as plain JSON values."""
    out = []
    for d in detections:
        box = getattr(d, "box_xywh", None)
        box = d.box if box is None else box
        out.append({"box": [float(v) for v in np.asarray(box, float).reshape(4)],
                    "score": float(d.score)})
    return out


_DATABASE: dict[str, tuple[tuple, dict, dict]] = {}  # this process's last database read


def worker_database(path: str) -> tuple[dict, dict]:
    """(models, calibrations) of the database at ``path``, read once per worker process and
    read again when the file changes (its size or modification time): a run's scene tasks
    all use one database, which takes a good part of a scene's time to read."""
    from pfmf.detector.calibration import load_calibrations
    from pfmf.detector.database import load_database

    st = os.stat(path)
    stamp = (st.st_size, st.st_mtime_ns, st.st_ino)
    hit = _DATABASE.get(path)
    if hit is None or hit[0] != stamp:
        _DATABASE.clear()  # one database at a time
        _DATABASE[path] = hit = (stamp, load_database(path), load_calibrations(path))
    return hit[1], hit[2]


def run_scene_task(task: SceneTask, *, min_score: float | None = None,
                   leave_own_room_out: bool = False, check_inputs: bool = False,
                   keep_candidates: bool = False) -> list[dict]:
    """Run one scene's queries (in a worker): read the frame and the database, detect.

    The per-frame feature precompute is shared by every query with the same CCT parameters
    and the same preparation of the colour frame (``detect.colour_key``), as ``detect_many``
    does. Each query gets its method's calibrated thresholds and its object's room bank
    from the database. The calibration step's own runs (``experiments.calibration``) lower
    every threshold to ``min_score`` (to collect room windows), or leave out of the room
    banks the windows taken from this very scene (``leave_own_room_out``: the thresholds are
    then learnt with the room check as a test scene meets it). ``check_inputs`` adds what
    the room check needs to be replayed on the records without running the filter again
    (``experiments.room_bank.replay_room_check``): each record's final eq. 5 ``weights`` and
    each detection's candidate ``centre`` [x, y] in pixels. ``keep_candidates`` adds every
    candidate of the query with what became of it (``candidates``: ``box``, ``score``,
    ``verdict``; ``benchmarks/target_verdicts.py``)."""
    from pfmf.detector.calibration import calibrated, room_banks
    from pfmf.detector.config import preset, with_overrides
    from pfmf.detector.detect import detect
    from pfmf.detector.frame_input import SharedQueryFeatures, check_frame
    from pfmf.sim.io import read_frame

    frame = read_frame(task.scene.path)
    db, cals = worker_database(task.db_path)
    colour, depth, _ = check_frame(frame, need_depth=False)
    for _, obj, _ in task.queries:
        if obj not in db:
            raise UnknownNameError("database object", obj, db)
    # every database object: the queried ones and the rivals each detection is checked against
    everyone = list(db.values())
    shared = SharedQueryFeatures(colour, depth, everyone)  # per colour preparation
    out = []
    for method, obj, seed in task.queries:
        cfg = calibrated(preset(method), method, cals)  # the database's thresholds, if any
        if min_score is not None:
            cfg = with_overrides(cfg, {"candidates.min_score": float(min_score),
                                       "calibration.object_min_scores": ()})
        room = room_banks(method, cals).get(obj)
        if room is not None and leave_own_room_out:
            room = room.without(task.scene.scene)
        dets, trace = detect(frame, db[obj], config=cfg, rng=np.random.default_rng(seed),
                             features=shared.of(cfg, obj), rivals=everyone,
                             rival_features=shared.features(cfg), room=room)
        rec = {"condition": task.scene.condition, "scene": task.scene.scene,
               "method": method, "object": obj, "seed": seed,
               "detections": detections_to_json(dets)}
        if check_inputs:
            add_check_inputs(rec, dets, trace)
        if keep_candidates:
            rec["candidates"] = [{"box": [int(v) for v in c.box_xywh], "score": float(c.score),
                                  "verdict": c.verdict} for c in trace.candidates]
        out.append(rec)
    return out


def add_check_inputs(record: dict, detections, trace) -> None:
    """Add to ``record`` (its ``detections`` made from ``detections``) the query's final
    eq. 5 weights and each detection's candidate centre, from the query's ``trace``."""
    centres = {(tuple(c.box_xywh), c.score): c.centre_xy for c in trace.candidates
               if c.verdict == "kept"}
    record["weights"] = {f: float(w) for f, w in trace.iterations[-1].weights.items()}
    for d, j in zip(detections, record["detections"], strict=True):
        j["centre"] = [float(v) for v in centres[(tuple(d.box_xywh), d.score)]]


def plan(
    scenes: Sequence[SceneRef], methods: Sequence[str], objects: Sequence[str], seed: int,
    db_path: str, done: set[Key],
) -> list[SceneTask]:
    """One task per scene with the queries not in ``done``; scenes with none left dropped.

    Tasks go scene by scene across the conditions (000 normal, 000 different colour, 000
    dark, 001 ...), so a run stopped early has covered every condition alike."""
    rank = {c: i for i, c in enumerate(dict.fromkeys(s.condition for s in scenes))}
    tasks = []
    for s in sorted(scenes, key=lambda s: (s.scene, rank[s.condition])):
        q = tuple(
            (m, o, item_seed(seed, s.condition, s.scene, m, o))
            for m in methods for o in objects if (s.condition, s.scene, m, o) not in done
        )
        if q:
            tasks.append(SceneTask(s, db_path, q))
    return tasks


def execute(
    tasks: Sequence[SceneTask],
    writer: RecordWriter,
    *,
    executor: object,
    runner: Callable[[SceneTask], list[dict]] = run_scene_task,
    progress: object | None = None,
) -> int:
    """Run tasks on the executor, writing each finished scene's lines; -> lines written."""
    n = 0
    for _, records in executor.map_unordered(runner, list(tasks)):
        writer.write(records)
        n += len(records)
        if progress is not None:
            progress.update(1)
    return n


def validate_names(methods: Sequence[str], objects: Sequence[str], db_objects: Sequence[str]
                   ) -> None:
    from pfmf.detector.config import PRESETS

    for m in methods:
        if m not in PRESETS:
            raise UnknownNameError("method", m, PRESETS)
    for o in objects:
        if o not in db_objects:
            raise UnknownNameError("database object", o, db_objects)
    if not objects:
        raise InputError("no objects to query: the database is empty")


# --- the whole run -------------------------------------------------------------------------

@dataclass(frozen=True)
class Table1Run:
    """What ``pfmf table1`` was asked to do."""

    scenes_dir: str
    """Scene set directory (``DIR/<condition>/<NNN>/``)."""
    out_dir: str
    """Output directory (detections.jsonl, table1.json, table1.md, PNGs)."""
    db_path: str
    """Object database (.npz)."""
    methods: tuple[str, ...] = MAIN_METHODS
    """Main methods (``proposed``, ``colour_only``)."""
    ablations: tuple[str, ...] = ()
    """Ablation presets run beside them (reported under ``ablations``)."""
    objects: tuple[str, ...] | None = None
    """Objects queried (None: every object of the database)."""
    seed: int = 0
    """Run seed (every query's seed is derived from it)."""
    workers: int = 1
    """Worker processes (count)."""
    executor: str = "local"
    """Executor name (``local``; ``ray``)."""
    address: str | None = None
    """Ray cluster address (``--executor ray`` only)."""
    progress: bool = True
    """Show a progress bar on stderr."""
    score_only: bool = False
    """Run nothing: score the scenes whose every query is already in detections.jsonl
    (``table1.json`` then says ``partial``)."""


def run_table1(
    run: Table1Run,
    *,
    runner: Callable[[SceneTask], list[dict]] = run_scene_task,
    db_objects: Sequence[str] | None = None,
) -> dict:
    """Run (or resume) Table 1 and write its outputs; returns the table1.json document.

    ``runner`` and ``db_objects`` let a test drive the protocol without the detector."""
    from pfmf.experiments.executor import ensure_out_dir, make_executor
    from tqdm import tqdm

    out = ensure_out_dir(run.out_dir)
    scenes = list_scenes(run.scenes_dir)
    if not Path(run.db_path).is_file():
        raise FileFormatError(run.db_path, "database not found (make one with pfmf learn)")
    calibration = None  # a test's stand-in database (db_objects given) is not read
    if db_objects is None:
        from pfmf.detector.database import load_database
        from pfmf.experiments.calibration import calibration_doc

        db_objects = list(load_database(run.db_path))
        calibration = calibration_doc(run.db_path)
    objects = list(run.objects) if run.objects else list(db_objects)
    methods = list(dict.fromkeys([*run.methods, *run.ablations]))
    validate_names(methods, objects, db_objects)
    digest = file_digest(run.db_path)
    check_run_file(out, {"seed": int(run.seed), "database_sha256": digest})

    jsonl = out / "detections.jsonl"
    records, valid = read_records(jsonl, RECORD_FIELDS)
    done = {record_key(r) for r in records
            if r["seed"] == item_seed(run.seed, *record_key(r))}
    tasks = plan(scenes, methods, objects, run.seed, str(Path(run.db_path).resolve()), done)
    if run.score_only:
        return score_partial(out, run, scenes, methods, objects, digest,
                             {t.scene for t in tasks}, calibration)
    executor = make_executor(run.executor, workers=run.workers, address=run.address)
    bar = tqdm(total=len(scenes), initial=len(scenes) - len(tasks), unit="scene",
               desc="table1", disable=not run.progress, dynamic_ncols=True)
    try:
        with RecordWriter(jsonl, valid) as writer:
            execute(tasks, writer, executor=executor, runner=runner, progress=bar)
    finally:
        bar.close()
        shutdown = getattr(executor, "shutdown", None)
        if shutdown is not None:
            shutdown()

    records, _ = read_records(jsonl, RECORD_FIELDS)
    return _score_and_write(out, run, records, scenes, methods, objects, digest,
                            calibration=calibration)


def _score_and_write(out: Path, run: Table1Run, records: Sequence[dict],
                     scenes: Sequence[SceneRef], methods, objects, digest: str,
                     partial: dict | None = None, calibration: dict | None = None) -> dict:
    scored = score_records(records, scenes, methods, objects)
    exclusive = score_records(exclusive_records(records), scenes, methods, objects)
    doc = table1_json(scored, scenes=scenes, methods=methods, ablations=list(run.ablations),
                      objects=objects, seed=run.seed, database_sha256=digest,
                      exclusive=exclusive, calibration=calibration)
    if partial is not None:
        doc["partial"] = partial
    write_outputs(out, doc, scored)
    return doc


def score_partial(out: Path, run: Table1Run, scenes: Sequence[SceneRef], methods, objects,
                  digest: str, unfinished: set[SceneRef], calibration: dict | None = None
                  ) -> dict:
    """Score only the scenes with every query done; the document says how many."""
    done = [s for s in scenes if s not in unfinished]
    if not done:
        raise InputError(f"{out / 'detections.jsonl'}: no scene has all its queries yet; "
                         "nothing to score")
    records, _ = read_records(out / "detections.jsonl", RECORD_FIELDS)
    keep = {(s.condition, s.scene) for s in done}
    records = [r for r in records if (r["condition"], r["scene"]) in keep]
    partial = ({"scenes_scored": len(done), "scenes_in_set": len(scenes)}
               if len(done) < len(scenes) else None)
    return _score_and_write(out, run, records, done, methods, objects, digest, partial,
                            calibration)


def write_outputs(out: Path, doc: dict, scored: dict) -> None:
    """table1.json, pr_curves.json, table1.md and the PNGs of a scored run."""
    from pfmf.experiments import metrics, plots, report

    atomic_write_json(out / "table1.json", doc)
    curves_doc: dict = {}
    for cond, per in scored["pr"].items():
        curves, points = {}, {}
        for m, (scores, status, true_regions) in per.items():
            if m not in doc["methods"]:
                continue
            thr, p, r = metrics.pr_curve(scores, status, true_regions)
            curves[m] = (r, p)
            cell = doc["conditions"][cond][m]
            points[m] = (cell["recall"], cell["precision"])
            curves_doc.setdefault(cond, {})[m] = {"threshold": thr, "precision": p, "recall": r}
        plots.pr_curves(out / f"pr_{cond}.png", curves, points=points,
                        title=f"{cond.replace('_', ' ')} scenes: precision-recall over score")
    atomic_write_json(out / "pr_curves.json", curves_doc, indent=None)
    plots.table1_bars(out / "table1_f.png", doc["conditions"], doc["paper"])
    from pfmf.fileio import atomic_write_text

    atomic_write_text(out / "table1.md", report.table1_markdown(doc))
