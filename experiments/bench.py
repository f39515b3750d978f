"""``pfmf bench``: what a run costs, measured side by side in one process (medians of repeats).

- rig frame (``SensorRig.capture``: three renders, two segmentation passes, noise, mosaic,
  registration) vs the bare ``mujoco.Renderer`` calls of its five render passes, and vs the
  three colour and depth renders alone;
- per-frame feature precompute, and 500 windows' histograms batched vs a plain loop
  (``cv2.calcHist`` / ``np.bincount`` / ``features.hod_window`` per window);
- a detection query of each method (``extended`` with ``--db``'s verifier, or one of the
  same shape on random weights: the query costs the same); a tracking step of ours (proposed,
  colour only, extended) vs ``cv2.TrackerMIL`` and
  CamShift updates on the same frames;
- Table-1 throughput: object queries per second on one core (precompute shared per scene);
- growth: detection time against particle count and image size;
- memory: peak RSS before and after a soak of ``--soak-frames`` rendered, tracked frames;
- the closed loop of ``pfmf follow`` on one core, fast preset: one tick (capture, tracker
  step, servo, one tick of physics) vs capture + tracker step alone, and ticks per second of
  a whole episode run (``follow.loop.Loop.run``).

Frames come from the sweep's stage (the living room, the target on the coffee table); the
model is ``--db``'s, or one built from ten rendered views of the target at four scales.
"""

from __future__ import annotations

import pfmf.sim.gl  # noqa: F401  (chooses MuJoCo's offscreen backend before mujoco loads)

# isort: split
import os
import platform
import resource
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import cv2
import mujoco
import numpy as np
from pfmf.detector import cct
from pfmf.detector import features as F
from pfmf.detector.config import preset, with_overrides
from pfmf.detector.detect import detect
from pfmf.detector.extended import detect_extended
from pfmf.detector.frame_input import query_features
from pfmf.detector.learning_image import LearningImage
from pfmf.detector.model import build_object_model
from pfmf.detector.verifier import BACKGROUND, DESCRIPTOR_LEN, load_verifiers, train
from pfmf.detector.windows import histograms as W
from pfmf.detector.windows import sampling as window_sampling
from pfmf.experiments import peers
from pfmf.experiments.extended.training import VerifierTraining
from pfmf.experiments.follow.control import DEFAULT_GAIN
from pfmf.experiments.follow.loop import Loop, controller_for
from pfmf.experiments.follow.stage import INSTANCE, EpisodeWorld
from pfmf.experiments.report import markdown_table
from pfmf.experiments.sweep.sequence import (
    SweepConfig,
    build_stage,
    gt_box,
    lighting_schedule,
    render_sequence,
    stream_seed,
)
from pfmf.experiments.sweep.tracking import load_model, make_trackers, summarise, track_frames
from pfmf.scenes.episode import Episode
from pfmf.sim.rig import SensorRig

PARTICLES = (100, 200, 500, 1000, 2000)
SIZES = ((320, 240), (640, 480), (960, 720), (1280, 960))


@dataclass(frozen=True)
class BenchConfig:
    """What ``pfmf bench`` measures."""

    object: str = "coffee_mug"
    """Target object of the frames (catalogue name)."""
    repeats: int = 7
    """Repeats per figure (the median is reported), count."""
    soak_frames: int = 200
    """Frames of the memory soak, count (2000 for the long soak)."""
    db_path: str | None = None
    """Database to take the model from (None: build one from rendered views)."""
    seed: int = 0
    """Seed of the sensor noise and the filters."""
    ticks: int = 80
    """Closed-loop ticks: interleaved rounds of the tick figure, and the length of the
    episode whose ticks per second are reported (80 at 10 Hz: the whole carry), count."""


def median_ms(fn: Callable[[], object], repeats: int, *, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls after ``warmup`` calls, ms."""
    for _ in range(warmup):
        fn()
    t = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(t))


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MiB (Linux ru_maxrss is KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mb() -> float:
    """Current resident set size, MiB (from /proc; peak where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return peak_rss_mb()


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "opencv": cv2.__version__, "mujoco": mujoco.__version__,
            "platform": platform.platform()}


def resize_frame(frame, width: int, height: int):
    """The frame at another image size (colour area/linear, depth nearest, K scaled)."""
    sx, sy = width / frame.colour.shape[1], height / frame.colour.shape[0]
    interp = cv2.INTER_AREA if sx < 1 else cv2.INTER_LINEAR
    K = frame.K.copy()
    K[0] *= sx
    K[1] *= sy
    return replace(frame, colour=cv2.resize(frame.colour, (width, height), interpolation=interp),
                   depth=cv2.resize(frame.depth, (width, height),
                                    interpolation=cv2.INTER_NEAREST),
                   segmentation=cv2.resize(frame.segmentation, (width, height),
                                           interpolation=cv2.INTER_NEAREST), K=K)


def build_model(frames, name: str):
    """A model of ten views of the target at four scales, from rendered frames."""
    views = [LearningImage(f.frame.colour, f.frame.depth, f.frame.segmentation == 1, f.frame.K,
                           1.0, (float(k), 0.0)) for k, f in enumerate(frames)]
    return build_object_model(name, views, rescale_factors=(1.0, 0.8, 0.64, 0.5))


def interleaved_medians(fns: dict[str, Callable[[], object]], repeats: int, *,
                        warmup: int = 1) -> tuple[dict[str, float], dict[str, float]]:
    """(wall, CPU) median ms of each of ``fns``, called in turn ``repeats`` times after
    ``warmup`` rounds, so that a change of the machine's load hits all of them alike. CPU
    time counts this process's threads (the renderer's included)."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, repeats)):
        for k, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    med = {k: 1e3 * float(np.median(v)) for k, v in wall.items()}
    medc = {k: 1e3 * float(np.median(v)) for k, v in cpu.items()}
    return med, medc


def bench_rig(world, rig, repeats: int, rng) -> dict:
    """SensorRig.capture beside the bare ``mujoco.Renderer`` calls of the render passes
    it makes (left CCD colour and segmentation, right CCD colour, TOF depth and
    segmentation), and beside the three colour and depth renders alone; its two halves
    (``render_ideal``, ``sense``) apart. Interleaved repeats, wall and CPU medians, ms."""
    ccd, tof = world.rig.ccd, world.rig.tof
    r_ccd = mujoco.Renderer(world.model, ccd.height, ccd.width)
    r_tof = mujoco.Renderer(world.model, tof.height, tof.width)
    ids = world.camera_ids

    def colour_depth():
        for cam in ("ccd_left", "ccd_right"):
            r_ccd.update_scene(world.data, camera=ids[cam])
            r_ccd.render()
        r_tof.update_scene(world.data, camera=ids["tof"])
        r_tof.enable_depth_rendering()
        r_tof.render()
        r_tof.disable_depth_rendering()

    def bare():
        colour_depth()
        for r, cam in ((r_ccd, "ccd_left"), (r_tof, "tof")):
            r.update_scene(world.data, camera=ids[cam])
            r.enable_segmentation_rendering()
            r.render()
            r.disable_segmentation_rendering()

    holder = {}

    def ideal():
        holder["ideal"] = rig.render_ideal()

    fns = {"bare": bare, "colour_depth": colour_depth, "capture": lambda: rig.capture(rng),
           "ideal": ideal, "sense": lambda: rig.sense(holder["ideal"], rng=rng)}
    try:
        wall, cpu = interleaved_medians(fns, repeats)
    finally:
        r_ccd.close()
        r_tof.close()
    return {"capture_ms": wall["capture"], "bare_render_ms": wall["bare"],
            "ratio": wall["capture"] / wall["bare"],
            "colour_depth_render_ms": wall["colour_depth"],
            "ratio_colour_depth": wall["capture"] / wall["colour_depth"],
            "render_ideal_ms": wall["ideal"], "sense_ms": wall["sense"],
            "cpu_ms": cpu, "cpu_ratio": cpu["capture"] / cpu["bare"],
            "cpu_ratio_colour_depth": cpu["capture"] / cpu["colour_depth"]}


def bench_features(frame, model, repeats: int, rng, n_windows: int = 500) -> dict:
    """Precompute, and n windows' three histograms batched vs a per-window loop."""
    cfg = preset("proposed")
    ff = query_features(frame.colour, frame.depth, [model], cfg)[0]
    t_pre = median_ms(lambda: query_features(frame.colour, frame.depth, [model], cfg), repeats)
    h, w = frame.depth.shape
    side = int(np.clip(np.median(model.scales_px), 16, 160))
    xy = rng.integers(0, [w - side, h - side], (n_windows, 2))
    boxes = np.c_[xy, np.full((n_windows, 2), side)]
    ext, nd = model.depth_extent_m, model.n_depth_bins
    hsv = cv2.cvtColor(frame.colour, cv2.COLOR_BGR2HSV)

    def batched():
        return W.window_histograms(ff, boxes, depth_extent_m=ext, n_depth_bins=nd)

    def loop():
        for x, y, bw, bh in window_sampling.clip_boxes(boxes, ff.shape):
            cv2.calcHist([hsv[y:y + bh, x:x + bw]], [0, 1], None, [32, 10], [0, 180, 0, 256])
            np.bincount(ff.cct[y:y + bh, x:x + bw].ravel(), minlength=cct.N_CCT)
            F.hod_window(ff.depth_m[y:y + bh, x:x + bw], extent_m=ext, n_bins=nd)

    t_b = median_ms(batched, repeats)
    t_l = median_ms(loop, max(3, repeats // 2))
    return {"precompute_ms": t_pre, "windows": n_windows, "window_px": side,
            "batched_ms": t_b, "loop_ms": t_l, "speedup": t_l / t_b}


def bench_verifier(model, db_path: str | None, seed: int):
    """(verifier, where it came from): the database's ``extended`` verifier, or, without
    one, a verifier of the same shape fitted for one epoch on random descriptors (its query
    costs the same: the descriptor and the perceptron do not depend on the weights)."""
    if db_path:
        have = load_verifiers(db_path)
        if "extended" in have:
            return have["extended"], db_path
    rng = np.random.default_rng(seed)
    classes = (model.name, "other", BACKGROUND)
    x = rng.normal(size=(300, DESCRIPTOR_LEN)).astype(np.float32)
    y = [classes[i] for i in rng.integers(0, 3, 300)]
    st = VerifierTraining().settings
    return train(x, y, classes, seed=seed, settings=replace(st, epochs=1)), "random weights"


def bench_detect(frame, model, repeats: int, seed: int, *, particles=None,
                 verifier=None) -> dict:
    """One detection query per method (features shared, as Table 1 runs it, and for
    ``extended`` with ``verifier`` the frame's evidence, its verifier cues and depth
    proposals, made in the query), ms, interleaved."""
    ff = query_features(frame.colour, frame.depth, [model], preset("proposed"))[0]
    fns = {}
    for m in ("proposed", "colour_only", "extended"):  # they share their frame preparation
        if m == "extended" and verifier is None:
            continue
        cfg = (preset(m) if particles is None
               else with_overrides(preset(m), {"particles.n_particles": particles}))
        rng = np.random.default_rng(seed)
        if m == "extended":
            fns[m] = lambda c=cfg, r=rng: detect_extended(frame, model, verifier, config=c,
                                                          rng=r, features=ff)
        else:
            fns[m] = lambda c=cfg, r=rng: detect(frame, model, config=c, rng=r, features=ff)
    wall, _ = interleaved_medians(fns, repeats)
    return {f"{m}_ms": v for m, v in wall.items()}


def _faster_or_slower(time_ratio: float) -> str:
    """Our time / theirs as words: "2.0x faster" for a ratio of 0.5, "3.0x slower" for 3."""
    if time_ratio <= 1.0:
        return f"{1.0 / time_ratio:.1f}x faster"
    return f"{time_ratio:.1f}x slower"


def bench_track(frames, model, seed: int) -> dict:
    """Mean time per frame of a tracking step of ours and of two OpenCV peers, ms."""
    first = frames[0]
    out = {}
    trackers = {"proposed": peers.ParticleFilterTracker(
        "proposed", model, rng=np.random.default_rng(seed)),
        "colour_only": peers.ParticleFilterTracker(
        "colour_only", model, rng=np.random.default_rng(seed)),
        "extended": peers.ParticleFilterTracker(
        "extended", model, rng=np.random.default_rng(seed)),
        "mil": peers.available_peers(("mil",))[0]["mil"](), "camshift": peers.CamShiftPeer()}
    for name, tr in trackers.items():
        tr.init(first.frame, first.gt_box)
        t = []
        for sf in frames[1:]:
            t0 = time.perf_counter()
            tr.update(sf.frame)
            t.append(time.perf_counter() - t0)
        out[f"{name}_ms"] = 1e3 * float(np.median(t))
    out["extended_vs_proposed"] = out["extended_ms"] / out["proposed_ms"]
    out["proposed_vs_mil"] = out["proposed_ms"] / out["mil_ms"]
    out["proposed_vs_camshift"] = out["proposed_ms"] / out["camshift_ms"]
    return out


def bench_throughput(frame, model, seed: int, n_objects: int = 18) -> dict:
    """Table-1 object queries per second on one core (n queries on one frame, both methods,
    one precompute) -- what a scene costs a worker, reading the scene excluded."""
    t0 = time.perf_counter()
    ff = query_features(frame.colour, frame.depth, [model], preset("proposed"))[0]
    rng = np.random.default_rng(seed)
    for m in ("proposed", "colour_only"):
        for _ in range(n_objects):
            detect(frame, model, config=preset(m), rng=rng, features=ff)
    dt = time.perf_counter() - t0
    q = 2 * n_objects
    return {"queries": q, "seconds": dt, "queries_per_s": q / dt,
            "full_protocol_s_two_workers": 300 * q / (q / dt) / 2}


def bench_growth(frame, model, repeats: int, seed: int) -> dict:
    """Detection (proposed) time against particle count and image size, ms."""
    rows_p = []
    for n in PARTICLES:
        cfg = with_overrides(preset("proposed"), {"particles.n_particles": n})
        rng = np.random.default_rng(seed)
        rows_p.append({"particles": n, "ms": median_ms(
            lambda c=cfg, r=rng: detect(frame, model, config=c, rng=r), max(2, repeats // 2))})
    rows_s = []
    for w, h in SIZES:
        f = resize_frame(frame, w, h)
        rng = np.random.default_rng(seed)
        rows_s.append({"width": w, "height": h, "ms": median_ms(
            lambda f=f, r=rng: detect(f, model, config=preset("proposed"), rng=r),
            max(2, repeats // 2))})
    return {"particles": rows_p, "image_size": rows_s}


def soak(cfg: BenchConfig, model, frames: int) -> dict:
    """Render and track ``frames`` frames (ours + MIL + CamShift); RSS at start and end."""
    sc = SweepConfig(object=cfg.object, frames=frames, seed=cfg.seed,
                           trackers=("proposed", "mil", "camshift"))
    trackers, _ = make_trackers(sc.trackers, model, seed=cfg.seed)
    t0 = time.perf_counter()

    class _Probe:  # the RSS once the first frame is done (renderers and models allocated)
        start_mb: float | None = None

        def update(self, n: int) -> None:
            if self.start_mb is None:
                self.start_mb = current_rss_mb()

    probe = _Probe()
    doc = track_frames(render_sequence(sc, stream_seed(cfg.seed, "soak")),
                             trackers, progress=probe)
    return {"frames": frames, "seconds": time.perf_counter() - t0,
            "rss_start_mb": probe.start_mb, "rss_end_mb": current_rss_mb(),
            "peak_rss_mb": peak_rss_mb(),
            "success_rate": summarise(doc)["trackers"]["proposed"]["all"]["success_rate"]}


@contextmanager
def one_core() -> Iterator[int | None]:
    """Every thread of this process (and those it starts meanwhile) on one CPU, the first it
    may use; the affinity is put back after. Yields the CPU (None where affinity cannot be
    set)."""
    try:
        before = os.sched_getaffinity(0)
        cpu = min(before)
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except (AttributeError, OSError):
        yield None
        return
    for tid in tids:
        try:
            os.sched_setaffinity(tid, {cpu})
        except OSError:  # a thread that ended meanwhile
            pass
    try:
        yield cpu
    finally:
        for tid in (int(t) for t in os.listdir("/proc/self/task")):
            try:
                os.sched_setaffinity(tid, before)
            except OSError:
                pass


def bench_tick(make_tracker: Callable[[], object], obj: str, *, ticks: int, seed: int,
               head: str = "proposed", quality: str = "fast") -> dict:
    """The closed loop of ``pfmf follow`` (``obj`` carried, the light fading to dark), on
    one core: one tick (rig capture under the tick's lighting, tracker step, servo command,
    one tick of physics) beside capture + tracker step alone, interleaved over ``ticks``
    rounds (wall and CPU medians, ms; the tick's physics and servo parts apart); then
    ``Loop.run`` over a ``ticks``-tick episode with a fresh tracker, its ticks per second
    of wall and of CPU time. ``make_tracker()`` gives a fresh tracker (peer interface)."""
    episode = Episode(obj, motion="carry", light="fade_dark", ticks=max(2, ticks))
    with one_core() as cpu:
        ew = EpisodeWorld(episode, quality=quality)
        loop = Loop(ew)
        try:
            rng = stream_seed(seed, "render")
            ctrl = controller_for(head, loop.rig.K["ccd_left"], gain=DEFAULT_GAIN,
                                  tick_s=episode.tick_s, latency=0)
            tracker = make_tracker()
            done = [0]
            parts: dict[str, list[float]] = {"servo": [], "physics": []}

            def capture():
                k = min(done[0], len(loop.lightings) - 1)
                return loop.rig.capture(rng, time=ew.time, lighting=loop.lightings[k])

            def sense():
                tracker.update(capture())

            def tick():
                frame = capture()
                box = tracker.update(frame)
                t0 = time.perf_counter()
                ew.world.command_neck(*ctrl.command(frame, box, ew.time))
                t1 = time.perf_counter()
                ew.advance()
                parts["servo"].append(t1 - t0)
                parts["physics"].append(time.perf_counter() - t1)
                done[0] += 1

            first = capture()
            tracker.init(first, gt_box(first.segmentation, INSTANCE))
            wall, cpu_ms = interleaved_medians({"capture_track": sense, "tick": tick},
                                               max(1, ticks))
            t0, c0 = time.perf_counter(), time.process_time()
            rows = loop.run(head, make_tracker(), ctrl, seed=seed)
            loop_s, loop_cpu_s = time.perf_counter() - t0, time.process_time() - c0
        finally:
            loop.close()
    return {"object": obj, "motion": episode.motion, "light": episode.light, "head": head,
            "quality": quality, "cpu": cpu, "rounds": max(1, ticks),
            "tick_ms": wall["tick"], "capture_track_ms": wall["capture_track"],
            "ratio": wall["tick"] / wall["capture_track"],
            "servo_ms": 1e3 * float(np.median(parts["servo"])),
            "physics_ms": 1e3 * float(np.median(parts["physics"])),
            "cpu_ms": cpu_ms, "cpu_ratio": cpu_ms["tick"] / cpu_ms["capture_track"],
            "loop_ticks": len(rows), "loop_s": loop_s, "loop_cpu_s": loop_cpu_s,
            "ticks_per_s": len(rows) / loop_s, "ticks_per_cpu_s": len(rows) / loop_cpu_s}


def run_bench(cfg: BenchConfig, *, progress: Callable[[str], None] = print) -> dict:
    """Every figure of the module docstring -> the bench document."""
    rng = np.random.default_rng(cfg.seed)
    rss0 = current_rss_mb()
    sc = SweepConfig(object=cfg.object, frames=12, seed=cfg.seed, to="dark")
    progress("rendering the bench frames")
    world, lamps, _ = build_stage(cfg.object, quality=sc.quality)
    lights, _ = lighting_schedule(lamps, "dark", 1, levels=[1.0])
    frames = list(render_sequence(sc, rng, lightings=lights, n=12))
    model = (load_model(cfg.db_path, cfg.object) if cfg.db_path
             else build_model(frames[:10], cfg.object))
    frame = frames[0].frame
    doc: dict = {"machine": machine(), "object": cfg.object, "repeats": cfg.repeats,
                 "model": {"views": model.n_views, "scales": model.n_scales,
                           "parts": model.n_parts, "from": cfg.db_path or "rendered views"}}
    progress("rig")
    with SensorRig(world, world.rig) as rig:
        doc["rig"] = bench_rig(world, rig, cfg.repeats, rng)
    progress("features")
    doc["features"] = bench_features(frame, model, cfg.repeats, rng)
    progress("detection")
    verifier, source = bench_verifier(model, cfg.db_path, cfg.seed)
    doc["detect"] = bench_detect(frame, model, cfg.repeats, cfg.seed, verifier=verifier)
    doc["detect"]["extended_verifier"] = source
    progress("tracking")
    doc["track"] = bench_track(frames, model, cfg.seed)
    progress("Table-1 throughput")
    doc["table1"] = bench_throughput(frame, model, cfg.seed)
    progress("growth with particles and image size")
    doc["growth"] = bench_growth(frame, model, cfg.repeats, cfg.seed)
    progress(f"closed-loop tick: {cfg.ticks} ticks, one core")
    doc["tick"] = bench_tick(
        lambda: make_trackers(("proposed",), model, seed=cfg.seed)[0]["proposed"], cfg.object,
        ticks=cfg.ticks, seed=cfg.seed)
    if cfg.soak_frames > 0:
        progress(f"soak: {cfg.soak_frames} frames")
        doc["soak"] = soak(cfg, model, cfg.soak_frames)
    doc["rss_mb"] = {"start": rss0, "end": current_rss_mb(), "peak": peak_rss_mb()}
    return doc


def table(doc: dict) -> str:
    """The figures as a Markdown table (figure, ours, baseline, ratio)."""
    r, f, d, t, q = doc["rig"], doc["features"], doc["detect"], doc["track"], doc["table1"]
    rows = [
        ["rig frame (capture: 5 render passes, noise, mosaic, registration)",
         f"{r['capture_ms']:.1f} ms",
         f"its 5 bare mujoco.Renderer calls {r['bare_render_ms']:.1f} ms",
         f"{r['ratio']:.2f}x (CPU {r['cpu_ratio']:.2f}x)"],
        ["rig frame against colour + depth renders only", f"{r['capture_ms']:.1f} ms",
         f"3 bare renders (2 CCD colour, TOF depth) {r['colour_depth_render_ms']:.1f} ms",
         f"{r['ratio_colour_depth']:.2f}x (CPU {r['cpu_ratio_colour_depth']:.2f}x)"],
        ["rig sensor models (SensorRig.sense)", f"{r['sense_ms']:.1f} ms",
         f"its renders (render_ideal) {r['render_ideal_ms']:.1f} ms", "-"],
        ["feature precompute 640x480", f"{f['precompute_ms']:.1f} ms", "-", "-"],
        [f"{f['windows']} windows' histograms", f"{f['batched_ms']:.1f} ms",
         f"plain loop {f['loop_ms']:.1f} ms", f"{f['speedup']:.1f}x faster"],
        ["detection query, proposed", f"{d['proposed_ms']:.1f} ms",
         f"colour only {d['colour_only_ms']:.1f} ms",
         f"{d['proposed_ms'] / d['colour_only_ms']:.2f}x"],
        ["detection query, extended", f"{d['extended_ms']:.1f} ms",
         f"proposed {d['proposed_ms']:.1f} ms", f"{d['extended_ms'] / d['proposed_ms']:.2f}x"],
        ["tracking step, proposed", f"{t['proposed_ms']:.2f} ms",
         f"TrackerMIL {t['mil_ms']:.2f} ms / CamShift {t['camshift_ms']:.2f} ms",
         f"{_faster_or_slower(t['proposed_vs_mil'])} than MIL / "
         f"{_faster_or_slower(t['proposed_vs_camshift'])} than CamShift"],
        ["tracking step, extended (ours: shape search, wider diffusion)",
         f"{t['extended_ms']:.2f} ms", f"proposed {t['proposed_ms']:.2f} ms",
         f"{t['extended_vs_proposed']:.2f}x proposed's"],
        ["Table-1 queries per second (1 core)", f"{q['queries_per_s']:.1f}",
         f"300 scenes x 36 queries on 2 workers: {q['full_protocol_s_two_workers']:.0f} s", "-"],
    ]
    rows += tick_rows(doc["tick"])
    rows += [[f"detection, {g['particles']} particles", f"{g['ms']:.1f} ms", "", ""]
             for g in doc["growth"]["particles"]]
    rows += [[f"detection, {g['width']}x{g['height']}", f"{g['ms']:.1f} ms", "", ""]
             for g in doc["growth"]["image_size"]]
    if "soak" in doc:
        s = doc["soak"]
        rows.append([f"soak {s['frames']} frames: RSS start -> end",
                     f"{s['rss_start_mb']:.0f} -> {s['rss_end_mb']:.0f} MiB",
                     f"peak {s['peak_rss_mb']:.0f} MiB, {s['seconds']:.0f} s", ""])
    return markdown_table(["figure", "ours", "baseline", "ratio"], rows)


def tick_rows(k: dict) -> list[list[str]]:
    """The closed-loop rows of the bench table (figure, ours, baseline, ratio)."""
    return [
        ["closed-loop tick (capture, tracker step, servo, physics; 1 core)",
         f"{k['tick_ms']:.1f} ms", f"capture + tracker step {k['capture_track_ms']:.1f} ms",
         f"{k['ratio']:.2f}x (CPU {k['cpu_ratio']:.2f}x)"],
        ["the tick's servo / physics", f"{k['servo_ms']:.2f} ms / {k['physics_ms']:.1f} ms",
         "-", "-"],
        [f"follow loop, ticks per second (1 core, {k['quality']} preset)",
         f"{k['ticks_per_s']:.1f}",
         f"{k['loop_ticks']} ticks in {k['loop_s']:.1f} s; per CPU second "
         f"{k['ticks_per_cpu_s']:.1f}", "-"],
    ]
