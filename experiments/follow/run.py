"""``pfmf follow`` runs: every head drives its own run of the same episode; the figures per
head, follow.json, follow.md, the angle-error plot, the success plot and a contact sheet of
the first head's frames; and the sweep over objects, one record per object written as it
finishes (a killed sweep resumes where it stopped).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from pfmf.experiments import metrics, plots
from pfmf.experiments.executor.records import RecordWriter, check_run_file, read_records
from pfmf.experiments.follow.control import DEFAULT_GAIN
from pfmf.experiments.follow.loop import (
    BOUNDS,
    CENTRED_DEG,
    Loop,
    controller_for,
    shared_tightness,
    summarise_run,
)
from pfmf.experiments.follow.stage import EpisodeWorld
from pfmf.experiments.peers import PEER_NAMES
from pfmf.experiments.plugins import make_plugin_tracker, parse_specs
from pfmf.experiments.recording.episode import EpisodeRecording
from pfmf.experiments.sweep.sequence import PF_TRACKERS
from pfmf.experiments.sweep.tracking import load_model, make_trackers
from pfmf.scenes.episode import Episode

from pfmf.errors import InputError, UnknownNameError
from pfmf.fileio import atomic_write_bytes, atomic_write_json, atomic_write_text

HEADS: tuple[str, ...] = PF_TRACKERS + PEER_NAMES + BOUNDS
"""Every head ``--trackers`` accepts."""
DEFAULT_HEADS: tuple[str, ...] = ("proposed", "colour_only", "mil", "camshift", "oracle",
                                  "still")
_FIELDS = ("in_view", "centred", "pan_error_deg", "tilt_error_deg", "auc", "tightness",
           "tightness_shared", "lost_events", "refound_events", "ticks_until_lost")


def check_heads(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` if every one is a known head (UnknownNameError naming the valid ones)."""
    if not names:
        raise InputError(f"--trackers names no head; valid: {', '.join(HEADS)}")
    for n in names:
        if n not in HEADS:
            raise UnknownNameError("tracker", n, HEADS)
    return tuple(names)


def check_plugins(values: Sequence[str] | None, *, object_name: str, seed: int) -> tuple[tuple[str, str], ...]:
    """The ``--tracker`` plugins as (name, path), refused when a name is a built-in head
    (``HEADS``); each is loaded and made once here so that a bad one fails before any
    learning or rendering."""
    plugins = parse_specs(values, kind="tracker", reserved=HEADS)
    for name, path in plugins:
        make_plugin_tracker(name, path, object_name=object_name, seed=seed)
    return plugins


def needs_database(names: Sequence[str]) -> bool:
    """Whether any head is one of the particle-filter trackers (they need the model)."""
    return any(n in PF_TRACKERS for n in names)


class ContactSheet:
    """Thumbnails of every ``every``-th frame with the head's box (green) and the true box
    (white), laid out in a grid."""

    def __init__(self, every: int, width: int = 256):
        self.every, self.width, self.tiles = max(1, every), width, []

    def __call__(self, k, frame, row) -> None:
        if k % self.every:
            return
        img = frame.colour.copy()
        for b, col in ((row["gt_box"], (255, 255, 255)), (row["box"], (0, 220, 0))):
            if b is not None:
                x, y, w, h = (int(round(v)) for v in b)
                cv2.rectangle(img, (x, y), (x + w, y + h), col, 3)
        s = self.width / img.shape[1]
        img = cv2.resize(img, (self.width, int(round(img.shape[0] * s))),
                         interpolation=cv2.INTER_AREA)
        cv2.putText(img, f"t {row['t']:.1f}s  err {row['error_deg']:.1f} deg", (4, 14),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1, cv2.LINE_AA)
        self.tiles.append(img)

    def png(self, cols: int = 6) -> bytes:
        h, w = self.tiles[0].shape[:2]
        rows = -(-len(self.tiles) // cols)
        sheet = np.zeros((rows * h, cols * w, 3), np.uint8)
        for i, tile in enumerate(self.tiles):
            r, c = divmod(i, cols)
            sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = tile
        ok, buf = cv2.imencode(".png", sheet)
        if not ok:
            raise InputError("the contact sheet cannot be encoded as PNG")
        return buf.tobytes()


def run_episode_heads(episode: Episode, heads: Sequence[str], *, db_path: str | None,
                      seed: int = 0, latency: int = 0, gain: float = DEFAULT_GAIN,
                      quality: str = "fast", observer=None, sheet: ContactSheet | None = None,
                      progress=None, plugins: Sequence[tuple[str, str]] = (),
                      ego_motion: bool = True, diffusion_px: float | None = None,
                      still_share: float | None = None) -> dict:
    """Every head's run of ``episode`` -> {"episode", "runs": {head: {"summary", "ticks"}}};
    then each of ``plugins`` ((name, package.module:factory), made with ``(object, seed)``)
    drives its own run through the visual servo, under its name. ``ego_motion``: trackers
    with the hook are told the head's own image motion (``follow.loop``). ``diffusion_px``:
    the particle filters' per-frame diffusion (``tracker.diffusion_px``, pixels) in place
    of their presets' (None: the presets'); ``still_share`` likewise their share of particles
    predicted without the box motion (``tracker.still_share``).

    ``observer`` (a ``recording.observer.RerunObserver``) logs the first head's frames and
    (the proposed tracker's) steps, and every head's robot, frame, box and angles and the
    target's path (``recording.episode``)."""
    settings = loop_settings(diffusion_px, still_share)
    pf_overrides = {f"tracker.{k}": v for k, v in settings.items()} or None
    heads = check_heads(heads)
    plugins = tuple(plugins)
    model = load_model(db_path, episode.object) if needs_database(heads) else None
    ew = EpisodeWorld(episode, quality=quality)
    loop = Loop(ew)
    K = loop.rig.K["ccd_left"]
    episode_rec = (EpisodeRecording(observer, ew.world.model, ew.world.desc)
                   if observer is not None else None)
    runs = {}
    try:
        for i, name in enumerate((*heads, *(n for n, _ in plugins))):
            tracker = None
            if i >= len(heads):
                tracker = make_plugin_tracker(name, dict(plugins)[name],
                                              object_name=episode.object, seed=seed)
            elif name not in BOUNDS:
                made, notices = make_trackers((name,), model, seed=seed, pf_overrides=pf_overrides,
                                              observer=observer if i == 0 else None)
                if name not in made:
                    raise InputError("; ".join(notices) or f"tracker {name!r} is not available")
                tracker = made[name]
            ctrl = controller_for(name, K, gain=gain, tick_s=episode.tick_s, latency=latency)

            def on_capture(k, frame):
                observer.log_frame(frame, frame_index=k, light_level=loop.levels[k])

            def on_tick(k, frame, row, first=(i == 0), tr=tracker, name=name):
                if first and sheet is not None:
                    sheet(k, frame, row)
                if first and observer is not None:
                    if getattr(tr, "tracker", None) is not None:
                        observer.log_tracker(tr.tracker, frame.colour, frame_index=k)
                if episode_rec is not None:
                    neck = ew.world.neck_state()
                    episode_rec.log_tick(name, k, frame, row, ew.world.link_poses(),
                                         (neck.pan_rate_rad_s, neck.tilt_rate_rad_s))
                if progress is not None:
                    progress.update(1)

            rows = loop.run(name, tracker, ctrl, seed=seed, latency=latency,
                            ego_motion=ego_motion, on_tick=on_tick,
                            on_capture=on_capture if i == 0 and observer is not None else None)
            runs[name] = {"summary": summarise_run(rows, name), "ticks": rows}
    finally:
        loop.close()
    trackers = {n: [r["iou"] for r in run["ticks"][1:]] for n, run in runs.items()
                if n not in BOUNDS}
    for n, v in shared_tightness(trackers).items():
        runs[n]["summary"]["tightness_shared"] = v
    return {"episode": {"object": episode.object, "motion": episode.motion,
                        "light": episode.light, "ticks": episode.ticks,
                        "tick_s": episode.tick_s},
            "seed": seed, "latency": latency, "gain": gain, "quality": quality,
            "ego_motion": bool(ego_motion), **settings,
            "centred_deg": CENTRED_DEG, "runs": runs,
            **({"plugins": dict(plugins)} if plugins else {})}


_SETTING_TEXT = {"diffusion_px": "particle-filter diffusion {:g} px",
                 "still_share": "particle-filter still share {:g}"}
"""How each of ``loop_settings``' fields reads in the reports."""


def loop_settings(diffusion_px: float | None, still_share: float | None) -> dict:
    """The particle filters' settings the loop changes from their presets, by
    ``tracker`` field name (``diffusion_px``, ``still_share``); those left None are not
    changed and not named."""
    given = dict(zip(_SETTING_TEXT, (diffusion_px, still_share), strict=True))
    return {k: float(v) for k, v in given.items() if v is not None}


def settings_text(doc: dict) -> str:
    """", particle-filter diffusion 20 px, particle-filter still share 0.5" for the
    settings ``doc`` names (``loop_settings``); empty when it names none."""
    return "".join(", " + text.format(doc[k]) for k, text in _SETTING_TEXT.items()
                   if doc.get(k) is not None)


def _cell(v) -> str:
    if v is None:
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def follow_markdown(doc: dict) -> str:
    """The per-head table of one episode."""
    ep = doc["episode"]
    lines = [f"# Follow: {ep['object']}, {ep['motion']}, {ep['light']}", "",
             f"{ep['ticks']} ticks of {ep['tick_s']} s, seed {doc['seed']}, latency "
             f"{doc['latency']} ticks, gain {doc['gain']}/s, ego-motion "
             f"{'on' if doc.get('ego_motion') else 'off'}" + settings_text(doc)
             + ". In view: any target pixel; "
             f"centred: within {doc['centred_deg']} deg of the optical axis; errors: mean "
             "absolute angle of the true target from the axis; AUC: IoU success plot over "
             "ticks 1..N-1; tight: mean IoU over the ticks where the box overlaps the true "
             "box; shared: the same over the ticks where every tracker's box does (the "
             "bounds aside); until lost: first tick of 10 lost in a row (- never).", "",
             "| head | in view | centred | pan err deg | tilt err deg | AUC | tight | shared "
             "| lost | re-found | until lost |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, run in doc["runs"].items():
        s = run["summary"]
        lines.append(f"| {name} | " + " | ".join(_cell(s.get(f)) for f in _FIELDS) + " |")
    return "\n".join(lines) + "\n"


def write_follow(doc: dict, out: Path, sheet: ContactSheet | None = None) -> list[Path]:
    """follow.json, follow.md, follow.png (angle error, light level), success.png and
    (with ``sheet``) contact.png in ``out``."""
    ep = doc["episode"]
    atomic_write_json(out / "follow.json", doc)
    atomic_write_text(out / "follow.md", follow_markdown(doc))
    first = next(iter(doc["runs"].values()))["ticks"]
    title = f"{ep['object']}: {ep['motion']}, {ep['light'].replace('_', ' ')}"
    plots.follow_figure(out / "follow.png", t=[r["t"] for r in first],
                        light_level=[r["light_level"] for r in first],
                        errors={n: [r["error_deg"] for r in run["ticks"]]
                                for n, run in doc["runs"].items()},
                        centred_deg=doc["centred_deg"], title=title)
    curves = {}
    for n, run in doc["runs"].items():
        if n == "still":
            continue
        ious = [r["iou"] for r in run["ticks"][1:]]
        thr, s = metrics.success_curve(ious)
        curves[n] = (thr, s, metrics.success_auc(ious))
    plots.success_plot(out / "success.png", curves, title=f"success plot ({title})")
    paths = [out / f for f in ("follow.json", "follow.md", "follow.png", "success.png")]
    if sheet is not None and sheet.tiles:
        atomic_write_bytes(out / "contact.png", sheet.png())
        paths.append(out / "contact.png")
    return paths


# --- the sweep over objects --------------------------------------------------------------------

RECORDS = "follow_records.jsonl"


def run_sweep(objects: Sequence[str], *, motion: str, light: str, ticks: int,
              heads: Sequence[str], out: Path, db_path: str | None, seed: int = 0,
              latency: int = 0, gain: float = DEFAULT_GAIN, quality: str = "fast",
              tick_s: float = 0.1, log=print,
              plugins: Sequence[tuple[str, str]] = (), ego_motion: bool = True,
              diffusion_px: float | None = None, still_share: float | None = None) -> dict:
    """Every object's episode with every head (and each of ``plugins`` after them, under
    its name); one record per object appended to OUT/follow_records.jsonl as it finishes
    (objects already there are not redone), then follow_sweep.json and follow_sweep.md (per
    object and head: in view, centred)."""
    heads = check_heads(heads)
    plugins = tuple(plugins)
    episodes = [Episode(o, motion=motion, light=light, ticks=ticks, tick_s=tick_s)
                for o in objects]
    run = {"motion": motion, "light": light, "ticks": ticks, "tick_s": tick_s,
           "heads": list(heads) + [n for n, _ in plugins], "seed": seed, "latency": latency,
           "gain": gain, "quality": quality, "ego_motion": bool(ego_motion),
           **loop_settings(diffusion_px, still_share),
           **({"plugins": dict(plugins)} if plugins else {})}
    check_run_file(out, run)
    path = out / RECORDS
    done, valid = read_records(path, required=("object", "summaries"))
    have = {r["object"] for r in done}
    with RecordWriter(path, valid) as writer:
        for ep in episodes:
            if ep.object in have:
                continue
            doc = run_episode_heads(ep, heads, db_path=db_path, seed=seed, latency=latency,
                                    gain=gain, quality=quality, plugins=plugins,
                                    ego_motion=ego_motion, diffusion_px=diffusion_px,
                                    still_share=still_share)
            rec = {"object": ep.object,
                   "summaries": {n: r["summary"] for n, r in doc["runs"].items()}}
            writer.write([rec])
            done.append(rec)
            have.add(ep.object)
            log(f"{ep.object}: " + "  ".join(
                f"{n} {s['in_view']:.2f}/{s['centred']:.2f}" for n, s in rec["summaries"].items()))
    order = {o: i for i, o in enumerate(objects)}
    done = sorted((r for r in done if r["object"] in order), key=lambda r: order[r["object"]])
    mean = {n: {f: float(np.mean([r["summaries"][n][f] for r in done]))
                for f in ("in_view", "centred", "pan_error_deg", "tilt_error_deg")}
            for n in run["heads"]}
    for n in run["heads"]:  # over the objects the head held at some tick
        for f in ("tightness", "tightness_shared"):
            v = [t for r in done if (t := r["summaries"][n].get(f)) is not None]
            mean[n][f] = float(np.mean(v)) if v else None
    doc = {**run, "objects": done, "mean": mean}
    atomic_write_json(out / "follow_sweep.json", doc)
    atomic_write_text(out / "follow_sweep.md", sweep_markdown(doc))
    return doc


def sweep_markdown(doc: dict) -> str:
    """Per object and head: share of ticks in view / centred; the mean row last."""
    heads = doc["heads"]
    lines = [f"# Follow sweep: {doc['motion']}, {doc['light']}", "",
             f"{doc['ticks']} ticks of {doc['tick_s']} s, seed {doc['seed']}, ego-motion "
             f"{'on' if doc.get('ego_motion') else 'off'}" + settings_text(doc)
             + "; each cell: "
             "in view / centred (share of ticks).", "",
             "| object | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for r in doc["objects"]:
        lines.append(f"| {r['object']} | " + " | ".join(
            f"{r['summaries'][n]['in_view']:.2f} / {r['summaries'][n]['centred']:.2f}"
            for n in heads) + " |")
    lines.append("| **mean** | " + " | ".join(
        f"{doc['mean'][n]['in_view']:.2f} / {doc['mean'][n]['centred']:.2f}" for n in heads)
        + " |")
    lines.append("| tightness (mean IoU where the box overlaps the true box) | " + " | ".join(
        _cell(doc["mean"][n].get("tightness")) for n in heads) + " |")
    lines.append("| tightness on the ticks every tracker holds | " + " | ".join(
        _cell(doc["mean"][n].get("tightness_shared")) for n in heads) + " |")
    return "\n".join(lines) + "\n"
