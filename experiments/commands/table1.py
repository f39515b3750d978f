"""``pfmf table1``: the paper's Table 1 on a scene set (resumable; local pool or Ray)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pfmf.detector.calibration import calibrated, load_calibrations, room_banks
from pfmf.detector.config import METHOD_ALIASES, PRESETS, preset
from pfmf.detector.database import load_database
from pfmf.detector.detect import detect
from pfmf.detector.frame_input import prepare_colour
from pfmf.detector.verifier import load_verifiers
from pfmf.experiments.calibration.thresholds import DEFAULT_SCENES, ensure_calibrated
from pfmf.experiments.commands.learn import check_calibration_args
from pfmf.experiments.executor.choice import default_workers
from pfmf.experiments.executor.records import ensure_out_dir
from pfmf.experiments.extended.training import (
    CANDIDATE_METHOD,
    ensure_verifiers,
    verifier_methods,
)
from pfmf.experiments.learning import learn_parallel, learn_to_file
from pfmf.experiments.plugins import load_factory, parse_specs
from pfmf.experiments.recording.observer import RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.experiments.table1.protocol import ABLATIONS, Table1Run, item_seed, run_table1
from pfmf.experiments.table1.scenes import list_scenes, load_ground_truth
from pfmf.experiments.table1.scoring import MAIN_METHODS, ROW_METHODS
from pfmf.sim.io import read_frame

from pfmf.errors import InputError, UnknownNameError

HELP = ("Table 1: every scene x every database object x both methods, recall/precision/F "
        "per condition (learns the database first when --db is not given)")


def _names(text: str) -> tuple[str, ...]:
    return tuple(t for t in (s.strip() for s in text.split(",")) if t)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenes", required=True, metavar="DIR",
                        help="scene set made by pfmf scenes (DIR/<condition>/<NNN>/)")
    parser.add_argument("--db", metavar="DB.npz", default=None,
                        help="object database (default: run the learning phase into OUT/db.npz)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--workers", type=int, default=default_workers(),
                        help="worker processes (default: the cores this process may use)")
    parser.add_argument("--executor", default="local", choices=("local", "ray"),
                        help="where the work runs (default local)")
    parser.add_argument("--address", default=None,
                        help="Ray cluster address with --executor ray (default: a local one)")
    parser.add_argument("--methods", type=_names, default=MAIN_METHODS, metavar="M,M",
                        help="methods, comma-separated: the paper's colour_only and proposed "
                             "(the default), and ours, extended (its verifier is trained with "
                             "the database when --db is not given; pfmf learn --methods "
                             "extended trains it for a given --db)")
    parser.add_argument("--ablations", type=_names, default=(), metavar="A,A",
                        help="ablations run beside them, comma-separated, or 'all' "
                             f"({', '.join(ABLATIONS)})")
    parser.add_argument("--objects", type=_names, default=None, metavar="O,O",
                        help="objects queried, comma-separated (default: every database object)")
    parser.add_argument("--detector", action="append", default=None,
                        metavar="[NAME=]PACKAGE.MODULE:FACTORY",
                        help="your own detector run as one more method and scored like the "
                             "others (no calibrated threshold, no room check), made by "
                             "FACTORY(object_names, seed, database) (repeatable or a comma "
                             "list; named NAME or the path; the current directory is on the "
                             "import path; docs/plugins.md), e.g. "
                             "examples.colour_detector:make")
    parser.add_argument("--score-only", action="store_true",
                        help="run nothing: score the scenes already complete in OUT "
                             "(table1.json marked partial)")
    parser.add_argument("--calibration-scenes", type=int, default=None, metavar="N",
                        help="without --db: normal-light scenes the learning phase renders to "
                             "calibrate each object's score threshold for every method run "
                             "(default 40; 0: none)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def learn_into(db_path: Path, *, seed: int, objects: tuple[str, ...] | None,
               progress: bool = True, workers: int = 1) -> Path:
    """Run the learning phase into ``db_path``: ``experiments.learning.learn_to_file``, or
    with ``workers`` > 1 ``learning.learn_parallel`` (the same database, objects learned
    side by side)."""
    print(f"no --db given: learning the database into {db_path}", file=sys.stderr)
    if workers > 1:
        learn_parallel(db_path, seed=seed, workers=workers, objects=objects, progress=progress)
    else:
        learn_to_file(db_path, objects=objects, seed=seed, progress=progress)
    return db_path


def record_examples(rec, scenes_dir: str, db: Path, seed: int) -> None:
    """With --rrd / --connect: the first scene of each condition, every object of its ground
    truth queried with the proposed method, logged to ``rec`` (frame index = condition in
    table order). The caller closes the recording."""
    obs = RerunObserver(rec)
    models = load_database(db)
    cals = load_calibrations(db)
    cfg = calibrated(preset("proposed"), "proposed", cals)
    rooms = room_banks("proposed", cals)
    firsts: dict = {}
    for s in list_scenes(scenes_dir):
        firsts.setdefault(s.condition, s)
    for k, s in enumerate(firsts.values()):
        frame = read_frame(s.path)
        obs.log_frame(frame, frame_index=k,
                      prepared=prepare_colour(frame.colour, cfg))
        for obj in load_ground_truth(s):
            if obj in models:
                obs.begin_query(obj, k)
                rng = np.random.default_rng(item_seed(seed, s.condition, s.scene, "proposed",
                                                      obj))
                detect(frame, models[obj], config=cfg, rng=rng, observer=obs,
                       rivals=list(models.values()), room=rooms.get(obj))
    obs.send_blueprint()


def run(args: argparse.Namespace) -> int:
    methods = tuple(METHOD_ALIASES.get(m, m) for m in args.methods)
    for m in methods:
        if m not in ROW_METHODS:
            raise UnknownNameError("method", m, ROW_METHODS)
    ablations = ABLATIONS if args.ablations == ("all",) else args.ablations
    for a in ablations:
        if a not in ABLATIONS:
            raise UnknownNameError("ablation", a, (*ABLATIONS, "all"))
    detectors = parse_specs(args.detector, kind="detector",
                            reserved=(*PRESETS, *METHOD_ALIASES))
    for _, path in detectors:  # a path that does not import fails before any learning
        load_factory(path, kind="detector")
    rec = open_recording(args, application_id="pfmf-table1")  # a bad --rrd fails here
    try:
        return _run(args, methods, ablations, rec, detectors)
    finally:
        close_recording(rec)


def check_verifiers(db: Path, methods) -> None:
    """Refuse, before any query, a database without the verifiers ``methods`` need."""
    have = load_verifiers(db) if methods else {}
    missing = sorted({preset(m).verifier.name for m in methods} - set(have))
    if missing:
        raise InputError(f"the database {db} holds no verifier {', '.join(missing)} (it "
                         f"holds: {', '.join(sorted(have)) or 'none'}); train them with "
                         f"pfmf learn --out {db} --methods "
                         f"{','.join(missing)}")


def _run(args: argparse.Namespace, methods, ablations, rec, detectors=()) -> int:
    n_cal = DEFAULT_SCENES if args.calibration_scenes is None else args.calibration_scenes
    workers = args.workers if args.executor == "local" else 1
    check_calibration_args(n_cal, (), max(workers, 1))
    out = ensure_out_dir(args.out)
    db = Path(args.db) if args.db else out / "db.npz"
    if args.db is None:  # learnt here: learn unless done, calibrate the methods missing
        if db.is_file():
            print(f"no --db given: using the database learnt before in {db}", file=sys.stderr)
        else:
            learn_into(db, seed=args.seed, objects=args.objects,
                       progress=not args.no_progress, workers=workers)
    trained = tuple(m for m in (*methods, *ablations) if m in verifier_methods())
    if args.db is None:
        calibrate = tuple(m for m in (*methods, *ablations) if m not in trained)
        ensure_calibrated(db, methods=(*calibrate, *((CANDIDATE_METHOD,) if trained else ())),
                          count=n_cal, learning_seed=args.seed, workers=workers,
                          progress=not args.no_progress)
        if trained and n_cal:
            ensure_verifiers(db, trained, learning_seed=args.seed, workers=workers,
                             progress=not args.no_progress)
    check_verifiers(db, trained)
    doc = run_table1(Table1Run(
        scenes_dir=args.scenes, out_dir=str(out), db_path=str(db), methods=methods,
        ablations=tuple(ablations), objects=args.objects, seed=args.seed,
        workers=args.workers, executor=args.executor, address=args.address,
        progress=not args.no_progress, score_only=args.score_only, detectors=detectors))
    if rec is not None:
        record_examples(rec, args.scenes, db, args.seed)
    for c, per in doc["conditions"].items():
        cells = "  ".join(f"{m}: F {v['f_measure']:.3f} (R {v['recall']:.3f} P "
                          f"{v['precision']:.3f})" for m, v in per.items())
        print(f"{c:17s} {cells}")
    print(f"wrote {out / 'table1.json'}, {out / 'table1.md'}, {out / 'detections.jsonl'} "
          f"and pr_<condition>.png")
    return 0
