"""A rerun recording of a search episode (``pfmf search --rrd``): per tick the rig frame
(``RerunObserver.log_frame``: images, depth, point cloud, rig pose, true boxes), the base's
path so far in 3D (``world/search/path``), the candidates' 3D points
(``world/search/candidates``), the frame's detections on the colour image
(``world/rig/ccd_left/detections``), and the decision as text (``search/decision``) and
as a scalar (``plots/decision``: 0 scan, 1 drive, 2 approach, 3 confirm, 4 centre, 5 stop,
6 not here, -1 other); the room once, static.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
from pfmf.experiments.recording.observer import CCD, RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.experiments.search.run import EpisodeTask, run_episode

MODES = ("scan", "drive", "approach", "confirm", "centre", "stop", "not_here")


def episode_logger(observer: RerunObserver, lens_height_m: float):
    """The ``on_tick`` of ``run_episode`` that logs one tick to ``observer``'s stream."""
    rec = observer.rec
    path: list = []
    state = {"room": False}

    def on_tick(k, frame, row, policy, episode) -> None:
        if not state["room"]:
            observer.log_world(episode.stage.desc)
            state["room"] = True
        observer.log_frame(frame, frame_index=k)
        path.append([row["x"], row["y"], 0.02])
        rec.log("world/search/path", rr.LineStrips3D([np.array(path)], colors=[(40, 90, 200)],
                                                     radii=0.015))
        cands = getattr(policy, "candidates", None) or []
        if cands:
            rec.log("world/search/candidates", rr.Points3D(
                np.array([c["point"] for c in cands]), radii=0.04, colors=[(230, 120, 0)],
                labels=[f"{c['score']:.2f} x{c['hits']}" for c in cands]))
        else:
            rec.log("world/search/candidates", rr.Clear(recursive=False))
        dets = getattr(policy, "detections", None) or []
        if dets:
            rec.log(f"{CCD}/detections", rr.Boxes2D(
                array=np.array([d[0] for d in dets], float), array_format=rr.Box2DFormat.XYWH,
                labels=[f"{d[1]:.2f}" for d in dets], colors=[(255, 60, 60)]))
        else:
            rec.log(f"{CCD}/detections", rr.Clear(recursive=False))
        mode = row["mode"]
        rec.log("search/decision", rr.TextLog(f"tick {k}: {mode}"))
        rec.log("plots/decision", rr.Scalars(float(MODES.index(mode) if mode in MODES else -1)))

    return on_tick


def record_first_episode(args, obj: str, condition: str, *, db_path: str, out: Path,
                         absent: bool = False) -> Path | None:
    """Run episode 0 of ``obj`` in ``condition`` in this process into the recording of
    ``args`` (``--rrd`` / ``--connect``); its record is not kept (the run does it again)."""
    rec = open_recording(args, application_id="pfmf_search")
    if rec is None:
        return None
    try:
        obs = RerunObserver(rec)
        task = EpisodeTask(seed=int(args.seed), object=obj, condition=condition, index=0,
                           present=not absent, detector=args.detector, policy=args.policy,
                           db_path=str(db_path), ticks=int(args.ticks), tick_s=float(args.tick),
                           quality=args.quality, out_dir="")
        run_episode(task, on_tick=episode_logger(obs, 1.2))
        obs.send_blueprint(objects=[obj])
    finally:
        close_recording(rec)
    return Path(args.rrd) if getattr(args, "rrd", None) else None
