"""The sweep's tracking loop and summary on the synthetic rig frames (no MuJoCo).

The synthetic target slides right while the light level falls from 1 to 0.05; every
tracker gets the same frames; the summary is recomputed here from the per-frame rows."""

from __future__ import annotations

import numpy as np
import pytest
from pfmf.detector.learning_image import LearningImage
from pfmf.detector.model import build_object_model
from pfmf.experiments import metrics, report
from pfmf.experiments.recording.synthetic import SyntheticScene, synthetic_frame, target_box
from pfmf.experiments.sweep.sequence import (
    DEFAULT_TRACKERS,
    MOTIONS,
    PF_TRACKERS,
    TARGETS,
    SweepConfig,
    SweepFrame,
    hold_frames,
    lighting_schedule,
    object_path,
    rig_path,
)
from pfmf.experiments.sweep.tracking import ahead, make_trackers, summarise, track_frames

N = 12


def _frames(seed=0):
    rng = np.random.default_rng(seed)
    for t in range(N):
        level = 1.0 - 0.95 * t / (N - 1)
        sc = SyntheticScene(target_centre_m=(0.05 + 0.01 * t, 0.25, 1.3))
        f = synthetic_frame(rng, light_level=level, scene=sc)
        yield SweepFrame(t, f, level, target_box(f))


@pytest.fixture(scope="module")
def model():
    f = synthetic_frame(np.random.default_rng(5))
    img = LearningImage(f.colour, f.depth, f.segmentation == 1, f.K, 1.3)
    return build_object_model("target", [img])


@pytest.fixture(scope="module")
def run(model):
    trackers, notices = make_trackers(DEFAULT_TRACKERS, model, seed=0)
    doc = track_frames(_frames(), trackers)
    doc["summary"] = summarise(doc, notices=notices)
    return doc, notices


def test_rows_and_peers_have_every_frame(run):
    doc, notices = run
    assert [r["t"] for r in doc["frames"]] == list(range(N))
    assert doc["tracker"] == "proposed"
    assert {"colour_only", "camshift", "mil"} <= set(doc["peers"])
    for r in doc["frames"]:
        assert set(r) >= {"t", "light_level", "weights", "box", "gt_box", "iou"}
        assert set(r["weights"]) == {"colour", "texture", "depth"}
        assert r["iou"] == pytest.approx(metrics.iou(r["box"], r["gt_box"]))
    for name, p in doc["peers"].items():
        assert len(p["iou"]) == N and len(p["box"]) == N, name
        if name not in PF_TRACKERS:  # initialised on the true box
            assert p["iou"][0] == pytest.approx(1.0)
    assert len(notices) == 2 - sum(n in doc["peers"] for n in ("csrt", "kcf"))


def test_summary_recomputed_independently(run):
    doc, _ = run
    s = doc["summary"]
    ours = np.array([r["iou"] for r in doc["frames"]])[1:]
    assert s["trackers"]["proposed"]["all"]["success_rate"] == pytest.approx(
        np.mean(ours >= 0.5))
    dark = np.array([r["iou"] for r in doc["frames"]])[N // 2:]
    assert s["trackers"]["proposed"]["dark_half"]["success_rate"] == pytest.approx(
        np.mean(dark >= 0.5))
    for name, p in doc["peers"].items():
        x = np.asarray(p["iou"][1:])
        assert s["trackers"][name]["all"]["auc"] == pytest.approx(
            np.mean([(x > t).mean() for t in np.linspace(0, 1, 101)]))
    w = np.array([r["weights"]["colour"] for r in doc["frames"]])
    assert s["weights"]["colour_start"] == pytest.approx(w[:1].mean())
    assert s["weights"]["depth_min"] == pytest.approx(
        min(r["weights"]["depth"] for r in doc["frames"]))


def test_ours_follows_the_synthetic_target(run):
    doc, _ = run
    assert doc["summary"]["trackers"]["proposed"]["all"]["success_rate"] >= 0.8


def test_figure_and_markdown(run, tmp_path):
    from pfmf.experiments import plots, report

    doc, _ = run
    doc = dict(doc, object="target", to="dark", motion="carry", **{"from": "normal"})
    rows = doc["frames"]
    ious = {"proposed": [r["iou"] for r in rows], **{k: v["iou"] for k, v in doc["peers"].items()}}
    p = plots.sweep_figure(tmp_path / "s.png", t=[r["t"] for r in rows],
                           light_level=[r["light_level"] for r in rows],
                           weights={f: [r["weights"][f] for r in rows]
                                    for f in ("colour", "texture", "depth")},
                           ious=ious, title="synthetic")
    assert p.stat().st_size > 10_000
    md = report.sweep_markdown(doc)
    assert "| proposed |" in md and "dark half" in md


def test_config_errors():
    from pfmf.errors import InputError, UnknownNameError

    with pytest.raises(UnknownNameError, match="valid objects"):
        SweepConfig(object="cat", frames=10)
    with pytest.raises(InputError, match="frames"):
        SweepConfig(object=_any_object(), frames=1)
    with pytest.raises(UnknownNameError, match="dark, different_colour"):
        SweepConfig(object=_any_object(), frames=10, to="night")
    with pytest.raises(UnknownNameError, match="carry, pan"):
        SweepConfig(object=_any_object(), frames=10, motion="fly")


def _any_object():
    from pfmf.scenes.catalogue import OBJECT_NAMES

    return OBJECT_NAMES[0]


def test_paths_stay_on_the_table_and_move_slowly():
    for motion in MOTIONS:
        xy, yaw = object_path(200, motion)
        assert np.all(np.abs(np.diff(xy, axis=0)).max() <= 0.0091)
        assert np.all((xy[:, 1] > -0.54) & (xy[:, 1] < 0.54))
        T = rig_path(200, motion)
        assert T.shape == (200, 4, 4)
        np.testing.assert_allclose(T[:, :3, :3] @ T[:, :3, :3].transpose(0, 2, 1),
                                   np.broadcast_to(np.eye(3), (200, 3, 3)), atol=1e-9)


def test_ahead_is_recomputed_from_the_dark_half(run):
    """``ahead_of_every_peer_dark_half``: for every peer a higher dark-half success rate, or
    the same and a higher AUC; the peers not beaten are listed."""
    doc, _ = run
    s = doc["summary"]
    ours = s["trackers"]["proposed"]["dark_half"]
    behind = sorted(
        n for n, v in s["trackers"].items() if n != "proposed"
        and (v["dark_half"]["success_rate"], v["dark_half"]["auc"])
        >= (ours["success_rate"], ours["auc"]))
    assert s["not_ahead_dark_half"] == behind
    assert s["ahead_of_every_peer_dark_half"] == (not behind)


@pytest.mark.parametrize("ours, peer, want", [
    ((1.0, 0.80), (0.9, 0.95), True),    # higher success rate wins whatever the AUC
    ((0.9, 0.95), (1.0, 0.80), False),
    ((1.0, 0.85), (1.0, 0.84), True),    # the same success rate: the AUC decides
    ((1.0, 0.84), (1.0, 0.85), False),
    ((1.0, 0.85), (1.0, 0.85), False),   # a tie is not ahead
])
def test_ahead_rule(ours, peer, want):
    def summary(v):
        return {"success_rate": v[0], "auc": v[1]}
    assert ahead(summary(ours), summary(peer)) is want


@pytest.mark.parametrize("to", TARGETS)
@pytest.mark.parametrize(("n", "hold"), [(60, 10), (12, 0), (7, 5)])
def test_lighting_schedule_ramps_then_holds(to, n, hold):
    """``n - hold`` frames of the ramp from normal to ``to``, then ``hold`` frames at ``to``
    itself (the presets built here independently); light levels fall, then stay."""
    from pfmf.scenes import lighting as L
    from pfmf.scenes.calibration_room import calibration_room

    def light(x):  # what reaches the scene: each lamp's colour times intensity, ambient, head
        return np.concatenate([np.ravel([np.multiply(lp.rgb, lp.intensity) for lp in x.lamps]),
                               x.ambient, x.headlight])

    lamps = calibration_room().lamps
    seq, levels = lighting_schedule(lamps, to, n, hold=hold)
    assert len(seq) == len(levels) == n
    normal, end = L.preset("normal", lamps), L.preset(to, lamps)
    np.testing.assert_allclose(light(seq[0]), light(normal))
    for x in seq[n - hold - 1:]:  # the ramp's last frame and the held ones: ``to`` itself
        np.testing.assert_allclose(light(x), light(end), atol=1e-12)
    for x, y in zip(seq[:n - hold], L.ramp(normal, end, n - hold), strict=True):
        np.testing.assert_allclose(light(x), light(y))
    assert np.all(np.diff(levels) <= 1e-12)
    np.testing.assert_allclose(levels[n - hold - 1:], levels[-1])


def test_hold_default_and_errors():
    from pfmf.scenes.calibration_room import calibration_room

    from pfmf.errors import InputError

    for bad in (-1, 11):  # the ramp keeps at least 2 of the 12 frames, as SweepConfig asks
        with pytest.raises(InputError, match="ramp needs 2"):
            lighting_schedule(calibration_room().lamps, "dark", 12, hold=bad)

    obj = _any_object()
    assert hold_frames(SweepConfig(object=obj, frames=60)) == 10
    assert hold_frames(SweepConfig(object=obj, frames=5)) == 0
    assert hold_frames(SweepConfig(object=obj, frames=60, hold=0)) == 0
    for bad in (-1, 59, 2.5):
        with pytest.raises(InputError, match="--hold"):
            SweepConfig(object=obj, frames=60, hold=bad)


@pytest.mark.parametrize("hold", [0, 3])
def test_dark_end_weights_are_the_held_frames(run, hold):
    """With ``hold`` frames at the end lighting, ``colour_end`` / ``texture_end`` are their
    means; without, the last tenth's (hand computation from the rows)."""
    doc, _ = run
    d = dict(doc, hold=hold)
    s = summarise(d)["weights"]
    k = hold or max(1, N // 10)
    for f in ("colour", "texture"):
        w = np.array([r["weights"][f] for r in doc["frames"]])
        assert s[f"{f}_end"] == pytest.approx(w[-k:].mean())
    assert s["end_frames"] == f"{N - k}..{N - 1}"
    assert s["end_held"] == bool(hold)
    text = report.sweep_markdown(dict(d, summary=summarise(d), object="target",
                                      to="dark", motion="carry", **{"from": "normal"}))
    assert f"frames {N - k}..{N - 1}, " + ("held" if hold else "the last tenth") in text
