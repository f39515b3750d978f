"""``pfmf track``: the tracker through a folder of RGB-D frames, from a given first box."""

from __future__ import annotations

import argparse
import json

import numpy as np
import rerun as rr
from pfmf.detector.config import preset
from pfmf.detector.frame_input import check_frame
from pfmf.detector.model import build_object_model
from pfmf.detector.track import Tracker
from pfmf.experiments.recording.observer import CCD, RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.experiments.rgbd_folder import RgbdFolder

from pfmf.errors import InputError

HELP = "track a box through a folder of RGB-D frames (--json: one box per frame)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", required=True, metavar="DIR",
                        help="RGB-D folder: rgb/ + depth/ + param.txt (Princeton raw format) "
                             "or rendered frame directories")
    parser.add_argument("--box", default=None, metavar="X,Y,W,H",
                        help="target box in the first frame, pixels (default: the folder's "
                             "init.txt)")
    parser.add_argument("--method", default="proposed", metavar="METHOD",
                        help="proposed (default), colour (= colour_only), or an ablation preset")
    parser.add_argument("--json", action="store_true",
                        help='print a JSON list of {"frame", "box", "weights", "score", '
                             '"lost", "refound", "template_fit"}')


def parse_box(text: str) -> tuple[int, int, int, int]:
    """``"X,Y,W,H"`` -> integer box; raises InputError saying the expected form."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != 4 or not all(np.isfinite(vals)) or vals[2] <= 0 or vals[3] <= 0:
        raise InputError(f"--box must be X,Y,W,H with W, H > 0 (pixels), got {text!r}")
    return tuple(int(round(v)) for v in vals)


def target_model(frame, box_xywh, *, name: str = "target"):
    """The tracker's model: learned from the first frame, the whole box as the object."""
    x, y, w, h = box_xywh
    depth = np.asarray(frame.depth, dtype=np.float32)
    H, W = depth.shape
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
    if x1 <= x0 or y1 <= y0:
        raise InputError(f"box {box_xywh} lies outside the {W} x {H} first frame")
    mask = np.zeros((H, W), dtype=bool)
    mask[y0:y1, x0:x1] = True
    z = depth[mask]
    z = z[np.isfinite(z)]
    if z.size == 0:
        raise InputError(f"box {box_xywh} has no valid depth in the first frame: the tracker "
                         "sizes its window from depth")
    return build_object_model(name, [(np.asarray(frame.colour), depth, mask,
                                      np.asarray(frame.K, dtype=np.float64),
                                      float(np.median(z)))])


def run(args: argparse.Namespace) -> int:
    config = preset(args.method)
    folder = RgbdFolder(args.frames)
    if args.box is not None:
        box = parse_box(args.box)
    elif folder.init_box_xywh is not None:
        box = tuple(int(round(v)) for v in folder.init_box_xywh)
    else:
        raise InputError(f"--box X,Y,W,H is required: {args.frames} has no init.txt")
    rec = open_recording(args, application_id="pfmf-track")  # bad --rrd fails here
    first = folder.frame(0)
    _, depth, _ = check_frame(first)
    model = target_model(first, box)
    observer = None
    if rec is not None:
        observer = RerunObserver(rec)
    h, w = depth.shape
    tracker = Tracker(model, box, config=config, rng=np.random.default_rng(args.seed),
                      width=w, height=h, observer=observer)
    out = []
    try:
        for i, name in enumerate(folder.names):
            frame = first if i == 0 else folder.frame(i)
            if observer is not None:
                _log_frame(observer, rec, frame, i)
            r = tracker.step(frame)
            if observer is not None:
                observer.log_tracker(tracker, frame.colour, frame_index=i)
            out.append({"frame": name,
                        "box": None if r.box_xywh is None else [int(v) for v in r.box_xywh],
                        "weights": {k: round(float(v), 6) for k, v in r.weights.items()},
                        "score": round(float(r.score), 6), "lost": bool(r.lost),
                        "refound": bool(r.refound),
                        "template_fit": None if r.template_ncc is None
                        else round(r.template_ncc, 6)})
            if not args.json:
                b = "lost" if r.box_xywh is None else " ".join(f"{v:4d}" for v in r.box_xywh)
                wt = " ".join(f"{k} {v:.2f}" for k, v in r.weights.items())
                extra = "  re-found" if r.refound else ""
                print(f"frame {name:>6s}  box {b}  score {r.score:.3f}  weights {wt}{extra}")
        if observer is not None:
            observer.send_blueprint()
    finally:
        if rec is not None:
            close_recording(rec)
    if args.json:
        print(json.dumps(out))
    return 0


def _log_frame(observer, rec, frame, index: int) -> None:
    """Rig frames go through the observer; a plain RGB-D frame logs its colour and depth."""
    if hasattr(frame, "cameras"):
        observer.log_frame(frame, frame_index=index)
        return
    rec.set_time("frame", sequence=index)
    rec.log(f"{CCD}/colour", rr.Image(frame.colour, color_model="BGR"))
    rec.log(f"{CCD}/depth", rr.DepthImage(frame.depth, meter=1.0))
