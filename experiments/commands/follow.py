"""``pfmf follow``: a robot head follows a moving target, driven by each tracker in turn
(closed loop), beside the oracle and still-head bounds; ``--sweep`` over objects."""

from __future__ import annotations

import argparse
from pathlib import Path

from pfmf.experiments.commands.sweep import ensure_database
from pfmf.experiments.executor.records import ensure_out_dir
from pfmf.experiments.follow.control import DEFAULT_GAIN
from pfmf.experiments.follow.run import (
    DEFAULT_HEADS,
    HEADS,
    ContactSheet,
    check_heads,
    check_plugins,
    needs_database,
    run_episode_heads,
    run_sweep,
    write_follow,
)
from pfmf.experiments.recording.episode import eye_beside
from pfmf.experiments.recording.observer import RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.scenes.catalogue import OBJECT_NAMES
from pfmf.scenes.episode import LIGHT_PROGRAMMES, MOTIONS, ROBOT_XY, ROBOT_YAW_DEG, Episode
from tqdm import tqdm

from pfmf.errors import InputError, UnknownNameError

HELP = ("closed loop: a robot head follows a carried, rolled or pushed object, each tracker "
        "driving its own run of the same episode, beside an oracle and a still head")


def _names(text: str) -> tuple[str, ...]:
    return tuple(t for t in (s.strip() for s in text.split(",")) if t)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--object", default=None, help="target object (see pfmf objects)")
    parser.add_argument("--objects", type=_names, default=None, metavar="A,B",
                        help="with --sweep: these objects (default all 18)")
    parser.add_argument("--sweep", action="store_true",
                        help="run every object (or --objects) and write a table; resumable")
    parser.add_argument("--motion", default="carry",
                        help=f"target motion: {', '.join(MOTIONS)} (default carry)")
    parser.add_argument("--light", default="fade_dark",
                        help=f"lighting programme: {', '.join(LIGHT_PROGRAMMES)} "
                             "(default fade_dark)")
    parser.add_argument("--ticks", type=int, default=120,
                        help="control ticks of the episode (default 120)")
    parser.add_argument("--tick", type=float, default=0.1, metavar="S",
                        help="simulated seconds per control tick (default 0.1: 10 Hz)")
    parser.add_argument("--latency", type=int, default=0, metavar="N",
                        help="ticks between a capture and its command (default 0)")
    parser.add_argument("--gain", type=float, default=DEFAULT_GAIN,
                        help=f"visual servo gain, 1/s (default {DEFAULT_GAIN:g})")
    parser.add_argument("--no-ego-motion", dest="ego_motion", action="store_false",
                        help="do not tell the trackers how the image moved because the head "
                             "turned (default: trackers with the hook are told; "
                             "docs/results/follow.md)")
    parser.add_argument("--diffusion", type=float, default=None, metavar="PX",
                        help="the particle-filter heads' per-frame diffusion, pixels "
                             "(tracker.diffusion_px; default: their presets', as in pfmf "
                             "sweep; docs/results/follow.md)")
    parser.add_argument("--still-share", type=float, default=None, metavar="F",
                        help="the particle-filter heads' share of particles predicted without "
                             "the box motion, in [0, 1] (tracker.still_share; default: their "
                             "presets', 0; docs/results/follow.md)")
    parser.add_argument("--trackers", type=_names, default=DEFAULT_HEADS, metavar="T,T",
                        help=f"heads, each its own run (default {','.join(DEFAULT_HEADS)}; "
                             f"valid: {','.join(HEADS)})")
    parser.add_argument("--tracker", action="append", default=None,
                        metavar="[NAME=]PACKAGE.MODULE:FACTORY",
                        help="your own tracker driving its own run through the visual servo "
                             "beside the heads and scored like them, made by "
                             "FACTORY(object_name, seed) (repeatable or a comma list; named "
                             "NAME or the path; the current directory is on the import path; "
                             "docs/plugins.md), e.g. examples.template_tracker:make")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--db", metavar="DB.npz", default=None,
                        help="object database (default: learn the targets into OUT/db.npz)")
    parser.add_argument("--quality", default="fast", help="render quality preset (default fast)")
    parser.add_argument("--log-every", type=int, default=1, metavar="N",
                        help="with --rrd/--connect: record every N-th tick's images, point "
                             "cloud and tracker (default 1; the robots, the target and the "
                             "plots every tick)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check(args) -> tuple[tuple[str, ...], tuple[str, ...], tuple[tuple[str, str], ...]]:
    if args.motion not in MOTIONS:
        raise UnknownNameError("motion", args.motion, MOTIONS)
    if args.light not in LIGHT_PROGRAMMES:
        raise UnknownNameError("light programme", args.light, LIGHT_PROGRAMMES)
    heads = check_heads(args.trackers)
    if args.sweep:
        objects = args.objects or OBJECT_NAMES
    elif args.object is None:
        raise InputError("give --object NAME (or --sweep)")
    else:
        objects = (args.object,)
    for o in objects:
        if o not in OBJECT_NAMES:
            raise UnknownNameError("object", o, OBJECT_NAMES)
    if args.latency < 0:
        raise InputError(f"--latency must be >= 0 ticks, got {args.latency}")
    if args.diffusion is not None and not args.diffusion > 0:
        raise InputError(f"--diffusion must be > 0 pixels, got {args.diffusion}")
    if args.still_share is not None and not 0 <= args.still_share <= 1:
        raise InputError(f"--still-share must be in [0, 1], got {args.still_share}")
    if args.gain <= 0:
        raise InputError(f"--gain must be > 0, got {args.gain}")
    if args.sweep and (args.rrd is not None or args.connect is not None):
        raise InputError("--rrd / --connect record one episode: give --object NAME "
                         "instead of --sweep")
    if args.log_every < 1:
        raise InputError(f"--log-every must be >= 1, got {args.log_every}")
    plugins = check_plugins(args.tracker, object_name=objects[0], seed=args.seed)
    return heads, tuple(objects), plugins


def run(args: argparse.Namespace) -> int:
    heads, objects, plugins = _check(args)
    # an episode's own checks (ticks, tick length) before any work
    for o in objects:
        Episode(o, motion=args.motion, light=args.light, ticks=args.ticks, tick_s=args.tick)
    out = ensure_out_dir(args.out)
    db = (ensure_database(args.db, out, objects, args.seed, not args.no_progress)
          if needs_database(heads) else args.db)
    if args.sweep:
        doc = run_sweep(objects, motion=args.motion, light=args.light, ticks=args.ticks,
                        heads=heads, out=out, db_path=db, seed=args.seed,
                        latency=args.latency, gain=args.gain, quality=args.quality,
                        tick_s=args.tick, plugins=plugins, ego_motion=args.ego_motion,
                        diffusion_px=args.diffusion,
                        still_share=args.still_share)
        for n, m in doc["mean"].items():
            print(f"{n:12s} mean in view {m['in_view']:.3f} centred {m['centred']:.3f}")
        print(f"wrote {out / 'follow_sweep.json'}, {out / 'follow_sweep.md'}")
        return 0
    episode = Episode(objects[0], motion=args.motion, light=args.light, ticks=args.ticks,
                      tick_s=args.tick)
    rec = open_recording(args, application_id="pfmf_follow")
    observer = (RerunObserver(rec, log_every=args.log_every, frame_s=episode.tick_s)
                if rec is not None else None)
    sheet = ContactSheet(every=max(1, args.ticks // 18))
    bar = tqdm(total=args.ticks * (len(heads) + len(plugins)), unit="tick", desc="follow",
               disable=args.no_progress, dynamic_ncols=True)
    try:
        doc = run_episode_heads(episode, heads, db_path=db, seed=args.seed,
                                latency=args.latency, gain=args.gain, quality=args.quality,
                                observer=observer, sheet=sheet, progress=bar,
                                plugins=plugins, ego_motion=args.ego_motion,
                                diffusion_px=args.diffusion, still_share=args.still_share)
        if observer is not None:
            observer.send_blueprint(objects=[episode.object],
                                    follow_heads=[*heads, *(n for n, _ in plugins)],
                                    follow_eye=eye_beside(ROBOT_XY, ROBOT_YAW_DEG))
    finally:
        bar.close()
        close_recording(rec)
    paths = write_follow(doc, Path(out), sheet)
    for name, r in doc["runs"].items():
        s = r["summary"]
        print(f"{name:12s} in view {s['in_view']:.3f} centred {s['centred']:.3f} "
              f"pan err {s['pan_error_deg']:.2f} tilt err {s['tilt_error_deg']:.2f} deg")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
