"""Tracking while the light ramps (Figure 6): every tracker over the same rendered frames.

The sequence (``sweep.sequence``): the living room, the target object on the coffee table,
the rig about a metre away; the object carried along the table (``carry``) or the rig
panning across it (``pan``) while the lighting ramps from ``normal`` to ``dark`` (or
``different_colour``) and then holds the end lighting.

Every tracker -- ours (``proposed``), the colour-only particle filter, CamShift, MIL and,
where OpenCV's contrib build is installed, CSRT and KCF -- starts from the true box of
frame 0 and sees the same frames, rendered once each (frames are not kept). Scores are over
frames 1..N-1: success rate (IoU >= 0.5) and success-plot AUC for the whole sweep and for
its second, darker half.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from pfmf.detector.database import load_database
from pfmf.experiments import metrics, plots
from pfmf.experiments.peers import ParticleFilterTracker, available_peers
from pfmf.experiments.plugins import make_plugin_tracker
from pfmf.experiments.sweep.sequence import (
    PF_TRACKERS,
    SweepConfig,
    hold_frames,
    render_sequence,
    stream_seed,
)
from tqdm import tqdm

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import atomic_write_json


def make_trackers(names: Sequence[str], model, *, seed: int, observer=None,
                  plugins: Sequence[tuple[str, str]] = (), object_name: str | None = None,
                  pf_overrides: dict | None = None):
    """Name -> tracker (peer interface) for every available one, then the user trackers
    ``plugins`` ((name, package.module:factory) each, made with ``(object_name, seed)``),
    and the skip notices. ``pf_overrides``: configuration fields changed from the presets
    of the particle-filter trackers (``ParticleFilterTracker``)."""
    peer_names = tuple(n for n in names if n not in PF_TRACKERS)
    factories, notices = available_peers(peer_names)
    out = {}
    for n in names:
        if n in PF_TRACKERS:
            out[n] = ParticleFilterTracker(n, model, rng=stream_seed(seed, "tracker", n),
                                           observer=observer if n == "proposed" else None,
                                           overrides=pf_overrides)
        elif n in factories:
            out[n] = factories[n]()
    for name, path in plugins:
        out[name] = make_plugin_tracker(name, path, object_name=object_name, seed=seed)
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
                     "lost": bool(getattr(res, "lost", boxes[ours_name] is None)),
                     "template_fit": getattr(res, "template_ncc", None)})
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
    """The model of ``obj`` in the database at ``db_path`` (UnknownNameError listing them)."""
    db = load_database(db_path)
    if obj not in db:
        raise UnknownNameError(f"object of the database {db_path}", obj, db)
    return db[obj]


def run_sweep(cfg: SweepConfig, out_dir: str, db_path: str, *, observer=None,
              progress: bool = True) -> dict:
    """Render and track the sweep; write sweep.json, sweep.png, success.png; -> the doc."""
    model = load_model(db_path, cfg.object)
    trackers, notices = make_trackers(cfg.trackers, model, seed=cfg.seed, observer=observer,
                                      plugins=cfg.plugins, object_name=cfg.object)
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
    if cfg.plugins:
        doc["plugins"] = dict(cfg.plugins)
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
