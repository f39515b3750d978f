"""Cost of recording a run to rerun, next to the same run without it.

A. The tracking run as ``pfmf sweep`` does it: every frame rendered by the sensor rig in the
   living room (``experiments.sweep.render_sequence``, coffee mug carried along the table,
   light ramping to dark), then one ``Tracker.step``; the recorded run also logs the frame
   (colour, registered and raw depth, coloured TOF cloud, ground truth, light level) and the
   step, and writes the .rrd to disk, flush included. Stage compilation is not timed.
B. The worst case: the tracker alone (detection on frame 0, then steps) on synthetic frames
   made before timing (``experiments.recording_synthetic``), so only filter work is left to
   compare the logging against.

Repeats are interleaved (load drift hits both alike); ratio = median of paired ratios.

    python benchmarks/bench_recording.py [--frames 30] [--rig-frames 12] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
import types
from pathlib import Path

import numpy as np

os.environ.setdefault("RERUN_ANALYTICS", "0")

from detector.config import preset  # noqa: E402
from detector.detect import detect  # noqa: E402
from detector.model import build_object_model  # noqa: E402
from detector.track import Tracker  # noqa: E402
from experiments.recording import RerunObserver, close_recording, open_recording  # noqa: E402
from experiments.recording_synthetic import SyntheticScene, synthetic_frame  # noqa: E402


def make_inputs(n_frames: int):
    views = [synthetic_frame(np.random.default_rng(i)) for i in range(3)]
    model = build_object_model("target", [(f.colour, f.depth, f.segmentation == 1, f.K, 1.3)
                                          for f in views])
    seq = [synthetic_frame(np.random.default_rng(100 + k),
                           light_level=1.0 - 0.7 * k / max(1, n_frames - 1),
                           scene=SyntheticScene(target_centre_m=(0.1 + 0.1 * np.sin(k / 5),
                                                                 0.25, 1.3)))
           for k in range(n_frames)]
    return model, seq


def tracking_run(model, seq, cfg, *, observer=None) -> None:
    rng = np.random.default_rng(0)
    if observer is not None:
        observer.log_frame(seq[0], frame_index=0)
        observer.begin_query("target", 0)
    dets, _ = detect(seq[0], model, config=cfg, rng=rng, observer=observer)
    tracker = Tracker(model, dets[0], config=cfg, rng=rng, width=640, height=480,
                      observer=observer)
    for k in range(1, len(seq)):
        if observer is not None:
            observer.log_frame(seq[k], frame_index=k)
            observer.begin_query("target", k)
        tracker.step(seq[k])


def rig_run(n_frames: int, *, rrd: Path | None) -> float:
    """Seconds for frames 1..n-1 of a rendered sweep (render + track [+ log])."""
    from experiments.commands.track import target_model
    from experiments.sweep import SweepConfig, render_sequence

    scfg = SweepConfig(object="coffee_mug", frames=n_frames, trackers=("proposed",))
    frames = render_sequence(scfg, np.random.default_rng(0))
    first = next(frames)  # compiles the stage: not timed
    model = target_model(first.frame, tuple(int(v) for v in first.gt_box))
    rec = None if rrd is None else open_recording(types.SimpleNamespace(rrd=str(rrd),
                                                                        connect=None))
    obs = None if rec is None else RerunObserver(rec)
    tracker = Tracker(model, first.gt_box, config=preset("proposed"),
                      rng=np.random.default_rng(1), width=640, height=480, observer=obs)
    t0 = time.perf_counter()
    for sf in frames:
        if obs is not None:
            obs.log_frame(sf.frame, frame_index=sf.t, light_level=sf.light_level)
            obs.begin_query(model.name, sf.t)
        tracker.step(sf.frame)
    if rec is not None:
        obs.send_blueprint()
        close_recording(rec)
    return time.perf_counter() - t0


def once(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--rig-frames", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pfmf-bench-rec-"))
    if a.rig_frames >= 2:
        plain_t, rec_t = [], []
        for _ in range(max(1, a.repeats // 2 + 1)):
            plain_t.append(rig_run(a.rig_frames, rrd=None))
            rec_t.append(rig_run(a.rig_frames, rrd=tmp / "rig.rrd"))
        n = a.rig_frames - 1
        p, r = statistics.median(plain_t), statistics.median(rec_t)
        ratio = statistics.median(x / y for x, y in zip(rec_t, plain_t, strict=True))
        size = (tmp / "rig.rrd").stat().st_size / 1e6 / n
        print(f"A. rendered sweep (render + track), {n} timed frames, {len(plain_t)} repeats")
        print(f"{'variant':32s} {'median s':>9s} {'ms/frame':>9s} {'ratio':>6s} {'MB/frame':>9s}")
        print(f"{'no recording (baseline)':32s} {p:9.3f} {1e3 * p / n:9.1f} {1.0:6.2f} {'-':>9s}")
        print(f"{'recording, every frame':32s} {r:9.3f} {1e3 * r / n:9.1f} {ratio:6.2f} "
              f"{size:9.2f}")
        print()
    model, seq = make_inputs(a.frames)
    cfg = preset("proposed")

    def recorded(**kw):
        def run():
            rec = open_recording(types.SimpleNamespace(rrd=str(tmp / "run.rrd"), connect=None))
            obs = RerunObserver(rec, **kw)
            tracking_run(model, seq, cfg, observer=obs)
            obs.send_blueprint()
            close_recording(rec)
        return run

    variants = (("recording, every frame", {}),
                ("recording, max_particles=100", {"max_particles": 100}),
                ("recording, log_every=5", {"log_every": 5}))
    tracking_run(model, seq, cfg)  # warm up
    base_t: list[float] = []
    var_t: dict[str, list[float]] = {label: [] for label, _ in variants}
    sizes: dict[str, float] = {}
    for _ in range(a.repeats):  # interleaved, so load drift hits every variant alike
        base_t.append(once(lambda: tracking_run(model, seq, cfg)))
        for label, kw in variants:
            var_t[label].append(once(recorded(**kw)))
            sizes[label] = (tmp / "run.rrd").stat().st_size / 1e6
    base = statistics.median(base_t)
    print(f"B. tracker only, {a.frames} frames of 640 x 480 (+ TOF 176 x 144), "
          f"{cfg.n_particles} detection / {cfg.tracker_particles} tracking particles, "
          f"median of {a.repeats} interleaved repeats; ratio = median of paired ratios")
    print(f"{'variant':32s} {'median s':>9s} {'ms/frame':>9s} {'ratio':>6s} {'MB/frame':>9s}")
    print(f"{'no recording (baseline)':32s} {base:9.3f} {1e3 * base / a.frames:9.1f} "
          f"{1.0:6.2f} {'-':>9s}")
    for label, _ in variants:
        med = statistics.median(var_t[label])
        ratio = statistics.median(v / b for v, b in zip(var_t[label], base_t, strict=True))
        print(f"{label:32s} {med:9.3f} {1e3 * med / a.frames:9.1f} {ratio:6.2f} "
              f"{sizes[label] / a.frames:9.2f}")
    def logging_only():
        rec = open_recording(types.SimpleNamespace(rrd=str(tmp / "log.rrd"), connect=None))
        obs = RerunObserver(rec)
        rng = np.random.default_rng(0)
        xy = rng.uniform(0, (640, 480), (cfg.tracker_particles, 2))
        lk = rng.random(cfg.tracker_particles)
        w = {"colour": 1.0, "texture": 1.0, "depth": 1.0}
        for k, f in enumerate(seq):
            obs.log_frame(f, frame_index=k)
            obs.begin_query("target", k)
            obs.on_track_step(object_name="target", frame_index=k, particles_xy=xy,
                              likelihoods=lk, box_xywh=(1, 2, 30, 40), weights=w, lost=False)
        close_recording(rec)

    only = statistics.median(once(logging_only) for _ in range(a.repeats))
    print(f"{'observer calls alone (no filter)':32s} {only:9.3f} {1e3 * only / a.frames:9.1f} "
          f"{'':6s} {'':>9s}")
    print("target: ratio <= 1.5 for the every-frame recording")


if __name__ == "__main__":
    main()
