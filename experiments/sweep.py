"""Lighting sweeps: tracking while the light ramps (Figure 6), and detection at fixed levels.

The sequence: the living room, the target object on the coffee table, the rig about a metre
away. Motion ``carry``: the object is carried to and fro along the table (one sinusoidal
cycle over the sweep, at most ~1 cm per frame, turning to and fro by 20 degrees about its
vertical axis, its front towards the rig); ``pan``: the object stands still (turning by
11 degrees) and the rig pans across it. The lighting ramps linearly
from ``normal`` to ``dark`` (or ``different_colour``) over the frames (``sim.lighting.ramp``)
and then stays at the end lighting for the last ``hold`` frames (default a sixth), so that
the dark end of the summary's weights, and part of the dark half, is the end lighting
itself rather than the last steps of the ramp.
Ground truth is the tight box of the target's pixels in the segmentation.

Every tracker -- ours (``proposed``), the colour-only particle filter, CamShift, MIL and,
where OpenCV's contrib build is installed, CSRT and KCF -- starts from the true box of
frame 0 and sees the same frames, rendered once each (frames are not kept). Scores are over
frames 1..N-1: success rate (IoU >= 0.5) and success-plot AUC for the whole sweep and for
its second, darker half.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from detector.errors import InputError, UnknownNameError
from experiments import metrics

TARGETS = ("dark", "different_colour")
MOTIONS = ("carry", "pan")
PF_TRACKERS = ("proposed", "colour_only")
DEFAULT_TRACKERS = ("proposed", "colour_only", "camshift", "mil", "csrt", "kcf")
#: the sweep's stage: the coffee table seen from about a metre east of it
TABLE_CENTRE = (-0.75, 0.0)
RIG_EYE = (0.25, 0.0, 1.05)
#: yaw that turns the catalogue objects' body y axis (the front of the boxes) to the rig
BASE_YAW = np.pi / 2
INSTANCE = 1


@dataclass(frozen=True)
class SweepConfig:
    """One lighting sweep."""

    object: str
    """Target object (catalogue name)."""
    frames: int
    """Frames in the sequence (count, >= 2)."""
    to: str = "dark"
    """Lighting at the end of the ramp: ``dark`` or ``different_colour``."""
    motion: str = "carry"
    """``carry`` (object moves along the table) or ``pan`` (the rig pans)."""
    trackers: tuple[str, ...] = DEFAULT_TRACKERS
    """Trackers run side by side (ours first)."""
    seed: int = 0
    """Seed of the sensor noise and of every tracker's random stream."""
    quality: str = "fast"
    """Render quality preset of ``sim.world``."""
    hold: int | None = None
    """Frames at the end lighting after the ramp (count, >= 0; the ramp takes the others).
    None: a sixth of the frames (``default_hold``), so that the dark end is frames at the
    end lighting and not the last steps of the ramp."""

    def __post_init__(self) -> None:
        from scenes.catalogue import OBJECT_NAMES

        if self.object not in OBJECT_NAMES:
            raise UnknownNameError("object", self.object, OBJECT_NAMES)
        if int(self.frames) != self.frames or self.frames < 2:
            raise InputError(f"--frames must be an integer >= 2, got {self.frames!r}")
        if self.to not in TARGETS:
            raise UnknownNameError("sweep end lighting", self.to, TARGETS)
        if self.hold is not None and (int(self.hold) != self.hold or not
                                      0 <= self.hold <= self.frames - 2):
            raise InputError(f"--hold must be an integer from 0 to frames - 2 = "
                             f"{self.frames - 2} (the ramp needs 2 frames), got {self.hold!r}")
        if self.motion not in MOTIONS:
            raise UnknownNameError("motion", self.motion, MOTIONS)
        from experiments.peers import PEER_NAMES

        for t in self.trackers:
            if t not in PF_TRACKERS + PEER_NAMES:
                raise UnknownNameError("tracker", t, PF_TRACKERS + PEER_NAMES)


def default_hold(frames: int) -> int:
    """Frames held at the end lighting when ``SweepConfig.hold`` is None: a sixth."""
    return max(0, min(frames // 6, frames - 2))


def hold_frames(cfg: SweepConfig) -> int:
    """The sweep's frames at the end lighting (``SweepConfig.hold`` or its default)."""
    return default_hold(cfg.frames) if cfg.hold is None else int(cfg.hold)


# --- the stage -------------------------------------------------------------------------------

def object_path(n: int, motion: str) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the object's (x, y) on the table (n, 2) metres and yaw (n,) radians."""
    t = np.arange(n) / max(n - 1, 1)
    if motion == "pan":
        xy = np.tile(np.asarray(TABLE_CENTRE, float), (n, 1))
        return xy, BASE_YAW + 0.2 * np.sin(2 * np.pi * t)
    amp = min(0.28, 0.009 * max(n - 1, 1) / (2 * np.pi))  # <= 9 mm per frame
    xy = np.c_[np.full(n, TABLE_CENTRE[0]), TABLE_CENTRE[1] + amp * np.sin(2 * np.pi * t)]
    return xy, BASE_YAW + 0.35 * np.sin(2 * np.pi * t)


def rig_path(n: int, motion: str) -> np.ndarray:
    """Per frame the rig pose T_world_rig (n, 4, 4): fixed (carry) or panning (pan)."""
    from scenes.viewpoints import look_at

    t = np.arange(n) / max(n - 1, 1)
    swing = 0.18 * np.sin(2 * np.pi * t) if motion == "pan" else np.zeros(n)
    return np.stack([look_at(RIG_EYE, (TABLE_CENTRE[0], TABLE_CENTRE[1] + s, 0.5))
                     for s in swing])


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


def gt_box(segmentation: np.ndarray, instance: int) -> tuple[float, float, float, float] | None:
    """Tight (x, y, w, h) box of ``instance`` in the segmentation (None when not seen)."""
    ys, xs = np.nonzero(np.asarray(segmentation) == instance)
    if xs.size == 0:
        return None
    x0, y0 = int(xs.min()), int(ys.min())
    return float(x0), float(y0), float(xs.max() + 1 - x0), float(ys.max() + 1 - y0)


@dataclass(frozen=True, eq=False)
class SweepFrame:
    """One rendered frame of a sequence with what scoring needs."""

    t: int
    """Frame index."""
    frame: object
    """The ``sim.frame.Frame``."""
    light_level: float
    """Light level (1 = normal)."""
    gt_box: tuple[float, float, float, float] | None
    """True box of the target, pixels (None when not visible)."""


def build_stage(obj: str, *, quality: str):
    """The compiled world (living room + target on the coffee table) and its lamps."""
    from scenes.catalogue import get_object
    from scenes.room import living_room, supports_of
    from sim.rig import RigConfig
    from sim.world import build_world

    room = living_room()
    table = next(s for s in supports_of(room) if s.name == "coffee_table")
    asset = get_object(obj)
    z = table.z - float(asset.rest_height_m) + 0.002
    frag = asset.world_fragment(INSTANCE, (TABLE_CENTRE[0], TABLE_CENTRE[1], z),
                                yaw_quat(BASE_YAW))
    desc = room.merged(frag, name=f"sweep_{obj}")
    world = build_world(desc, rig=RigConfig(), T_world_rig=rig_path(1, "carry")[0],
                        quality=quality)
    return world, desc.lamps, z


def lighting_schedule(lamps, to: str, n: int, *, levels: Sequence[float] | None = None,
                      hold: int = 0):
    """(lightings, light levels): the ramp normal -> ``to`` over ``n - hold`` frames, then
    ``hold`` frames at ``to``; or, with ``levels``, normal scaled to each level."""
    from sim import lighting as L

    normal = L.preset("normal", lamps)
    if levels is not None:
        seq = [normal.scaled(float(v), name=f"level {v:g}") for v in levels]
    else:
        if not 0 <= hold <= max(n - 2, 0):
            raise InputError(f"hold must be in [0, {max(n - 2, 0)}] frames (the ramp needs 2 "
                             f"of the {n}), got {hold}")
        end = L.preset(to, lamps)
        seq = L.ramp(normal, end, n - hold) + [end] * hold
    return seq, [float(L.light_level(x, reference=normal)) for x in seq]


def render_sequence(cfg: SweepConfig, rng: np.random.Generator, *,
                    lightings=None, n: int | None = None) -> Iterator[SweepFrame]:
    """Render the sweep's frames one at a time (nothing is kept)."""
    from sim import lighting as L
    from sim.rig import SensorRig

    n = cfg.frames if n is None else n
    world, lamps, z = build_stage(cfg.object, quality=cfg.quality)
    if lightings is None:
        hold = hold_frames(cfg) if n == cfg.frames else default_hold(n)
        lightings, levels = lighting_schedule(lamps, cfg.to, n, hold=hold)
    else:
        normal = L.preset("normal", lamps)
        levels = [float(L.light_level(x, reference=normal)) for x in lightings]
    xy, yaw = object_path(n, cfg.motion)
    rigs = rig_path(n, cfg.motion)
    rig = SensorRig(world, world.rig)
    body = f"{cfg.object}_{INSTANCE}"
    for k in range(n):
        world.set_body_pose(body, (xy[k, 0], xy[k, 1], z), yaw_quat(yaw[k]))
        world.set_rig_pose(rigs[k])
        L.apply(world.model, lightings[k % len(lightings)])
        frame = rig.capture(rng)
        yield SweepFrame(k, frame, levels[k % len(levels)], gt_box(frame.segmentation, INSTANCE))


# --- tracking ---------------------------------------------------------------------------------

def stream_seed(seed: int, *names: str) -> np.random.Generator:
    """A random stream from the run seed and names alone (order of trackers irrelevant)."""
    import zlib

    words = [int(seed) & 0xFFFFFFFF, int(seed) >> 32] + [zlib.crc32(s.encode()) for s in names]
    return np.random.default_rng(np.random.SeedSequence(words))


def make_trackers(names: Sequence[str], model, *, seed: int, observer=None):
    """Name -> tracker (peer interface) for every available one, and the skip notices."""
    from experiments.peers import ParticleFilterTracker, available_peers

    peer_names = tuple(n for n in names if n not in PF_TRACKERS)
    factories, notices = available_peers(peer_names)
    out = {}
    for n in names:
        if n in PF_TRACKERS:
            out[n] = ParticleFilterTracker(n, model, rng=stream_seed(seed, "tracker", n),
                                           observer=observer if n == "proposed" else None)
        elif n in factories:
            out[n] = factories[n]()
    return out, notices


def _box(b) -> list[float] | None:
    return None if b is None else [float(v) for v in b]


def track_frames(frames, trackers: dict, *, observer=None, progress=None) -> dict:
    """Run every tracker over the frames -> {"frames": [...ours], "peers": {name: ...}}.

    Trackers start from frame 0's true box; ours is also stepped on frame 0 (so its weights
    exist there), every peer's frame-0 box is its initial box."""
    ours_name = next(iter(trackers))
    rows: list[dict] = []
    peers = {n: {"box": [], "iou": []} for n in trackers if n != ours_name}
    for sf in frames:
        if observer is not None:
            observer.log_frame(sf.frame, frame_index=sf.t, light_level=sf.light_level)
        boxes = {}
        if sf.t == 0:
            if sf.gt_box is None:
                raise InputError("the target is not visible in the first frame of the sweep")
            for n, tr in trackers.items():
                tr.init(sf.frame, sf.gt_box)
                boxes[n] = sf.gt_box
        for n, tr in trackers.items():
            if sf.t > 0 or getattr(tr, "steps_on_first_frame", False):
                boxes[n] = tr.update(sf.frame)
        ours = trackers[ours_name]
        if observer is not None and getattr(ours, "tracker", None) is not None:
            observer.log_tracker(ours.tracker, sf.frame.colour, frame_index=sf.t)
        gt = sf.gt_box
        iou = {n: (metrics.iou(b, gt) if gt is not None else float("nan"))
               for n, b in boxes.items()}
        res = getattr(ours, "last", None)
        weights = dict(res.weights) if res is not None else {}
        rows.append({"t": sf.t, "light_level": sf.light_level,
                     "weights": {f: float(weights.get(f, 0.0)) for f in
                                 ("colour", "texture", "depth")},
                     "box": _box(boxes[ours_name]), "gt_box": _box(gt),
                     "iou": iou[ours_name], "score": float(getattr(res, "score", 0.0)),
                     "lost": bool(getattr(res, "lost", boxes[ours_name] is None))})
        for n in peers:
            peers[n]["box"].append(_box(boxes[n]))
            peers[n]["iou"].append(iou[n])
        if progress is not None:
            progress.update(1)
    return {"tracker": ours_name, "frames": rows, "peers": peers}


def ahead(ours: Mapping, peer: Mapping) -> bool:
    """Whether tracking summary ``ours`` is ahead of ``peer``'s: a higher success rate, or
    the same success rate and a higher success-plot AUC (the tie-break that matters once
    both track every frame)."""
    if ours["success_rate"] != peer["success_rate"]:
        return bool(ours["success_rate"] > peer["success_rate"])
    return bool(ours["auc"] > peer["auc"])


def summarise(doc: dict, *, notices: Sequence[str] = ()) -> dict:
    """Success rate and AUC per tracker (whole sweep, dark half), and the weight figures."""
    rows = doc["frames"]
    n = len(rows)
    half = n // 2
    series = {doc["tracker"]: [r["iou"] for r in rows]}
    series.update({k: v["iou"] for k, v in doc["peers"].items()})
    trackers = {k: {"all": metrics.tracking_summary(v[1:]),
                    "dark_half": metrics.tracking_summary(v[max(half, 1):])}
                for k, v in series.items()}
    w = {f: np.array([r["weights"][f] for r in rows]) for f in ("colour", "texture", "depth")}
    k = max(1, n // 10)
    # the dark end: the frames held at the end lighting, else (no hold) the last tenth
    k_end = int(doc.get("hold") or 0) or k
    colour_start, colour_end = float(w["colour"][:k].mean()), float(w["colour"][-k_end:].mean())
    ours = trackers[doc["tracker"]]["dark_half"]
    behind = sorted(kk for kk, v in trackers.items()
                    if kk != doc["tracker"] and not ahead(ours, v["dark_half"]))
    return {
        "trackers": trackers,
        "weights": {"colour_start": colour_start, "colour_end": colour_end,
                    "colour_ratio": colour_end / colour_start if colour_start > 0 else 0.0,
                    "depth_min": float(w["depth"].min()),
                    "texture_start": float(w["texture"][:k].mean()),
                    "texture_end": float(w["texture"][-k_end:].mean()),
                    "end_frames": f"{n - k_end}..{n - 1}",
                    "end_held": bool(doc.get("hold")),
                    "start_frames": f"0..{k - 1}"},
        "ahead_of_every_peer_dark_half": not behind,
        "not_ahead_dark_half": behind,
        "skipped": list(notices),
        "scored_frames": "1..N-1 (frame 0 initialises every tracker); dark half: "
                         f"frames {max(half, 1)}..{n - 1}",
    }


# --- whole runs ------------------------------------------------------------------------------

def load_model(db_path: str, obj: str):
    from detector.database import load_database

    db = load_database(db_path)
    if obj not in db:
        raise UnknownNameError(f"object of the database {db_path}", obj, db)
    return db[obj]


def run_sweep(cfg: SweepConfig, out_dir: str, db_path: str, *, observer=None,
              progress: bool = True) -> dict:
    """Render and track the sweep; write sweep.json, sweep.png, success.png; -> the doc."""
    from pathlib import Path

    from tqdm import tqdm

    from experiments import plots
    from scenes.fileio import atomic_write_json

    model = load_model(db_path, cfg.object)
    trackers, notices = make_trackers(cfg.trackers, model, seed=cfg.seed, observer=observer)
    for msg in notices:
        print(f"pfmf sweep: {msg}", flush=True)
    bar = tqdm(total=cfg.frames, unit="frame", desc="sweep", disable=not progress,
               dynamic_ncols=True)
    try:
        doc = track_frames(render_sequence(cfg, stream_seed(cfg.seed, "render")), trackers,
                           observer=observer, progress=bar)
    finally:
        bar.close()
    doc.update({"object": cfg.object, "from": "normal", "to": cfg.to, "motion": cfg.motion,
                "seed": cfg.seed, "quality": cfg.quality, "hold": hold_frames(cfg)})
    doc["summary"] = summarise(doc, notices=notices)
    out = Path(out_dir)
    atomic_write_json(out / "sweep.json", doc)
    rows = doc["frames"]
    t = [r["t"] for r in rows]
    ious = {doc["tracker"]: [r["iou"] for r in rows]}
    ious.update({k: v["iou"] for k, v in doc["peers"].items()})
    plots.sweep_figure(out / "sweep.png", t=t, light_level=[r["light_level"] for r in rows],
                       weights={f: [r["weights"][f] for r in rows]
                                for f in ("colour", "texture", "depth")},
                       ious=ious, title=f"{cfg.object}: normal -> {cfg.to.replace('_', ' ')}, "
                                        f"{cfg.motion}")
    curves = {}
    for k, v in ious.items():
        thr, s = metrics.success_curve(v[1:])
        curves[k] = (thr, s, metrics.success_auc(v[1:]))
    plots.success_plot(out / "success.png", curves, title=f"success plot ({cfg.object})")
    return doc


@dataclass(frozen=True)
class LevelTask:
    """Detection at one fixed light level (one work item)."""

    config: SweepConfig
    """The sweep (object, motion, seed)."""
    level: float
    """Light level (normal lighting scaled by it)."""
    db_path: str
    """Object database (.npz)."""
    frames: int
    """Frames rendered at this level (positions along the path)."""
    methods: tuple[str, ...] = PF_TRACKERS
    """Detection methods scored."""


def run_level_task(task: LevelTask) -> dict:
    """Render the level's frames, detect the target with each method, count (a worker)."""
    from detector.config import preset
    from detector.database import load_database
    from detector.detect import detect, select_models

    cfg = task.config
    db = load_database(task.db_path)
    (model,) = select_models(db, [cfg.object])  # an unknown name lists the database's
    rivals = list(db.values())  # the other objects of the database check each detection
    _, lamps, _ = build_stage(cfg.object, quality=cfg.quality)
    lightings, _ = lighting_schedule(lamps, cfg.to, 1, levels=[task.level])
    counts = {m: metrics.Counts() for m in task.methods}
    seq = render_sequence(cfg, stream_seed(cfg.seed, "level", f"{task.level:.6g}"),
                          lightings=lightings, n=task.frames)
    for sf in seq:
        gt = np.zeros((0, 4)) if sf.gt_box is None else np.asarray([sf.gt_box])
        for m in task.methods:
            rng = stream_seed(cfg.seed, "level", f"{task.level:.6g}", m, str(sf.t))
            dets, _ = detect(sf.frame, model, config=preset(m), rng=rng, rivals=rivals)
            c, _ = metrics.score_query([d.box_xywh for d in dets], [d.score for d in dets], gt)
            counts[m] = counts[m] + c
    return {"level": float(task.level), "seed": cfg.seed, "object": cfg.object,
            "frames": task.frames, "counts": {m: c.to_dict() for m, c in counts.items()}}


def run_levels(cfg: SweepConfig, levels: Sequence[float], out_dir: str, db_path: str, *,
               frames_per_level: int = 4, workers: int = 1, executor: str = "local",
               progress: bool = True) -> dict:
    """Detection F per fixed light level; resumable through levels.jsonl; -> levels.json."""
    from pathlib import Path

    from tqdm import tqdm

    from experiments import plots
    from experiments.executor import RecordWriter, make_executor, read_records
    from scenes.fileio import atomic_write_json

    if not levels or any(not (0 <= float(v) <= 4) for v in levels):
        raise InputError(f"--levels must be light levels in [0, 4], got {list(levels)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "levels.jsonl"
    recs, valid = read_records(path, ("level", "seed", "object", "frames", "counts"))
    key = {(r["level"], r["seed"], r["object"], r["frames"]) for r in recs}
    todo = [LevelTask(cfg, float(v), str(Path(db_path).resolve()), frames_per_level)
            for v in levels if (float(v), cfg.seed, cfg.object, frames_per_level) not in key]
    ex = make_executor(executor, workers=workers)
    bar = tqdm(total=len(levels), initial=len(levels) - len(todo), unit="level",
               desc="levels", disable=not progress)
    try:
        with RecordWriter(path, valid) as w:
            for _, rec in ex.map_unordered(run_level_task, todo):
                w.write([rec])
                bar.update(1)
    finally:
        bar.close()
    recs, _ = read_records(path)
    by = {r["level"]: r for r in recs if r["seed"] == cfg.seed and r["object"] == cfg.object
          and r["frames"] == frames_per_level}
    rows = [by[float(v)] for v in sorted(set(float(v) for v in levels), reverse=True)]
    doc = {"object": cfg.object, "seed": cfg.seed, "motion": cfg.motion,
           "frames_per_level": frames_per_level, "levels": rows}
    atomic_write_json(out / "levels.json", doc)
    methods = list(rows[0]["counts"])
    plots.level_figure(out / "levels.png", levels=[r["level"] for r in rows],
                       f_measure={m: [r["counts"][m]["f_measure"] for r in rows]
                                  for m in methods},
                       title=f"detection F against light level ({cfg.object})")
    return doc
