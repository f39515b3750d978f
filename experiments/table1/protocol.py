"""The Table 1 protocol: every scene x every database object x every method, scored.

Work is one task per scene directory (the frame is read once), each task running the
queries (method, object) still missing. Every query's detections become one line of
``detections.jsonl``, appended and flushed as results come in; a rerun reuses the complete
lines and redoes the rest (a truncated last line is cut off). Each query's random stream is
derived from (seed, condition, scene, method, object) alone, so results depend neither on
the order of the work nor on the number of workers, and ``table1.json`` -- computed from the
lines and each scene's ``gt.json`` only -- is identical after a kill and a rerun.

Beside the detector's methods, a run may hold user detectors (``experiments.plugins``,
docs/plugins.md): each is one more method, its records made by its ``detect`` and scored
like the others; it gets no calibrated threshold and no room check.

The scenes come from ``table1.scenes``; the scoring of the records against their ground
truth is ``table1.scoring``.
"""

from __future__ import annotations

import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pfmf.detector.calibration import calibrated, load_calibrations, room_banks
from pfmf.detector.config import PRESETS, preset, with_overrides
from pfmf.detector.database import load_database
from pfmf.detector.detect import detect
from pfmf.detector.extended import detect_extended, frame_evidence
from pfmf.detector.frame_input import SharedQueryFeatures, check_frame
from pfmf.experiments import metrics, report
from pfmf.experiments.executor.choice import make_executor
from pfmf.experiments.executor.database_cache import query_verifier, worker_database
from pfmf.experiments.executor.records import (
    RecordWriter,
    check_run_file,
    ensure_out_dir,
    read_records,
)
from pfmf.experiments.plugins import plugin_detector, plugin_frame, run_plugin_detector
from pfmf.experiments.report import lights_in_order
from pfmf.experiments.table1.scenes import SceneRef, list_scenes
from pfmf.experiments.table1.scoring import (
    MAIN_METHODS,
    Key,
    exclusive_records,
    record_key,
    score_records,
    table1_json,
)
from pfmf.sim.io import read_frame
from tqdm import tqdm

from pfmf.errors import FileFormatError, InputError, UnknownNameError
from pfmf.fileio import atomic_write_json, atomic_write_text, file_digest

ABLATIONS = ("texture_only", "depth_only", "fixed_weights", "no_parts", "fixed_scale",
             "no_white_balance", "no_colour_smoothing", "extended_no_grey",
             "extended_no_colour", "extended_no_shape", "extended_no_light",
             "extended_normal_light", "extended_no_proposals")
"""Ablations: ``proposed`` with one thing changed, and ``extended`` with a verifier trained
without one cue or in normal light only, or without its depth proposals."""
RECORD_FIELDS = ("condition", "scene", "method", "object", "seed", "detections")


@dataclass(frozen=True)
class UserDetectors:
    """The user detectors of a run and what their factories are given."""

    detectors: tuple[tuple[str, str], ...]
    """(method name, ``package.module:factory``) per user detector."""
    objects: tuple[str, ...]
    """The run's queried objects (the factories' ``object_names``)."""
    seed: int
    """The run seed (the factories' ``seed``)."""
    database: str
    """The object database, absolute path (the factories' ``database``)."""

    def make(self) -> dict[str, tuple[str, object]]:
        """Method name -> (path, the detector), made once per process."""
        return {n: (p, plugin_detector(p, object_names=self.objects, seed=self.seed,
                                       database=self.database)) for n, p in self.detectors}


@dataclass(frozen=True)
class SceneTask:
    """The queries of one scene still to run (what a worker receives)."""

    scene: SceneRef
    """The scene."""
    db_path: str
    """Object database (.npz)."""
    queries: tuple[tuple[str, str, int], ...]
    """(method, object, seed) per query."""
    user: UserDetectors | None = None
    """The run's user detectors (their queries' methods are their names), or None."""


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
    (``calibration.room_banks.replay_room_check``): each record's final eq. 5 ``weights`` and
    each detection's candidate ``centre`` [x, y] in pixels. ``keep_candidates`` adds every
    candidate of the query with what became of it (``candidates``: ``box``, ``score``,
    ``verdict``; ``studies/target_verdicts.py``)."""
    frame = read_frame(task.scene.path)
    db, cals = worker_database(task.db_path)
    colour, depth, _ = check_frame(frame, need_depth=False)
    for _, obj, _ in task.queries:
        if obj not in db:
            raise UnknownNameError("database object", obj, db)
    # every database object: the queried ones and the rivals each detection is checked against
    everyone = list(db.values())
    shared = SharedQueryFeatures(colour, depth, everyone)  # per colour preparation
    users = task.user.make() if task.user is not None else {}
    view = plugin_frame(frame) if users else None
    evidence = {}  # the extended queries' per-frame part, made for the first of them
    out = []
    for method, obj, seed in task.queries:
        if method in users:  # a user detector: its detections, nothing more
            path, detector = users[method]
            dets = run_plugin_detector(detector, method, path, view, obj,
                                       where=f"scene {task.scene.condition}/{task.scene.scene}")
            out.append({"condition": task.scene.condition, "scene": task.scene.scene,
                        "method": method, "object": obj, "seed": seed, "detections": dets})
            continue
        base = preset(method)
        cal_name = base.verifier.calibration_of if base.verifier.enabled else method
        cfg = calibrated(base, cal_name, cals)  # the database's thresholds, if any
        if min_score is not None:
            cfg = with_overrides(cfg, {"candidates.min_score": float(min_score),
                                       "calibration.object_min_scores": ()})
        room = room_banks(cal_name, cals).get(obj)
        if room is not None and leave_own_room_out:
            room = room.without(task.scene.scene)
        query = dict(config=cfg, rng=np.random.default_rng(seed), features=shared.of(cfg, obj),
                     rivals=everyone, rival_features=shared.features(cfg), room=room)
        if cfg.verifier.enabled:
            on = cfg.verifier.proposals
            if on not in evidence:
                evidence[on] = frame_evidence(frame, cfg)
            dets, trace = detect_extended(
                frame, db[obj], query_verifier(task.db_path, cfg.verifier.name, method),
                evidence=evidence[on], **query)
        else:
            dets, trace = detect(frame, db[obj], **query)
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
    db_path: str, done: set[Key], user: UserDetectors | None = None,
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
            tasks.append(SceneTask(s, db_path, q, user))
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
    """Unknown methods or objects, or no object at all, raise before any work."""
    for m in methods:
        if m not in PRESETS:
            raise UnknownNameError("method", m, PRESETS)
    for o in objects:
        if o not in db_objects:
            raise UnknownNameError("database object", o, db_objects)
    if not objects:
        raise InputError("no objects to query: the database is empty")


def validate_user_detectors(run: Table1Run, methods: Sequence[str], objects: Sequence[str]
                            ) -> UserDetectors | None:
    """The run's user detectors (their names clear of the methods'), or None without any."""
    if not run.detectors:
        return None
    for name, _ in run.detectors:
        if name in PRESETS or name in methods:
            raise InputError(f"user detector name {name!r} is a built-in method's; give "
                             "another with name=package.module:factory")
    return UserDetectors(tuple(run.detectors), tuple(objects), int(run.seed),
                         str(Path(run.db_path).resolve()))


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
    detectors: tuple[tuple[str, str], ...] = ()
    """User detectors, (method name, ``package.module:factory``) each, run as more methods
    (reported beside the main ones; ``experiments.plugins``)."""


def run_table1(
    run: Table1Run,
    *,
    runner: Callable[[SceneTask], list[dict]] = run_scene_task,
    db_objects: Sequence[str] | None = None,
) -> dict:
    """Run (or resume) Table 1 and write its outputs; returns the table1.json document.

    ``runner`` and ``db_objects`` let a test drive the protocol without the detector."""
    out = ensure_out_dir(run.out_dir)
    scenes = list_scenes(run.scenes_dir)
    if not Path(run.db_path).is_file():
        raise FileFormatError(run.db_path, "database not found (make one with pfmf learn)")
    calibration = None  # a test's stand-in database (db_objects given) is not read
    if db_objects is None:
        db_objects = list(load_database(run.db_path))
        calibration = calibration_doc(run.db_path)
    objects = list(run.objects) if run.objects else list(db_objects)
    methods = list(dict.fromkeys([*run.methods, *run.ablations]))
    validate_names(methods, objects, db_objects)
    user = validate_user_detectors(run, methods, objects)
    methods += [n for n, _ in run.detectors]
    digest = file_digest(run.db_path)
    check_run_file(out, {"seed": int(run.seed), "database_sha256": digest})

    jsonl = out / "detections.jsonl"
    records, valid = read_records(jsonl, RECORD_FIELDS)
    done = {record_key(r) for r in records
            if r["seed"] == item_seed(run.seed, *record_key(r))}
    tasks = plan(scenes, methods, objects, run.seed, str(Path(run.db_path).resolve()), done,
                 user)
    if run.score_only:
        return score_partial(out, run, scenes, methods, objects, digest,
                             {t.scene for t in tasks}, calibration)
    if user is not None and tasks:
        user.make()  # a factory that fails or returns no detector fails here, before any work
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
                      exclusive=exclusive, calibration=calibration,
                      user_detectors=dict(run.detectors))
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
    from pfmf.experiments import plots  # here: matplotlib in this process, not in every worker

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
    atomic_write_text(out / "table1.md", report.table1_markdown(doc))


def calibration_doc(db_path: str) -> dict:
    """Method -> {"thresholds", and how they were learnt} of the database's calibrations
    (table1.json's ``calibration``)."""
    return {m: {**c.info(), "room_windows_by_light": _windows_by_light(c.room),
                "thresholds": dict(sorted(c.thresholds.items()))}
            for m, c in load_calibrations(db_path).items()}


def _windows_by_light(banks: Mapping) -> dict[str, int]:
    """Condition -> room windows taken from calibration frames in it, over ``banks``."""
    n = Counter(s.split("/", 1)[0] for b in banks.values() for s in b.sources.tolist())
    return {c: n[c] for c in lights_in_order(n)}
