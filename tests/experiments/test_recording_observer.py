"""What ``RerunObserver`` logs, read back from the recording: frames and their cameras,
detection traces (particles, weights, maps, candidates, detections), tracker steps and
templates under a rate limit, stale results cleared, the room; and that recording changes
no detection or tracking result."""

from __future__ import annotations

import types

import numpy as np
import pytest
from pfmf.experiments.recording.observer import FEATURES, RerunObserver
from pfmf.experiments.recording.sinks import close_recording, open_recording
from pfmf.experiments.recording.synthetic import converging_particles, synthetic_frame, target_box
from test_recording import CCD, _args, read_back, rrd_verify

from pfmf.errors import InputError

# ----------------------------------------------------------------------------- recordings


def _synthetic_detection(obs: RerunObserver, frame, frame_index: int, rng, *, n: int,
                         iterations: int, name: str = "target") -> None:
    box = target_box(frame)
    obs.begin_query(name, frame_index)
    for it in range(iterations):
        xy, lk = converging_particles(rng, box, n, it)
        obs.on_iteration(object_name=name, iteration=it, particles_xy=xy, likelihoods=lk,
                         window_wh=np.full((n, 2), 100.0),
                         weights={"colour": 1.0 - 0.1 * it, "texture": 0.5, "depth": 1.0},
                         distances={f: rng.random(n) for f in FEATURES})
    pmap = np.zeros(frame.depth.shape, np.float32)
    x, y, w, h = (int(v) for v in box)
    pmap[y:y + h, x:x + w] = 1.0
    obs.on_map(object_name=name, probability_map=pmap, threshold=0.5)
    det = types.SimpleNamespace(object=name, box_xywh=tuple(box), score=0.9)
    obs.on_detections(object_name=name, candidates=[det, (0, 0, 10, 10)], detections=[det])


def _frames_of(rows) -> list[int]:
    return sorted(r["frame"] for r in rows)


def test_detection_recording_reads_back(tmp_path):
    path = tmp_path / "det.rrd"
    rec = open_recording(_args(rrd=path), recording_id="det-test")
    obs = RerunObserver(rec, max_particles=40)
    rng = np.random.default_rng(1)
    frame = synthetic_frame(rng)
    obs.log_frame(frame, frame_index=0)
    for name in ("target", "other"):
        _synthetic_detection(obs, frame, 0, rng, n=150, iterations=4, name=name)
    obs.send_blueprint()
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)

    parts = rows[f"{CCD}/target/particles"]
    assert len(parts) == 4 and sorted(r["iteration"] for r in parts) == [0, 1, 2, 3]
    assert all(len(r["Points2D:positions"]) == 40 and len(r["Points2D:radii"]) == 40
               and len(r["Points2D:colors"]) == 40 for r in parts)
    assert {r["frame"] for r in parts} == {0}
    for name in ("target", "other"):
        assert f"/maps/{name}/probability" in rows and f"{CCD}/{name}/detections" in rows
        det_row = rows[f"{CCD}/{name}/detections"][0]
        assert len(det_row["Boxes2D:half_sizes"]) == 1
        assert det_row["Boxes2D:labels"] == [f"{name} 0.90"]
        assert len(rows[f"{CCD}/{name}/candidates"][0]["Boxes2D:half_sizes"]) == 2
        for f in FEATURES:
            per_iter = rows[f"/plots/iterations/weights/{name}/{f}"]
            assert sum("Scalars:scalars" in r for r in per_iter) == 4
            per_frame = [r for r in rows[f"/plots/weights/{name}/{f}"] if "Scalars:scalars" in r]
            assert len(per_frame) == 1 and "iteration" not in per_frame[0]
    colour_w = [r["Scalars:scalars"][0] for r in rows["/plots/weights/target/colour"]
                if "Scalars:scalars" in r]
    assert colour_w == pytest.approx([0.7])  # the final iteration's weight
    gt = rows[f"{CCD}/ground_truth"][0]
    assert gt["Boxes2D:labels"] == ["target"]
    x, y, w, h = target_box(frame)
    np.testing.assert_allclose(gt["Boxes2D:half_sizes"][0], [w / 2, h / 2])
    np.testing.assert_allclose(gt["Boxes2D:centers"][0], [x + w / 2, y + h / 2])
    pts = rows["/world/rig/tof/points"][0]
    assert len(pts["Points3D:positions"]) == len(frame.points_tof)
    for entity, column in [(f"{CCD}/colour", "Image:buffer"),
                           (f"{CCD}/depth", "DepthImage:meter"),
                           ("/world/rig/tof/sensor/depth", "DepthImage:buffer"),
                           ("/world/rig", "Transform3D:translation"),
                           ("/plots/light_level", "Scalars:scalars")]:
        assert any(column in r and not r["_static"] for r in rows[entity]), entity
    assert rows[f"{CCD}/depth"][0]["DepthImage:meter"] == [1.0]
    for cam in ("ccd_left", "ccd_right"):
        pin = [r for r in rows[f"/world/rig/{cam}"] if "Pinhole:image_from_camera" in r]
        assert len(pin) == 1 and pin[0]["_static"]
    pin = rows["/world/rig/tof/sensor"][0]
    np.testing.assert_allclose(np.reshape(pin["Pinhole:image_from_camera"][0], (3, 3)).T,
                               frame.cameras["tof"].K, rtol=1e-6)
    assert all(r["_static"] for r in rows["/world"])


def test_template_logged_when_it_changes(tmp_path):
    """A tracker's template is logged when it is not the one last logged: a fixed one once;
    a new one at the next kept frame (log_every 2); None never."""
    path = tmp_path / "template.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec, log_every=2)
    first = np.arange(48, dtype=np.float32).reshape(6, 8)
    second = first[::-1].copy()
    for k, t in enumerate([first, first, first, second, second, None, second]):
        obs.log_template(t, object_name="target", frame_index=k)
    obs.log_template(None, object_name="other", frame_index=0)
    obs.send_blueprint()
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    assert _frames_of(rows["/tracker/target/template"]) == [0, 4]  # 3 is not kept
    assert "/tracker/other/template" not in rows


def test_tracking_recording_reads_back_with_rate_limit(tmp_path):
    path = tmp_path / "track.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec, log_every=2, max_particles=25)
    rng = np.random.default_rng(2)
    n_frames = 7
    for k in range(n_frames):
        frame = synthetic_frame(rng, light_level=1.0 - k / n_frames)
        obs.log_frame(frame, frame_index=k)
        if k % 3 == 0:  # the prepared frame as a tracker logs it, after its step
            obs.log_prepared(255 - frame.colour, frame_index=k)
        xy, lk = converging_particles(rng, target_box(frame), 60, 3)
        lost = k == 4
        obs.on_track_step(object_name="target", frame_index=k, particles_xy=xy, likelihoods=lk,
                          box_xywh=None if lost else target_box(frame),
                          weights={"colour": 1.0 - k / n_frames, "texture": 0.4, "depth": 1.0},
                          lost=lost)
    obs.send_blueprint()
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    kept = [0, 2, 4, 6]
    assert _frames_of(rows[f"{CCD}/target/particles"]) == kept
    assert all(len(r["Points2D:positions"]) == 25 for r in rows[f"{CCD}/target/particles"])
    assert _frames_of(rows[f"{CCD}/colour"]) == kept
    assert _frames_of(rows[f"{CCD}/prepared"]) == [0, 6]  # logged at 0, 3, 6; kept 0, 6
    assert _frames_of(rows["/world/rig"]) == kept
    with pytest.raises(InputError, match="prepared colour must be"):
        obs.log_prepared(frame.colour[:, :, 0], frame_index=0)
    track = {r["frame"]: r for r in rows[f"{CCD}/target/track"] if "Boxes2D:half_sizes" in r}
    assert len(track[4]["Boxes2D:half_sizes"]) == 0 and len(track[2]["Boxes2D:half_sizes"]) == 1
    light = {r["frame"]: r["Scalars:scalars"][0] for r in rows["/plots/light_level"]
             if "Scalars:scalars" in r}
    assert light == pytest.approx({k: 1.0 - k / n_frames for k in kept})
    lost = {r["frame"]: r["Scalars:scalars"][0] for r in rows["/plots/lost/target"]}
    assert lost == {0: 0.0, 2: 0.0, 4: 1.0, 6: 0.0}
    # static data once, however many frames
    assert len([r for r in rows["/world/rig/ccd_left"] if "Pinhole:resolution" in r]) == 1


def test_stale_query_results_are_cleared_and_track_steps_follow_begin_query(tmp_path):
    """A detection at frame 0 must not show at frame 1; a tracker counting its own steps
    from 0 is filed at the sequence's frame given to begin_query."""
    path = tmp_path / "clear.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec)
    rng = np.random.default_rng(3)
    frames = [synthetic_frame(rng) for _ in range(3)]
    obs.log_frame(frames[0], frame_index=0)
    _synthetic_detection(obs, frames[0], 0, rng, n=30, iterations=2)
    for k in (1, 2):
        obs.log_frame(frames[k], frame_index=k)
        obs.begin_query("target", k)
        xy, lk = converging_particles(rng, target_box(frames[k]), 30, 3)
        obs.on_track_step(object_name="target", frame_index=k - 1, particles_xy=xy,
                          likelihoods=lk, box_xywh=target_box(frames[k]),
                          weights={"colour": 1.0, "texture": 1.0, "depth": 1.0}, lost=False)
    close_recording(rec)
    rows = read_back(path)
    dets = rows[f"{CCD}/target/detections"]
    assert [r["frame"] for r in dets if "Boxes2D:half_sizes" in r] == [0]
    assert sorted(r["frame"] for r in dets if "Clear:is_recursive" in r) == [1]
    assert sorted(r["frame"] for r in rows["/maps/target"] if "Clear:is_recursive" in r) == [1]
    track_rows = rows[f"{CCD}/target/track"]
    assert [r["frame"] for r in track_rows if "Clear:is_recursive" in r] == [2]
    track = [r["frame"] for r in rows[f"{CCD}/target/track"] if "Boxes2D:half_sizes" in r]
    assert track == [1, 2]


def test_depth_proposals_have_their_own_entity_with_the_verifier_probability(tmp_path):
    """The extended method's depth proposals go to ``<object>/proposals`` (the filter's
    candidates stay at ``candidates``), labelled with their verifier probability; a query
    without any logs no proposals entity; the next frame clears them."""
    from pfmf.detector.candidates import Candidate
    path = tmp_path / "prop.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec)
    frames = [synthetic_frame(np.random.default_rng(k)) for k in range(2)]

    def cand(box, source, p):
        return Candidate(region_xywh=box, centre_xy=(0.0, 0.0), box_xywh=box, score=0.4,
                         peak=0.5, distances={}, verdict="not verified", verifier_score=p,
                         source=source)

    obs.log_frame(frames[0], frame_index=0)
    obs.begin_query("target", 0)
    obs.on_detections(object_name="target", detections=[], candidates=[
        cand((1, 2, 30, 40), "filter", 0.2), cand((50, 60, 20, 20), "depth", 0.83),
        cand((90, 10, 25, 30), "depth", 0.05)])
    obs.begin_query("other", 0)
    obs.on_detections(object_name="other", detections=[],
                      candidates=[cand((1, 2, 30, 40), "filter", 0.1)])
    obs.log_frame(frames[1], frame_index=1)
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    props = [r for r in rows[f"{CCD}/target/proposals"] if "Boxes2D:half_sizes" in r]
    assert len(props) == 1 and len(props[0]["Boxes2D:half_sizes"]) == 2
    assert props[0]["Boxes2D:labels"] == [
        "depth proposal 0.40 not verified verifier 0.83",
        "depth proposal 0.40 not verified verifier 0.05"]
    cands = [r for r in rows[f"{CCD}/target/candidates"] if "Boxes2D:half_sizes" in r]
    assert len(cands[0]["Boxes2D:half_sizes"]) == 1
    assert [r["frame"] for r in rows[f"{CCD}/target/proposals"]
            if "Clear:is_recursive" in r] == [1]
    assert f"{CCD}/other/proposals" not in rows


def _model_and_frames():
    dm = pytest.importorskip("pfmf.detector.model")
    frames = [synthetic_frame(np.random.default_rng(i)) for i in range(3)]
    views = [(f.colour, f.depth, f.segmentation == 1, f.K, 1.3) for f in frames]
    return dm.build_object_model("target", views), frames


def test_recording_does_not_change_detection_or_tracking(tmp_path):
    detect_mod = pytest.importorskip("pfmf.detector.detect")
    track_mod = pytest.importorskip("pfmf.detector.track")
    from pfmf.detector.config import preset

    model, frames = _model_and_frames()
    cfg = preset("proposed")
    seq = [synthetic_frame(np.random.default_rng(10 + k), light_level=1 - 0.2 * k)
           for k in range(3)]

    def run(observer):
        rng = np.random.default_rng(7)
        if observer is not None:
            observer.begin_query("target", 0)
        dets, trace = detect_mod.detect(frames[0], model, config=cfg, rng=rng,
                                        observer=observer)
        tracker = track_mod.Tracker(model, dets[0], config=cfg, rng=rng, width=640,
                                    height=480, observer=observer)
        steps = []
        for k, f in enumerate(seq):
            if observer is not None:
                observer.log_frame(f, frame_index=k + 1)
            steps.append(tracker.step(f))
        return dets, trace, steps

    d0, t0, s0 = run(None)
    rec = open_recording(_args(rrd=tmp_path / "same.rrd"))
    d1, t1, s1 = run(RerunObserver(rec, max_particles=50))
    close_recording(rec)
    assert d0 == d1 and len(d0) >= 1
    for a, b in zip(t0.iterations, t1.iterations, strict=True):
        np.testing.assert_array_equal(a.particles_xy, b.particles_xy)
        np.testing.assert_array_equal(a.likelihoods, b.likelihoods)
    np.testing.assert_array_equal(t0.probability_map, t1.probability_map)
    for a, b in zip(s0, s1, strict=True):
        assert a.box_xywh == b.box_xywh and a.weights == b.weights and a.lost == b.lost
        np.testing.assert_array_equal(a.particles_xy, b.particles_xy)
    rrd_verify(tmp_path / "same.rrd")
    rows = read_back(tmp_path / "same.rrd")
    assert len(rows[f"{CCD}/target/particles"]) == cfg.particles.n_iterations + len(seq)


# ----------------------------------------------------------------------------- the room


@pytest.mark.slow
def test_living_room_is_logged_statically(tmp_path):
    from pfmf.scenes.room import living_room

    room = living_room()
    path = tmp_path / "room.rrd"
    rec = open_recording(_args(rrd=path))
    n = RerunObserver(rec).log_world(room)
    close_recording(rec)
    rrd_verify(path)
    rows = read_back(path)
    drawn = {"box", "ellipsoid", "sphere", "cylinder"}
    expect = sum(1 for b in room.bodies if not b.free for g in b.geoms
                 if g.type in drawn and g.visual)
    assert n == expect > 0
    room_rows = {k: v for k, v in rows.items() if k.startswith("/world/room/")}
    assert room_rows and all(r["_static"] for v in room_rows.values() for r in v)
    counted = sum(len(r.get("Boxes3D:half_sizes", r.get("Ellipsoids3D:half_sizes",
                                                            r.get("Cylinders3D:lengths", []))))
                  for v in room_rows.values() for r in v)
    assert counted == expect


def test_plain_rgbd_frame_logs_images_and_intrinsics(tmp_path):
    f = synthetic_frame(np.random.default_rng(0))
    plain = types.SimpleNamespace(colour=f.colour, depth=f.depth, K=f.K)
    path = tmp_path / "plain.rrd"
    rec = open_recording(_args(rrd=path))
    obs = RerunObserver(rec)
    for k in range(2):
        obs.log_frame(plain, frame_index=k)
    close_recording(rec)
    rows = read_back(path)
    assert _frames_of(rows[f"{CCD}/colour"]) == [0, 1]
    assert _frames_of(rows[f"{CCD}/depth"]) == [0, 1]
    pin = [r for r in rows[CCD] if "Pinhole:image_from_camera" in r]
    assert len(pin) == 1 and pin[0]["_static"]
    np.testing.assert_allclose(np.reshape(pin[0]["Pinhole:image_from_camera"][0], (3, 3)).T, f.K)
    assert "/world/rig/tof/points" not in rows and f"{CCD}/ground_truth" not in rows
