"""``pfmf detect``: every database object (or one) searched in one scene directory."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from pfmf.detector.calibration import calibrated, load_calibrations, room_banks
from pfmf.detector.config import METHOD_ALIASES, preset
from pfmf.detector.database import load_database
from pfmf.detector.detect import detect_many, select_models, suppress_across_objects
from pfmf.detector.extended import detect_extended, frame_evidence
from pfmf.detector.frame_input import check_frame, prepare_colour
from pfmf.detector.verifier import load_verifiers
from pfmf.experiments.recording.observer import RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.sim.io import read_frame

from pfmf.errors import FileFormatError, InputError

HELP = "detect database objects in one rendered scene directory (--json: machine-readable)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", required=True, metavar="DIR",
                        help="scene or frame directory (frame.json, colour.png, depth.png...)")
    parser.add_argument("--db", required=True, metavar="DB.npz",
                        help="object database written by pfmf learn")
    parser.add_argument("--object", metavar="NAME", default=None,
                        help="search only this object (default: every database object)")
    parser.add_argument("--method", default="proposed", metavar="METHOD",
                        help="proposed (default), colour (= colour_only), extended (ours: "
                             "the verifier and depth proposals; the database needs its "
                             "verifier) or an ablation preset: texture_only, depth_only, "
                             "fixed_weights, no_parts, fixed_scale, no_white_balance, "
                             "no_colour_smoothing, extended_no_<cue>, extended_normal_light, "
                             "extended_no_proposals")
    parser.add_argument("--json", action="store_true",
                        help='print a JSON list of {"object", "box": [x, y, w, h], "score"}')


def detections_json(dets) -> list[dict]:
    """Detections as plain data (the ``--json`` output)."""
    return [{"object": d.object, "box": [int(v) for v in d.box_xywh],
             "score": round(float(d.score), 6)} for d in dets]


def run(args: argparse.Namespace) -> int:
    config = preset(args.method)  # a bad method fails before anything is read
    scene = Path(args.scene)
    if not scene.is_dir():
        raise FileFormatError(scene, "scene directory not found")
    rec = open_recording(args, application_id="pfmf-detect")  # bad --rrd fails here
    db = load_database(args.db)
    # the database's per-object thresholds and room banks for this method, when it was
    # calibrated
    method = METHOD_ALIASES.get(args.method, args.method)
    if config.verifier.enabled:  # extended: the filter is calibrated as its own method
        method = config.verifier.calibration_of
        verifiers = load_verifiers(args.db)
        if config.verifier.name not in verifiers:
            raise InputError(f"method {args.method} needs the verifier "
                             f"{config.verifier.name!r}, which {args.db} lacks; train it with "
                             f"pfmf learn --methods {args.method}")
    cals = load_calibrations(args.db)
    config = calibrated(config, method, cals)
    models = select_models(db, None if args.object is None else [args.object])
    frame = read_frame(scene)
    check_frame(frame, need_depth=config.windows.depth_window)
    observer = None
    if rec is not None:
        observer = RerunObserver(rec)
        observer.log_frame(frame, frame_index=0,
                           prepared=prepare_colour(frame.colour, config))
    rng = np.random.default_rng(args.seed)
    try:
        # every object in lock-step: eq. 5 over the whole scene's particles (scene_weights),
        # each detection checked against every database object (rival_margin) and its
        # object's windows on the room in the calibration frames (room_margin), overlapping
        # boxes of different objects resolved by score (cross_object_iou)
        if config.verifier.enabled:  # extended: each object on its own, as Table 1 asks
            rooms, found = room_banks(method, cals), []
            evidence = frame_evidence(frame, config)
            for m in models:
                found += detect_extended(frame, m, verifiers[config.verifier.name],
                                         config=config, rng=rng, observer=observer,
                                         rivals=list(db.values()), room=rooms.get(m.name),
                                         evidence=evidence)[0]
            dets = suppress_across_objects(found, iou=config.candidates.cross_object_iou)
        else:
            dets, _ = detect_many(frame, models, config=config, rng=rng, observer=observer,
                                  rivals=list(db.values()), rooms=room_banks(method, cals))
        if observer is not None:
            observer.send_blueprint()
    finally:
        if rec is not None:
            close_recording(rec)
    if args.json:
        print(json.dumps(detections_json(dets)))
    else:
        if not dets:
            print(f"no detection ({len(models)} object(s) searched, method {args.method})")
        for d in dets:
            x, y, w, h = d.box_xywh
            print(f"{d.object:<20s} box {x:4d} {y:4d} {w:4d} {h:4d}  score {d.score:.3f}")
    sys.stdout.flush()
    return 0
