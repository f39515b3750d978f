"""Cost of recording a run to rerun, next to the same run without it.

A. The tracking run as ``pfmf sweep`` does it: every frame rendered by the sensor rig in the
   living room (``experiments.sweep.render_sequence``, coffee mug carried along the table,
   light ramping to dark), then one ``Tracker.step``; the recorded run also logs the frame
   (colour, registered and raw depth, coloured TOF cloud, ground truth, light level) and the
   step, and writes the .rrd to disk, flush included. Stage compilation is not timed.
B. The worst case: the tracker alone (detection on frame 0, then steps) on synthetic frames
   made before timing (``experiments.recording.synthetic``), so only filter work is left to
   compare the logging against.

Repeats are interleaved (load drift hits both alike); ratio = median of paired ratios, in
wall time and in this process's CPU time (all its threads: rerun's encoder and writer, Mesa's
rasteriser), the latter being far less sensitive to other work on a shared machine.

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

from pfmf.detector.config import preset  # noqa: E402
from pfmf.detector.detect import detect  # noqa: E402
from pfmf.detector.model import build_object_model  # noqa: E402
from pfmf.detector.track import Tracker  # noqa: E402
from pfmf.experiments.recording.observer import RerunObserver  # noqa: E402
from pfmf.experiments.recording.sinks import close_recording, open_recording  # noqa: E402
from pfmf.experiments.recording.synthetic import SyntheticScene, synthetic_frame  # noqa: E402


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


def rig_run(n_frames: int, *, rrd: Path | None) -> tuple[float, float]:
    """(wall s, CPU s) for frames 1..n-1 of a rendered sweep (render + track [+ log])."""
    from pfmf.experiments.commands.track import target_model
    from pfmf.experiments.sweep.sequence import SweepConfig, render_sequence

    scfg = SweepConfig(object="coffee_mug", frames=n_frames, trackers=("proposed",))
    frames = render_sequence(scfg, np.random.default_rng(0))
    first = next(frames)  # compiles the stage: not timed
    model = target_model(first.frame, tuple(int(v) for v in first.gt_box))
    rec = None if rrd is None else open_recording(types.SimpleNamespace(rrd=str(rrd),
                                                                        connect=None))
    obs = None if rec is None else RerunObserver(rec)
    tracker = Tracker(model, first.gt_box, config=preset("proposed"),
                      rng=np.random.default_rng(1), width=640, height=480, observer=obs)
    t0, c0 = time.perf_counter(), time.process_time()
    for sf in frames:
        if obs is not None:
            obs.log_frame(sf.frame, frame_index=sf.t, light_level=sf.light_level)
            obs.begin_query(model.name, sf.t)
        tracker.step(sf.frame)
    if rec is not None:
        obs.send_blueprint()
        close_recording(rec)
    return time.perf_counter() - t0, time.process_time() - c0


def once(fn) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


HEADER = (f"{'variant':32s} {'wall s':>7s} {'ms/frame':>9s} {'ratio':>6s} {'CPU s':>7s} "
          f"{'CPU ratio':>9s} {'MB/frame':>9s}")


def row(label: str, runs: list, base: list, n: int, mb: float | None) -> str:
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    rw = statistics.median(r[0] / b[0] for r, b in zip(runs, base, strict=True))
    rc = statistics.median(r[1] / b[1] for r, b in zip(runs, base, strict=True))
    size = "-" if mb is None else f"{mb:.2f}"
    return (f"{label:32s} {wall:7.3f} {1e3 * wall / n:9.1f} {rw:6.2f} {cpu:7.3f} {rc:9.2f} "
            f"{size:>9s}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--rig-frames", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pfmf-bench-rec-"))
    if a.rig_frames >= 2:
        plain, recorded_rig = [], []
        reps = max(1, a.repeats // 2 + 1)
        for _ in range(reps):
            plain.append(rig_run(a.rig_frames, rrd=None))
            recorded_rig.append(rig_run(a.rig_frames, rrd=tmp / "rig.rrd"))
        n = a.rig_frames - 1
        mb = (tmp / "rig.rrd").stat().st_size / 1e6 / n
        print(f"A. rendered sweep (render + track), {n} timed frames, {reps} repeats")
        print(HEADER)
        print(row("no recording (baseline)", plain, plain, n, None))
        print(row("recording, every frame", recorded_rig, plain, n, mb))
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
                ("recording, max_particles=50", {"max_particles": 50}),
                ("recording, log_every=5", {"log_every": 5}))
    tracking_run(model, seq, cfg)  # warm up
    base: list = []
    runs: dict[str, list] = {label: [] for label, _ in variants}
    sizes: dict[str, float] = {}
    for _ in range(a.repeats):  # interleaved, so load drift hits every variant alike
        base.append(once(lambda: tracking_run(model, seq, cfg)))
        for label, kw in variants:
            runs[label].append(once(recorded(**kw)))
            sizes[label] = (tmp / "run.rrd").stat().st_size / 1e6 / a.frames
    print(f"B. tracker only, {a.frames} frames of 640 x 480 (+ TOF 176 x 144), "
          f"{cfg.particles.n_particles} detection / {cfg.tracker.n_particles} tracking particles, "
          f"{a.repeats} interleaved repeats")
    print(HEADER)
    print(row("no recording (baseline)", base, base, a.frames, None))
    for label, _ in variants:
        print(row(label, runs[label], base, a.frames, sizes[label]))
    print("target: ratio <= 1.5 for the every-frame recording")


if __name__ == "__main__":
    main()
