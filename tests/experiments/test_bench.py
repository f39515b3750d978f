"""Bench helpers (fast) and the bench command end to end (slow)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from pfmf.experiments import bench, peers
from pfmf.experiments.recording.synthetic import synthetic_frame


def test_resize_frame_scales_intrinsics_with_the_image():
    f = synthetic_frame(np.random.default_rng(0))
    g = bench.resize_frame(f, 320, 240)
    assert g.colour.shape == (240, 320, 3) and g.depth.shape == (240, 320)
    # a 3-D point projects to half the pixel coordinates (pixel centres aside)
    p = np.array([0.1, -0.05, 1.3])
    uv_f = (f.K @ p)[:2] / p[2]
    uv_g = (g.K @ p)[:2] / p[2]
    np.testing.assert_allclose(uv_g, uv_f / 2, atol=1e-9)
    # nearest-neighbour depth keeps only values that exist in the original
    vals = set(np.unique(f.depth[np.isfinite(f.depth)]).tolist())
    assert set(np.unique(g.depth[np.isfinite(g.depth)]).tolist()) <= vals


def test_median_ms_counts_calls():
    calls = []
    t = bench.median_ms(lambda: calls.append(1), 5, warmup=2)
    assert len(calls) == 7 and t >= 0


def test_rss_figures_are_positive():
    assert bench.current_rss_mb() > 10 and bench.peak_rss_mb() >= bench.current_rss_mb() * 0.5


@pytest.mark.parametrize("ours_ms, theirs_ms, text", [
    (9.25, 60.88, "6.6x faster"), (9.25, 0.90, "10.3x slower"), (5.0, 5.0, "1.0x faster")])
def test_time_ratios_read_as_faster_or_slower(ours_ms, theirs_ms, text):
    assert bench._faster_or_slower(ours_ms / theirs_ms) == text


@pytest.mark.slow
def test_bench_command(tmp_path):
    from pfmf.experiments.cli import main

    out = tmp_path / "bench.json"
    assert main(["bench", "--out", str(out), "--repeats", "1", "--soak-frames", "4",
                 "--ticks", "2"]) == 0
    doc = json.loads(out.read_text())
    for key in ("machine", "rig", "features", "detect", "track", "table1", "growth", "tick",
                "soak", "rss_mb"):
        assert key in doc, key
    assert [g["particles"] for g in doc["growth"]["particles"]] == list(bench.PARTICLES)
    assert [(g["width"], g["height"]) for g in doc["growth"]["image_size"]] == list(bench.SIZES)
    assert doc["rig"]["capture_ms"] > 0 and doc["track"]["mil_ms"] > 0
    assert doc["detect"]["extended_ms"] > 0 and doc["detect"]["extended_verifier"] == (
        "random weights")
    assert out.with_suffix(".png").stat().st_size > 5000
    md = out.with_suffix(".md").read_text()
    assert "| rig frame" in md and "| detection query, extended" in md
    assert "than MIL" in md and "than CamShift" in md
    tick = doc["tick"]
    assert tick["head"] == "proposed" and tick["loop_ticks"] == 2
    assert tick["ratio"] == pytest.approx(tick["tick_ms"] / tick["capture_track_ms"])
    assert "| closed-loop tick" in md and "| follow loop, ticks per second" in md


def test_closed_loop_tick_rows_are_sane():
    # CamShift needs no model, so a few ticks of the loop stay quick
    affinity = os.sched_getaffinity(0)
    tick = bench.bench_tick(peers.CamShiftPeer, "tea_box", ticks=3, seed=0, head="camshift")
    for key in ("tick_ms", "capture_track_ms", "servo_ms", "physics_ms", "loop_s",
                "ticks_per_s", "ticks_per_cpu_s"):
        assert tick[key] > 0, key
    assert tick["ratio"] == pytest.approx(tick["tick_ms"] / tick["capture_track_ms"])
    assert tick["cpu_ratio"] == pytest.approx(
        tick["cpu_ms"]["tick"] / tick["cpu_ms"]["capture_track"])
    assert tick["loop_ticks"] == 3
    assert tick["ticks_per_s"] == pytest.approx(tick["loop_ticks"] / tick["loop_s"])
    # the tick holds the capture + tracker step, plus its servo and physics
    assert tick["tick_ms"] > tick["physics_ms"] > 0
    rows = bench.tick_rows(tick)
    assert [r[0].split(" (")[0] for r in rows] == [
        "closed-loop tick", "the tick's servo / physics", "follow loop, ticks per second"]
    assert f"{tick['ratio']:.2f}x" in rows[0][3]
    # pinned to one CPU while measuring, put back after
    assert tick["cpu"] in affinity and os.sched_getaffinity(0) == affinity


def test_detection_bench_times_the_three_methods():
    from pfmf.detector.model import build_object_model

    frames = [synthetic_frame(np.random.default_rng(i)) for i in range(3)]
    model = build_object_model("target", [(f.colour, f.depth, f.segmentation == 1, f.K, 1.3)
                                          for f in frames])
    fr = frames[0]
    verifier, source = bench.bench_verifier(model, None, 0)
    out = bench.bench_detect(fr, model, 1, 0, verifier=verifier)
    assert source == "random weights" and set(out) == {"proposed_ms", "colour_only_ms",
                                                       "extended_ms"}
    assert all(v > 0 for v in out.values())
