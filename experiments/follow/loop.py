"""The closed loop: per control tick, capture a rig frame at the current joint state, let the
head's method give a box (or None), turn it into neck rates, advance physics one tick.

A head is a method of finding the target and a controller. Methods: a tracker with the
peer interface (``init(frame, box)``, ``update(frame) -> box | None``), started on the first
frame from the true box; ``oracle`` (the true box from the segmentation) and ``still``
(no box, the head never moves) are the bounds. With ``latency`` ticks, the command made
from a frame takes effect that many ticks later (zero rates until then). Every run of an
episode sees the same sensor noise (the render stream depends on the seed alone) and the
same target motion and light; only the head differs. (``cv2.TrackerMIL`` repeats only its
first run in a process: see ``experiments.peers.OpenCVTrackerPeer``.)

Ego-motion (``ego_motion``, on by default): before each ``update`` a tracker that has the
optional hook ``note_camera_motion(H)`` is told how the image moved because the head
turned since its previous frame: ``H`` is the pure-rotation homography of the reference
CCD between the two captures' poses (``detector.ego_motion.rotation_homography``), the
joint state the loop itself drove. Trackers without the hook are updated as before.

Per tick the true target is scored in the frame's reference (left) CCD: in view (any
pixel in the segmentation), its angular offset from the optical axis (pan and tilt
components, degrees), centred (within ``CENTRED_DEG``), the box's IoU with the true box.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
from pfmf.detector.ego_motion import rotation_homography
from pfmf.experiments import metrics
from pfmf.experiments.follow.control import StillHead, VisualServo, angular_offset
from pfmf.experiments.follow.stage import INSTANCE, EpisodeWorld
from pfmf.experiments.sweep.sequence import gt_box, stream_seed
from pfmf.scenes.episode import light_programme
from pfmf.sim.rig import SensorRig

from pfmf.errors import InputError

BOUNDS: tuple[str, ...] = ("oracle", "still")
"""Heads that are bounds, not trackers."""
CENTRED_DEG = 5.0
"""A target within this angle of the optical axis is centred, degrees."""
LOST_RUN = 10
"""Ticks lost in a row that end a follow (``ticks_until_lost``, the environment's end)."""


def target_offset_deg(frame, p_world) -> tuple[float, float, float]:
    """(pan, tilt, total) angular offset of world point ``p_world`` from the optical axis
    of the frame's reference CCD, degrees (pan positive right, tilt positive down)."""
    T = frame.T_world_ccd
    p = T[:3, :3].T @ (np.asarray(p_world, float) - T[:3, 3])
    ex, ey = angular_offset(p)
    total = math.degrees(math.atan2(math.hypot(p[0], p[1]), p[2]))
    return math.degrees(ex), math.degrees(ey), total


def _box(b) -> list[float] | None:
    return None if b is None else [float(v) for v in b]


class Loop:
    """Runs heads through one episode world; ``rig`` renders it (kept across runs)."""

    def __init__(self, ew: EpisodeWorld):
        self.ew = ew
        self.rig = SensorRig(ew.world)
        self.lightings, self.levels = light_programme(ew.episode.light, ew.world.desc.lamps,
                                                      ew.episode.ticks)

    def close(self) -> None:
        self.rig.close()

    def run(self, name: str, tracker, controller, *, seed: int, latency: int = 0,
            ego_motion: bool = True, on_tick: Callable | None = None,
            on_capture: Callable | None = None) -> list[dict]:
        """One run of the episode with head ``name`` (a tracker, or None for a bound) ->
        one record per tick. ``on_capture(k, frame)`` sees every frame before the head
        does, ``on_tick(k, frame, row)`` after (before its command takes effect).
        ``ego_motion``: tell a tracker with ``note_camera_motion`` the head's own image
        motion before each update."""
        if int(latency) != latency or latency < 0:
            raise InputError(f"latency must be an integer >= 0 ticks, got {latency!r}")
        ew, world = self.ew, self.ew.world
        ew.reset()
        controller.reset()
        rng = stream_seed(seed, "render")
        pending: deque = deque()
        hook = getattr(tracker, "note_camera_motion", None) if ego_motion else None
        prev_pose = None
        rows = []
        for k in range(ew.episode.ticks):
            t = ew.time
            frame = self.rig.capture(rng, time=t, lighting=self.lightings[k])
            if on_capture is not None:
                on_capture(k, frame)
            gt = gt_box(frame.segmentation, INSTANCE)
            if k == 0:
                if gt is None:
                    raise InputError(f"the target {ew.episode.object!r} is not in view at the "
                                     f"start of the episode")
                if tracker is not None:
                    tracker.init(frame, gt)
                    if getattr(tracker, "steps_on_first_frame", False):
                        tracker.update(frame)
                box = gt
            elif name == "oracle":
                box = gt
            elif tracker is None:
                box = None
            else:
                if hook is not None:
                    hook(rotation_homography(frame.K, prev_pose, frame.T_world_ccd))
                box = tracker.update(frame)
            prev_pose = frame.T_world_ccd
            cmd = controller.command(frame, box, t)
            if latency:
                pending.append(cmd)
                cmd = pending.popleft() if len(pending) > latency else (0.0, 0.0)
            neck = world.neck_state()
            pan_e, tilt_e, err = target_offset_deg(frame, ew.target_position())
            iou = metrics.iou(box, gt) if (gt is not None and box is not None) else (
                0.0 if gt is not None else float("nan"))
            row = {"tick": k, "t": round(t, 6), "light_level": self.levels[k],
                   "in_view": gt is not None, "centred": bool(gt is not None
                                                              and err <= CENTRED_DEG),
                   "pan_error_deg": pan_e, "tilt_error_deg": tilt_e, "error_deg": err,
                   "pan_deg": math.degrees(neck.pan_rad), "tilt_deg": math.degrees(neck.tilt_rad),
                   "pan_cmd_deg_s": math.degrees(cmd[0]), "tilt_cmd_deg_s": math.degrees(cmd[1]),
                   "box": _box(box), "gt_box": _box(gt), "iou": iou,
                   "target": [float(v) for v in ew.target_position()]}
            rows.append(row)
            if on_tick is not None:
                on_tick(k, frame, row)
            world.command_neck(*cmd)
            ew.advance()
        return rows


def lost_flags(rows: list[dict], name: str) -> np.ndarray:
    """Per tick: the head has lost the target (not in view, or, for a tracker, its box
    missing or off the true box)."""
    out = []
    for r in rows:
        if not r["in_view"]:
            out.append(True)
        elif name in BOUNDS:
            out.append(False)
        else:
            out.append(r["box"] is None or not r["iou"] > 0.0)
    return np.array(out, bool)


def summarise_run(rows: list[dict], name: str) -> dict:
    """The follow figures of one run (see the module docstring and docs/results/follow.md)."""
    in_view = np.array([r["in_view"] for r in rows])
    centred = np.array([r["centred"] for r in rows])
    pan = np.abs([r["pan_error_deg"] for r in rows])
    tilt = np.abs([r["tilt_error_deg"] for r in rows])
    lost = lost_flags(rows, name)
    events = int(np.sum(lost[1:] & ~lost[:-1]))
    refound = int(np.sum(~lost[1:] & lost[:-1]))
    until = None
    run = 0
    for k, flag in enumerate(lost):
        run = run + 1 if flag else 0
        if run == LOST_RUN:
            until = k - LOST_RUN + 1
            break
    ious = [r["iou"] for r in rows[1:]]
    return {"ticks": len(rows), "in_view": float(in_view.mean()),
            "centred": float(centred.mean()),
            "pan_error_deg": float(pan.mean()), "tilt_error_deg": float(tilt.mean()),
            "auc": None if name == "still" else metrics.success_auc(ious),
            "tightness": None if name == "still" else metrics.tightness(ious),
            "lost_events": events, "refound_events": refound,
            "ticks_until_lost": until}


def shared_tightness(ious: dict[str, list]) -> dict[str, float | None]:
    """Head -> mean IoU over the ticks where every head of ``ious`` (head -> IoU per tick,
    NaN without a true box) overlaps the true box: the heads' tightness on the same ticks,
    so that a head that loses the target early is not scored on the easy part alone; None
    for all when no tick is held by every head."""
    x = {n: np.asarray(v, dtype=np.float64) for n, v in ious.items()}
    if not x:
        return {}
    held = np.logical_and.reduce([np.isfinite(v) & (v > 0) for v in x.values()])
    if not held.any():
        return {n: None for n in x}
    return {n: float(v[held].mean()) for n, v in x.items()}


def controller_for(name: str, K, *, gain: float, tick_s: float, latency: int):
    """The controller of head ``name``: a still head for ``still``, else the visual servo
    (prediction lead: the tick and the latency)."""
    if name == "still":
        return StillHead()
    return VisualServo(K, gain=gain, lead_s=tick_s * (1 + latency))
